"""perception: importable RGB-D perception (camera geometry, detector, block pose estimation).

It never imports ``megapick`` or pybullet: images arrive as numpy arrays with their intrinsics
and extrinsics.
"""

from perception.errors import PerceptionError

__all__ = ["PerceptionError"]
