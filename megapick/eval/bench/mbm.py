"""``megapick bench mbm``: the MotionBenchMaker UR5 suite (7 scenes x 100 problems) with OMPL planners."""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

import numpy as np

from megapick.console import console, print_error, print_table, progress
from planning.collision import CollisionChecker
from planning.errors import PlanningError
from planning.mbm import MBMSuite
from planning.registry import PLANNERS, make_planner

HELP = "MotionBenchMaker UR5 suite: solved/valid, planning ms median/p95/max, path length, dense re-check"
DEFAULT_SUITE = Path(__file__).resolve().parents[3].parent / "shared" / "benchmarks" / "mbm-ur5"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--suite",
        type=Path,
        default=DEFAULT_SUITE,
        help="suite folder of any robot: problems.tar.bz2, <robot>.urdf, <robot>.srdf (default %(default)s)",
    )
    parser.add_argument("--problems", type=int, default=None, help="first K problems of each scene (default all)")
    parser.add_argument("--scenes", default=None, help="comma-separated scenes (default all of the suite's)")
    parser.add_argument("--planners", default="rrtconnect", help="comma-separated registry names")
    parser.add_argument("--time-limit", type=float, default=5.0, help="planning budget per problem (s)")
    parser.add_argument("--resolution", type=float, default=0.1, help="planning validity resolution (rad)")
    parser.add_argument("--range", type=float, default=0.5, help="planner range (rad); default %(default)s")
    parser.add_argument("--simplifier", default="auto", help="auto | shortcut | ompl | none")
    parser.add_argument(
        "--simplify-steps", type=int, default=200, help="shortcut attempts per path (the simplification's budget)"
    )
    parser.add_argument(
        "--simplify-time", type=float, default=3.0, help="wall-clock safety cap of the simplification (s)"
    )
    parser.add_argument("--restart", type=float, default=None, help="restart first-solution planners every S seconds")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--no-certify",
        dest="certify",
        action="store_false",
        help="return paths densely re-checked at 0.01 rad instead of certified free between their waypoints",
    )
    parser.add_argument(
        "--verify",
        type=float,
        default=None,
        metavar="RES",
        help="re-check every solved path at RES rad (e.g. 0.001) with a fresh checker, outside the timed call",
    )
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument(
        "--checkers",
        type=int,
        default=0,
        metavar="N",
        help="also time the collision backends on N random states of the first problem of each scene",
    )


def _stats(ms: list[float]) -> tuple[float, float, float]:
    if not ms:
        return float("nan"), float("nan"), float("nan")
    a = np.asarray(ms)
    return float(np.median(a)), float(np.percentile(a, 95)), float(np.max(a))


def _summary(rows: list[dict]) -> dict:
    valid = [r for r in rows if r["valid"]]
    solved = [r for r in valid if r["status"] == "solved"]
    tmed, tp95, tmx = _stats([r["total_ms"] for r in solved])
    search_med, search_p95, search_max = _stats([r["search_ms"] for r in solved])
    smed, sp95, _ = _stats([r["simplify_ms"] for r in solved])
    cmed, cp95, _ = _stats([r["check_ms"] for r in solved])
    return {
        "total": len(rows),
        "valid": len(valid),
        "solved": len(solved),
        "solved_rate": len(solved) / len(valid) if valid else float("nan"),
        "total_median_ms": tmed,
        "total_p95_ms": tp95,
        "total_max_ms": tmx,
        "search_median_ms": search_med,
        "search_p95_ms": search_p95,
        "search_max_ms": search_max,
        "simplify_median_ms": smed,
        "simplify_p95_ms": sp95,
        "check_median_ms": cmed,
        "check_p95_ms": cp95,
        "raw_length_median": float(np.median([r["raw_length"] for r in solved])) if solved else float("nan"),
        "length_median": float(np.median([r["length"] for r in solved])) if solved else float("nan"),
        "recheck_failures": sum(r["status"] == "recheck_failed" for r in valid),
        "repaired": sum(r["repaired"] > 0 for r in solved),
        "timeouts": sum(r["status"] == "timeout" for r in valid),
        "verify_failures": sum(r["verified"] is False for r in solved),
    }


def _checker_bench(robot, problems, n: int, seed: int) -> dict:
    """Checks per second of coal (broad phase, certified self pairs: the default), coal (broad phase, every pair
    checked), coal (pair loop) and fcl on the same random states."""
    rng = np.random.default_rng(seed)
    firsts = {}
    for p in problems:
        firsts.setdefault(p.scene, p)
    out: dict = {}
    for scene, p in firsts.items():
        qs = [robot.random_configuration(rng) for _ in range(n)]
        answers = {}
        variants = (
            ("coal", {}),
            ("coal-uncertified", {"certify": False}),
            ("coal-loop", {"broadphase": False, "certify": False}),
            ("fcl", {"backend": "fcl"}),
        )
        for label, kw in variants:
            ck = CollisionChecker(robot, p.world, **kw)
            for q in qs:  # warm-up pass: fills the certificate cells these states visit
                ck.in_collision(q)
            t = time.perf_counter()
            answers[label] = [ck.in_collision(q) for q in qs]
            dt = time.perf_counter() - t
            out.setdefault(label, {})[scene] = n / dt
        out.setdefault("disagreements", {})[scene] = sum(
            len({answers[label][k] for label, _ in variants}) > 1 for k in range(n)
        )
        out.setdefault("in_collision", {})[scene] = float(np.mean(answers["coal"]))
    labels = [label for label, _ in variants]
    print_table(
        f"collision checks per second ({n} random states per scene)",
        ["scene", *labels, "in collision", "disagreements"],
        [[s, *[out[k][s] for k in labels], out["in_collision"][s], out["disagreements"][s]] for s in firsts],
    )
    return out


def run(args: argparse.Namespace) -> int:
    logging.getLogger("planning").setLevel(logging.WARNING)
    try:
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_ERROR)
    except (ImportError, AttributeError):
        pass
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown:
        print_error(f"unknown planner(s) {unknown}; known: {sorted(PLANNERS)}")
        return 2
    try:
        suite = MBMSuite(args.suite)
        scenes = list(suite.scenes) if args.scenes is None else [s.strip() for s in args.scenes.split(",") if s.strip()]
        problems = suite.problems(scenes=scenes, per_scene=args.problems)
        robot = suite.robot()
    except PlanningError as exc:
        print_error(str(exc))
        return 2
    out: dict = {
        "suite": str(args.suite),
        "robot": suite.robot_name,
        "joints": list(suite.joint_names),
        "tool_frame": suite.tool_frame,
        "problems_per_scene": args.problems,
        "time_limit": args.time_limit,
        "resolution": args.resolution,
        "range": args.range,
        "restart": args.restart,
        "simplify_steps": args.simplify_steps,
        "simplify_time": args.simplify_time,
        "certify": args.certify,
        "verify_resolution": args.verify,
        "planners": {},
        "loadavg_start": list(os.getloadavg()),
    }
    invalid_reasons: dict[str, str] = {}
    for name in planners:
        rows = []
        with progress(auto_refresh=False) as bar:  # drawn between problems, not beside the timed planning
            task = bar.add_task(f"{name}", total=len(problems))
            for p in problems:
                # one checker per query, dropped after it (700 kept alive held about 2 GB); the certified
                # self-pair tables are shared per robot, so they stay warm across problems
                ck = CollisionChecker(robot, p.world)
                planner = make_planner(
                    name,
                    robot,
                    ck,
                    time_limit=args.time_limit,
                    resolution=args.resolution,
                    range=args.range,
                    simplifier=args.simplifier,
                    restart=args.restart,
                    simplify_steps=args.simplify_steps,
                    simplify_time=args.simplify_time,
                    seed=args.seed,
                    certify=args.certify,
                )
                res = planner.plan(p.start, p.goal)
                verified = None
                if args.verify is not None and res.ok:
                    verified = CollisionChecker(robot, p.world).check_path(res.path, args.verify).ok
                valid = res.status.value not in ("start_invalid", "goal_invalid")
                if not valid:
                    invalid_reasons[p.name] = res.reason
                rows.append(
                    {
                        "problem": p.name,
                        "scene": p.scene,
                        "valid": valid,
                        "status": res.status.value,
                        "total_ms": res.total_s * 1e3,
                        "search_ms": res.search_s * 1e3,
                        "simplify_ms": res.simplify_s * 1e3,
                        "check_ms": res.check_s * 1e3,
                        "raw_length": res.raw_length,
                        "length": res.length,
                        "checks": res.checks,
                        "repaired": res.repaired,
                        "reason": res.reason,
                        "verified": verified,
                    }
                )
                bar.advance(task)
                bar.refresh()
        entry = _summary(rows)
        entry["scenes"] = {s: _summary([r for r in rows if r["scene"] == s]) for s in scenes}
        entry["problems"] = rows
        out["planners"][name] = entry
        table = []
        for s in [*scenes, "total"]:
            e = entry if s == "total" else entry["scenes"][s]
            table.append(
                [
                    s,
                    e["valid"],
                    f"{e['solved']} ({100 * e['solved_rate']:.1f} %)",
                    e["total_median_ms"],
                    e["total_p95_ms"],
                    e["total_max_ms"],
                    e["search_median_ms"],
                    e["simplify_median_ms"],
                    e["check_median_ms"],
                    f"{e['raw_length_median']:.2f} -> {e['length_median']:.2f}",
                    e["recheck_failures"],
                    "-" if args.verify is None else e["verify_failures"],
                ]
            )
        print_table(
            f"MBM UR5, {name}, limit {args.time_limit} s, resolution {args.resolution} rad",
            [
                "scene",
                "valid",
                "solved/valid",
                "plan() ms median",
                "p95",
                "max",
                "search ms med",
                "simplify ms med",
                "check ms med",
                "length L2 raw -> simplified",
                "re-check failures",
                "colliding at --verify",
            ],
            table,
        )
    out["invalid"] = invalid_reasons
    out["loadavg_end"] = list(os.getloadavg())
    console.print(
        "load average (1/5/15 min) at start "
        + "/".join(f"{x:.2f}" for x in out["loadavg_start"])
        + ", at end "
        + "/".join(f"{x:.2f}" for x in out["loadavg_end"])
    )
    if args.checkers > 0:
        out["checkers"] = _checker_bench(robot, problems, args.checkers, args.seed)
    if invalid_reasons:
        console.print(
            f"{len(invalid_reasons)} invalid problems: " + "; ".join(f"{k}: {v}" for k, v in invalid_reasons.items())
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
        console.print(f"wrote {args.json}")
    return 0
