"""``megapick bench timing``: TOPP-RA on MBM paths (from RRTConnect) and Ruckig point-to-point moves."""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path

import numpy as np

from megapick.console import console, print_error, print_table, progress
from megapick.eval.bench.mbm import DEFAULT_SUITE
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
    parser.add_argument(
        "--legacy",
        action="store_true",
        help="also retime every path with the former settings (knot + midpoint grid, re-run on every overshoot) "
        "right after the current ones, for a side-by-side comparison on the same paths",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None)


LEGACY = {"grid_tolerance": None, "time_scaling_max": 0.0}
"""``retime`` options that reproduce the former behaviour (every knot and knot midpoint on the grid, TOPP-RA
re-run with scaled limits after every overshoot)."""


def _q(a) -> tuple[float, float, float]:
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return (float("nan"),) * 3
    return float(np.median(a)), float(np.percentile(a, 95)), float(np.max(a))


def _row(name: str, res, ck: CollisionChecker, path: np.ndarray) -> dict:
    q = res.trajectory.sample_uniform(1000.0)[1] if res.trajectory is not None else None
    phases = {k: v * 1e3 for k, v in res.phases.items()}
    return {
        "problem": name,
        "status": res.status.value,
        "reason": res.reason,
        # TOPP-RA, preparation and 1 kHz verification; the collision re-check is reported apart
        "compute_ms": (res.compute_time - res.check_time) * 1e3,
        "check_ms": res.check_time * 1e3,
        "total_ms": res.compute_time * 1e3,
        # CPU time of the process: less sensitive to the other jobs on a shared machine than wall time
        "compute_cpu_ms": (res.cpu_time - res.check_cpu_time) * 1e3,
        "check_cpu_ms": res.check_cpu_time * 1e3,
        "prepare_ms": phases.get("prepare", float("nan")),
        "toppra_ms": phases.get("toppra", float("nan")),
        "verify_ms": phases.get("verify", float("nan")),
        "duration_s": res.duration,
        "violation": res.max_violation,
        "deviation": res.max_deviation,
        "attempts": res.attempts,
        "collision_retimes": res.collision_retimes,
        "time_scale": res.time_scale,
        "scale": res.scale,
        # every 1 kHz sample, checked independently of retime's own (thinned) re-check
        "timed_collision_free": bool(q is not None and ck.check_path(q, 0.01).ok),
        "waypoints": np.asarray(path, dtype=float).round(9).tolist(),
    }


def _summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    out: dict = {"n": len(rows), "ok": len(ok)}
    for key in ("compute", "check", "total", "prepare", "toppra", "verify", "compute_cpu", "check_cpu"):
        med, p95, mx = _q([r[f"{key}_ms"] for r in rows])
        prefix = "" if key == "compute" else f"{key}_"
        out[f"{prefix}median_ms"], out[f"{prefix}p95_ms"], out[f"{prefix}max_ms"] = med, p95, mx
    out["max_violation"] = max((r["violation"] for r in ok), default=float("nan"))
    out["max_deviation"] = max((r["deviation"] for r in ok), default=float("nan"))
    out["duration_median_s"] = float(np.median([r["duration_s"] for r in ok])) if ok else float("nan")
    out["duration_sum_s"] = float(np.sum([r["duration_s"] for r in ok])) if ok else float("nan")
    out["second_run"] = sum(r["attempts"] > 1 for r in rows)
    out["second_run_fraction"] = out["second_run"] / len(rows) if rows else float("nan")
    out["second_run_for_limits"] = sum(r["attempts"] - r["collision_retimes"] > 1 for r in rows)
    out["second_run_after_collision"] = sum(r["collision_retimes"] > 0 for r in rows)
    out["time_scaled"] = sum(r["time_scale"] > 1.0 for r in rows)
    out["retries"] = out["second_run"]  # former key
    out["refused_path_collides"] = sum("geometric path itself collides" in r["reason"] for r in rows)
    out["refused_other"] = len(rows) - len(ok) - out["refused_path_collides"]
    out["timed_collision_failures"] = sum(not r["timed_collision_free"] for r in ok)
    return out


def _table(title: str, s: dict) -> None:
    def mpm(key: str) -> str:
        prefix = "" if key == "compute" else f"{key}_"
        return " / ".join(f"{s[f'{prefix}{q}_ms']:.1f}" for q in ("median", "p95", "max"))

    print_table(
        title,
        ["metric", "value"],
        [
            ["paths", s["n"]],
            ["verified OK", s["ok"]],
            ["refused: the geometric path itself collides (0.001 rad re-check)", s["refused_path_collides"]],
            ["refused: other reasons", s["refused_other"]],
            ["compute ms median / p95 / max (TOPP-RA + 1 kHz verification)", mpm("compute")],
            ["  preparation ms (densify, spline, grid, deviation)", mpm("prepare")],
            ["  TOPP-RA ms (all runs)", mpm("toppra")],
            ["  1 kHz limit verification ms", mpm("verify")],
            ["compute CPU ms (same, process CPU time)", mpm("compute_cpu")],
            ["timed-path collision re-check ms", mpm("check")],
            ["timed-path collision re-check CPU ms", mpm("check_cpu")],
            ["total ms (compute + re-check)", mpm("total")],
            ["paths with a second TOPP-RA run", f"{s['second_run']} ({s['second_run_fraction']:.0%})"],
            ["  of which after a limit overshoot", s["second_run_for_limits"]],
            ["  of which re-timed with denser knots after a collision", s["second_run_after_collision"]],
            ["paths slowed by a uniform time scaling", s["time_scaled"]],
            ["duration s median (OK paths)", s["duration_median_s"]],
            ["worst violation of OK paths (fraction)", s["max_violation"]],
            ["worst deviation of OK paths (rad)", s["max_deviation"]],
            ["OK paths with a collision at some 1 kHz sample", s["timed_collision_failures"]],
        ],
    )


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
    load_before = os.getloadavg()
    retime(np.vstack([robot.home, robot.home + 0.1]), limits)  # imports and caches outside the timings
    rows, legacy = [], []
    with progress() as bar:
        task = bar.add_task("plan + retime", total=len(problems))
        for p in problems:
            ck = CollisionChecker(robot, p.world)
            plan = make_planner(
                "rrtconnect", robot, ck, time_limit=5.0, resolution=0.1, range=0.5, simplify_time=1.0, seed=args.seed
            ).plan(p.start, p.goal)
            if plan.ok:
                rows.append(_row(p.name, retime(plan.path, limits, checker=ck), ck, plan.path))
                if args.legacy:
                    legacy.append(_row(p.name, retime(plan.path, limits, checker=ck, **LEGACY), ck, plan.path))
            bar.advance(task)
    load_after = os.getloadavg()
    rng = np.random.default_rng(args.seed)
    rk = []
    for _ in range(args.ruckig):
        a, b = robot.random_configuration(rng), robot.random_configuration(rng)
        r = point_to_point(a, b, limits)
        rk.append((r.compute_time * 1e3, r.max_violation if r.ok else float("inf"), r.duration, r.ok))
    rk = np.array(rk) if rk else np.full((1, 4), np.nan)
    out = _summary(rows)
    out["load_average"] = {"before": list(load_before), "after": list(load_after)}
    out["ruckig"] = {
        "n": int(args.ruckig),
        "ok": int(np.nansum(rk[:, 3])),
        "median_ms": float(np.median(rk[:, 0])),
        "p95_ms": float(np.percentile(rk[:, 0], 95)),
        "max_ms": float(np.max(rk[:, 0])),
        "max_violation": float(np.max(rk[:, 1])),
        "duration_median_s": float(np.median(rk[:, 2])),
    }
    out["paths"] = rows
    if args.legacy:
        out["legacy"] = {**_summary(legacy), "options": {k: v for k, v in LEGACY.items()}, "paths": legacy}
    title = f"TOPP-RA on MBM RRTConnect paths (v {args.velocity} rad/s, a {args.acceleration} rad/s^2)"
    _table(title, out)
    if args.legacy:
        _table(f"{title}, former settings {LEGACY}", out["legacy"])
    console.print(
        "load average (1/5/15 min) before {:.2f} {:.2f} {:.2f}, after {:.2f} {:.2f} {:.2f}".format(
            *load_before, *load_after
        )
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
