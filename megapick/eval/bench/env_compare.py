"""The perception step timed under two process environments, side by side: ``megapick bench perception
--compare-env NAME=VALUE``.

Settings read once when a library loads (OpenMP's spin, BLAS threads) can only be compared between
processes, and the machine's speed drifts by more than such a setting changes. So two server processes
(``python -m megapick.eval.bench.env_compare SEED FRAMES``), one with this process's environment and one with the
overrides, each render the same frames and warm up, and then time the same frame in turn, frame after
frame, the order alternating: a slow spell of the machine hits both alike. Only the timing is compared
(the results are the same frames through the same code).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from megapick.errors import MegapickError

PARTS = ("detect_s", "segment_s", "classify_s", "pose_s")


def parse_overrides(items: Sequence[str]) -> dict[str, str]:
    """``NAME=VALUE`` strings -> {NAME: VALUE}; a clear error for anything else."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name or not name.replace("_", "").isalnum():
            raise MegapickError(f"--compare-env wants NAME=VALUE (e.g. GOMP_SPINCOUNT=300000), got {item!r}")
        out[name] = value
    return out


def compare(
    frames: int, seed: int, overrides: Mapping[str, str], two_cores: bool = True, on_frame: Any = None
) -> dict[str, Any]:
    """Median and 95th percentile of the perception step (and its parts) per environment.

    Args:
        frames: frames of dataset ``seed``, each timed once per environment.
        overrides: environment variables of the second process (the first has this one's).
        two_cores: perception with its pose worker process (as in the benchmark).
        on_frame: called after each frame (a progress bar), outside the timed steps.
    """
    changed = "with " + " ".join(f"{k}={v}" for k, v in overrides.items())
    envs = {"this environment": dict(os.environ), changed: {**os.environ, **overrides}}
    args = [sys.executable, "-m", "megapick.eval.bench.env_compare", str(seed), str(frames)]
    if not two_cores:
        args.append("--one-core")
    servers: dict[str, subprocess.Popen] = {}
    times: dict[str, list[list[float]]] = {name: [] for name in envs}
    with contextlib.ExitStack() as stack:
        # each server's stderr goes to a file: a pipe nobody reads could fill and stall it
        logs = {name: stack.enter_context(tempfile.TemporaryFile(mode="w+")) for name in envs}
        stack.callback(_stop, servers)
        for name, env in envs.items():
            servers[name] = subprocess.Popen(
                args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=logs[name], text=True, env=env
            )
        for name, p in servers.items():
            # the renderer prints its banner on stdout before the server's "ready"
            line = p.stdout.readline()
            while line and line.strip() != "ready":
                line = p.stdout.readline()
            if not line:
                raise MegapickError(f"the perception server ({name}) did not start: {_tail(logs[name])}")
        order = list(servers)
        for i in range(frames):
            for name in order if i % 2 == 0 else order[::-1]:
                p = servers[name]
                p.stdin.write(f"{i}\n")
                p.stdin.flush()
                line = p.stdout.readline()
                if not line:
                    raise MegapickError(f"the perception server ({name}) stopped: {_tail(logs[name])}")
                times[name].append(json.loads(line))
                time.sleep(0.02)  # the other one's threads settle first
            if on_frame is not None:
                on_frame()
    out: dict[str, Any] = {"frames": frames, "seed": seed, "overrides": dict(overrides), "two_cores": two_cores}
    for name, rows in times.items():
        a = 1000 * np.asarray(rows, dtype=float)  # (frames, 1 + parts) ms
        out[name] = {
            "latency_median_ms": round(float(np.median(a[:, 0])), 2),
            "latency_p95_ms": round(float(np.percentile(a[:, 0], 95)), 2),
            **{f"{p[:-2]}_median_ms": round(float(np.median(a[:, 1 + k])), 2) for k, p in enumerate(PARTS)},
        }
    return out


def _stop(servers: Mapping[str, subprocess.Popen]) -> None:
    for p in servers.values():
        p.stdin.close()  # a server ends at the end of its input
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:  # pragma: no cover - a stuck server
            p.kill()


def _tail(log: Any, n: int = 2000) -> str:
    log.seek(0)
    return log.read()[-n:].strip() or "(nothing on its stderr)"


def _serve(seed: int, frames: int, two_cores: bool) -> None:
    """Render the frames, warm up, say ``ready``; then time the frame of each index read from stdin."""
    from megapick.data.dataset import iter_samples
    from megapick.model import workcell
    from megapick.model.catalog import CATALOG
    from perception.blocks import BlockPerception

    bp = BlockPerception(
        {n: tuple(c.size) for n, c in CATALOG.items()}, workspace=workcell.table_area(), two_cores=two_cores
    )
    bp.fits.wait_ready()
    samples = list(iter_samples(seed, frames))
    for s in samples[:2]:
        bp.perceive(s.rgb, s.depth, s.camera, s.table_z)
    print("ready", flush=True)
    for line in sys.stdin:
        s = samples[int(line)]
        t0 = time.perf_counter()
        bp.perceive(s.rgb, s.depth, s.camera, s.table_z)
        dt = time.perf_counter() - t0
        print(json.dumps([dt, *(bp.last_timing[p] for p in PARTS)]), flush=True)
    bp.close()


if __name__ == "__main__":
    _serve(int(sys.argv[1]), int(sys.argv[2]), "--one-core" not in sys.argv[3:])
