"""``megapick bench timing``: TOPP-RA on MBM paths (from RRTConnect) and Ruckig point-to-point moves."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np

from megapick.bench.mbm import DEFAULT_SUITE
from megapick.console import console, print_error, print_table, progress
from planning.collision import CollisionChecker
from planning.errors import PlanningError
from planning.mbm import MBMSuite
from planning.registry import make_planner
from planning.timing import Limits, point_to_point, retime

HELP = "TOPP-RA on MBM paths (compute ms, duration, worst limit violation) and Ruckig point-to-point timings"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--suite", type=Path, default=DEFAULT_SUITE)
    parser.add_argument("--problems", type=int, default=5, help="first K problems of each scene (default 5)")
    parser.add_argument("--velocity", type=float, default=3.14, help="joint velocity limit (rad/s)")
    parser.add_argument("--acceleration", type=float, default=5.0, help="joint acceleration limit (rad/s^2)")
    parser.add_argument("--jerk", type=float, default=50.0, help="joint jerk limit for Ruckig (rad/s^3)")
    parser.add_argument("--ruckig", type=int, default=1000, help="random Ruckig problems")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None)


def _q(a) -> tuple[float, float, float]:
    a = np.asarray(a, dtype=float)
    return float(np.median(a)), float(np.percentile(a, 95)), float(np.max(a))


def run(args: argparse.Namespace) -> int:
    logging.getLogger("planning").setLevel(logging.WARNING)
    try:
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_ERROR)
    except (ImportError, AttributeError):
        pass
    try:
        suite = MBMSuite(args.suite)
        problems = suite.problems(per_scene=args.problems)
        robot = suite.robot()
    except PlanningError as exc:
        print_error(str(exc))
        return 2
    limits = Limits.uniform(robot.n, args.velocity, args.acceleration, args.jerk)
    rows = []
    with progress() as bar:
        task = bar.add_task("plan + retime", total=len(problems))
        for p in problems:
            ck = CollisionChecker(robot, p.world)
            plan = make_planner(
                "rrtconnect", robot, ck, time_limit=5.0, resolution=0.1, range=0.5, seed=args.seed
            ).plan(p.start, p.goal)
            if plan.ok:
                res = retime(plan.path, limits, checker=ck)
                _, q, _, _ = res.trajectory.sample_uniform(1000.0) if res.trajectory is not None else (0, None, 0, 0)
                collision_free = bool(q is not None and ck.check_path(q, 0.01).ok)
                rows.append(
                    {
                        "problem": p.name,
                        "status": res.status.value,
                        "compute_ms": (res.compute_time - res.check_time) * 1e3,
                        "check_ms": res.check_time * 1e3,
                        "duration_s": res.duration,
                        "violation": res.max_violation,
                        "deviation": res.max_deviation,
                        "attempts": res.attempts,
                        "scale": res.scale,
                        "timed_collision_free": collision_free,
                    }
                )
            bar.advance(task)
    ok = [r for r in rows if r["status"] == "ok"]
    med, p95, mx = _q([r["compute_ms"] for r in rows]) if rows else (float("nan"),) * 3
    cmed, cp95, _ = _q([r["check_ms"] for r in rows]) if rows else (float("nan"),) * 3
    rng = np.random.default_rng(args.seed)
    rk = []
    for _ in range(args.ruckig):
        a, b = robot.random_configuration(rng), robot.random_configuration(rng)
        r = point_to_point(a, b, limits)
        rk.append((r.compute_time * 1e3, r.max_violation if r.ok else float("inf"), r.duration, r.ok))
    rk = np.array(rk)
    out = {
        "n": len(rows),
        "ok": len(ok),
        "max_violation": max((r["violation"] for r in rows), default=float("nan")),
        "median_ms": med,
        "p95_ms": p95,
        "max_ms": mx,
        "check_median_ms": cmed,
        "check_p95_ms": cp95,
        "max_deviation": max((r["deviation"] for r in rows), default=float("nan")),
        "duration_median_s": float(np.median([r["duration_s"] for r in ok])) if ok else float("nan"),
        "timed_collision_failures": sum(not r["timed_collision_free"] for r in rows),
        "retries": sum(r["attempts"] > 1 for r in rows),
        "ruckig": {
            "n": int(rk.shape[0]),
            "ok": int(rk[:, 3].sum()),
            "median_ms": float(np.median(rk[:, 0])),
            "p95_ms": float(np.percentile(rk[:, 0], 95)),
            "max_ms": float(np.max(rk[:, 0])),
            "max_violation": float(np.max(rk[:, 1])),
            "duration_median_s": float(np.median(rk[:, 2])),
        },
        "paths": rows,
    }
    print_table(
        f"TOPP-RA on MBM RRTConnect paths (v {args.velocity} rad/s, a {args.acceleration} rad/s^2)",
        ["metric", "value"],
        [
            ["paths", out["n"]],
            ["verified OK", out["ok"]],
            ["compute ms median", med],
            ["compute ms p95", p95],
            ["compute ms max", mx],
            ["timed-path collision check ms median", cmed],
            ["timed-path collision check ms p95", cp95],
            ["duration s median", out["duration_median_s"]],
            ["worst violation (fraction)", out["max_violation"]],
            ["worst deviation (rad)", out["max_deviation"]],
            ["limit rescalings needed", out["retries"]],
            ["timed path collisions (1 kHz)", out["timed_collision_failures"]],
        ],
    )
    r = out["ruckig"]
    print_table(
        "Ruckig point-to-point (random pairs)",
        ["metric", "value"],
        [
            ["moves", r["n"]],
            ["ok", r["ok"]],
            ["compute ms median", r["median_ms"]],
            ["p95", r["p95_ms"]],
            ["max", r["max_ms"]],
            ["worst violation", r["max_violation"]],
            ["duration s median", r["duration_median_s"]],
        ],
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
        console.print(f"wrote {args.json}")
    return 0
