"""perception: importable RGB-D perception (camera geometry, detector, block pose estimation).

It never imports ``megapick`` or pybullet: images arrive as numpy arrays with their intrinsics
and extrinsics.

Importing it before torch sets ``GOMP_SPINCOUNT=20000`` (unless ``GOMP_SPINCOUNT`` or
``OMP_WAIT_POLICY`` is already set): torch's OpenMP threads (libgomp) otherwise spin for 300,000 rounds
after every parallel region before they sleep, several milliseconds of a core after each network
layer, which the pose worker process (:mod:`perception.worker`) and OpenCV need on a two-core
machine. Measured on this machine with ``megapick bench perception --frames 80 --seed S --compare-env
GOMP_SPINCOUNT=300000`` (each frame run by both settings in turn, two processes): the perception step's
median 84.5 -> 77.6 ms (seed 4242) and 72.0 -> 67.9 ms (9001), from the pose part; the networks were not
slower (docs/perception.md).
"""

import os

if "GOMP_SPINCOUNT" not in os.environ and "OMP_WAIT_POLICY" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = "20000"

from perception.errors import PerceptionError  # noqa: E402

__all__ = ["PerceptionError"]
