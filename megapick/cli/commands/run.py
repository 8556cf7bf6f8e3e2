"""``megapick run SCENARIO.yaml``: move every block of a scenario to its target and report KPIs."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

HELP = "run a scenario end to end (perceive, plan, execute, verify) and write kpis.json, report.md and plots"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument(
        "--planner", default=None, help="transfer planner (default: the scenario's; see `megapick list`)"
    )
    parser.add_argument("--perception", default=None, choices=("oracle", "detector"), help="perception mode")
    parser.add_argument("--seed", type=int, default=None, help="layout and planning seed (default: the scenario's)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<scenario name>)")
    parser.add_argument("--gui", action="store_true", help="show the pybullet viewer (real-time)")
    parser.add_argument("--video", action="store_true", help="also write DIR/run.mp4 from an overview camera")


def _mm(x: float) -> str:
    return "-" if x is None or math.isnan(x) else f"{x * 1000:.1f}"


def _deg(x: float) -> str:
    return "-" if x is None or math.isnan(x) else f"{math.degrees(x):.2f}"


def run(args: argparse.Namespace) -> int:
    from megapick.console import console, print_table
    from megapick.eval.report import run_and_report
    from megapick.model.scenario import load_scenario
    from megapick.run.pipeline import ProgressEvent
    from megapick.task.transfer_planners import get_planner

    scenario = load_scenario(args.scenario)
    planner = args.planner or scenario.planner
    get_planner(planner)  # unknown name -> MegapickError listing the known ones (exit 2)
    out = args.out if args.out is not None else Path("runs") / scenario.name
    perception = args.perception or scenario.perception
    seed = scenario.seed if args.seed is None else args.seed
    console.print(
        f"[bold]{scenario.name}[/]: planner [cyan]{planner}[/], perception [cyan]{perception}[/], seed {seed} -> {out}",
        highlight=False,
    )

    shown = ("plan", "approach", "transfer", "open", "retry", "done", "failed")

    def progress(e: ProgressEvent) -> None:
        if e.phase not in shown:
            return
        style = {"done": "green", "failed": "red", "retry": "yellow"}.get(e.phase, "dim")
        msg = f" {e.message}" if e.message else ""
        console.print(
            f"[{style}]{e.wall_time:7.2f}s wall {e.sim_time:7.2f}s sim  {e.block:<26} {e.cls:<20} {e.phase:<9}{msg}[/]",
            highlight=False,
            soft_wrap=True,
        )

    record = run_and_report(
        scenario,
        planner=planner,
        perception=args.perception,
        seed=args.seed,
        out_dir=out,
        gui=args.gui,
        video=args.video,
        progress=progress,
    )
    rows = [
        (
            b.id,
            b.cls,
            ("yes" if b.success else "no") + (f" ({b.brick})" if b.brick else ""),
            b.kpi_1_1_detection_s,
            b.kpi_1_2_planning_s,
            b.kpi_1_2_motion_s,
            b.kpi_1_2_move_s,
            _mm(b.placement_error_m),
            _deg(b.yaw_error_rad),
            b.collisions,
            b.retries,
            b.failure or ("spare (not needed by the design)" if b.spare else ""),
        )
        for b in record.blocks
    ]
    print_table(
        f"{record.scenario} / {record.planner}: {record.blocks_placed} of {record.blocks_total} blocks placed, "
        f"{record.sim_time_s:.1f} s simulated, {record.wall_time_s:.1f} s wall",
        (
            "block",
            "class",
            "placed",
            "KPI 1-1 (s)",
            "plan (s)",
            "motion (s)",
            "KPI 1-2 (s)",
            "error (mm)",
            "yaw (deg)",
            "coll.",
            "retries",
            "failure",
        ),
        rows,
    )
    c = record.construction
    if c is not None:
        console.print(
            f"construction {c['design']}: {c['bricks_placed']} of {c['bricks_total']} bricks, "
            f"{'standing' if c['standing'] else 'NOT standing'}, "
            f"{'standing' if c['standing_after_jolt'] else 'NOT standing'} after the jolt"
        )
    console.print(
        f"wrote {out / 'kpis.json'}, {out / 'report.md'}" + (f", {record.extras.get('video')}" if args.video else "")
    )
    return 0 if record.success else 1
