"""``megapick bench ik``: CasADi IK on random reachable poses of the project UR5.

Targets are the tool poses of configurations drawn uniformly inside the joint limits, so every
target is reachable. A solve counts as a success when it returns a configuration within the
limits whose pose error (checked again with pinocchio) is within the tolerances; the share that
also clears the sigma_min margin (status ``converged`` rather than ``singular``) is given apart.
Each solve starts from no current configuration (home is the first seed), the hard case.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

HELP = "IK on N random reachable poses of the UR5: success rate, solve ms (median/p95/max), errors, branches"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n", type=int, default=1000, help="number of random poses (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random configurations (default 0)")
    parser.add_argument("--solver", choices=("lm", "ipopt"), default="lm", help="CasADi solver (default lm)")
    parser.add_argument("--free-yaw", action="store_true", help="leave the rotation about the tool axis free")
    parser.add_argument(
        "--branches",
        type=int,
        default=200,
        help="poses (the first K) on which solve_all enumerates branches (default 200)",
    )
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="write the figures as JSON")


def run(args: argparse.Namespace) -> int:
    import megapick
    from megapick.console import console, print_table, progress
    from megapick.errors import MegapickError
    from planning.ik import IKConfig, IKSolver, IKStatus, pose_error
    from planning.robot import RobotModel

    if args.n < 1:
        raise MegapickError(f"--n must be at least 1, got {args.n}")
    robot = RobotModel(megapick.ROBOT_URDF, megapick.ROBOT_SRDF, tool_frame=megapick.TCP_FRAME)
    config = IKConfig(solver=args.solver)
    t_build = time.perf_counter()
    ik = IKSolver(robot, config)
    t_build = time.perf_counter() - t_build
    rng = np.random.default_rng(args.seed)
    targets = [robot.fk(robot.random_configuration(rng)) for _ in range(args.n)]

    times, pos_err, rot_err, seeds_tried = [], [], [], []
    statuses: dict[str, int] = {s.value: 0 for s in IKStatus}
    success = 0
    with progress(auto_refresh=False) as bar:  # drawn between solves, not beside the timed ones
        task = bar.add_task("IK solve", total=args.n)
        for T in targets:
            res = ik.solve(T, free_yaw=args.free_yaw)
            times.append(res.solve_time)
            statuses[res.status.value] += 1
            seeds_tried.append(res.seeds_tried)
            if res.q is not None and robot.within_limits(res.q):
                ep, er = pose_error(robot.fk(res.q), T, args.free_yaw)
                pos_err.append(ep)
                rot_err.append(er)
                if ep <= config.tol_pos and er <= config.tol_rot:
                    success += 1
            bar.advance(task)
            bar.refresh()
        k = min(args.branches, args.n)
        branches, enum_times = [], []
        task = bar.add_task("branches", total=k)
        for T in targets[:k]:
            t0 = time.perf_counter()
            found = ik.solve_all(T, free_yaw=args.free_yaw)
            enum_times.append(time.perf_counter() - t0)
            branches.append(sum(r.q is not None for r in found))
            bar.advance(task)
            bar.refresh()

    ms = np.array(times) * 1e3
    out = {
        "n": args.n,
        "seed": args.seed,
        "solver": args.solver,
        "free_yaw": bool(args.free_yaw),
        "success_rate": success / args.n,
        "converged_rate": statuses["converged"] / args.n,
        "statuses": statuses,
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "max_ms": float(ms.max()),
        "mean_ms": float(ms.mean()),
        "pos_error_p95_m": float(np.percentile(pos_err, 95)) if pos_err else float("nan"),
        "rot_error_p95_rad": float(np.percentile(rot_err, 95)) if rot_err else float("nan"),
        "pos_error_max_m": float(np.max(pos_err)) if pos_err else float("nan"),
        "seeds_tried_mean": float(np.mean(seeds_tried)),
        "branches_poses": k,
        "branches_mean": float(np.mean(branches)),
        "branches_min": int(np.min(branches)),
        "branches_max": int(np.max(branches)),
        "solve_all_median_ms": float(np.median(enum_times) * 1e3),
        "tol_pos_m": config.tol_pos,
        "tol_rot_rad": config.tol_rot,
        "sigma_min_margin": config.sigma_min_margin,
        "build_s": t_build,
    }
    rows = [
        ("poses", args.n),
        ("success (pose within tolerance)", f"{100 * out['success_rate']:.1f} %"),
        ("converged (sigma_min >= margin)", f"{100 * out['converged_rate']:.1f} %"),
        (
            "singular / unreachable / limits",
            f"{statuses['singular']} / {statuses['unreachable']} / {statuses['limits']}",
        ),
        ("solve ms median / p95 / max", f"{out['median_ms']:.2f} / {out['p95_ms']:.2f} / {out['max_ms']:.2f}"),
        ("seeds tried (mean)", f"{out['seeds_tried_mean']:.2f}"),
        ("pos error p95 (m)", f"{out['pos_error_p95_m']:.2e}"),
        ("rot error p95 (rad)", f"{out['rot_error_p95_rad']:.2e}"),
        (
            f"branches per pose (first {k}) mean / min / max",
            f"{out['branches_mean']:.2f} / {out['branches_min']} / {out['branches_max']}",
        ),
        ("solve_all ms median", f"{out['solve_all_median_ms']:.2f}"),
    ]
    title = f"IK benchmark: project UR5, solver {args.solver}{', free yaw' if args.free_yaw else ''}, seed {args.seed}"
    print_table(title, ["metric", "value"], rows)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        console.print(f"wrote {args.json}")
    return 0
