"""``megapick list``: block classes, shipped scenarios, planners and perception modes."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "list the block classes, scenarios, planners and perception modes"
_POSE_ABBREV = {
    "upright": "up",
    "upside_down": "down",
    "side_x_pos": "x+",
    "side_x_neg": "x-",
    "side_y_pos": "y+",
    "side_y_neg": "y-",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenarios",
        type=Path,
        default=None,
        metavar="DIR",
        help="folder of scenario YAMLs (default: the project's scenarios/)",
    )


def _classes() -> list[tuple[object, ...]]:
    from megapick.model.catalog import CATALOG

    rows = []
    for cls in CATALOG.values():
        x, y, z = (round(v * 1000, 1) for v in cls.size)
        poses = " ".join(_POSE_ABBREV[r.name] for r in cls.resting_poses)
        rows.append((cls.name, f"{x:g} x {y:g} x {z:g}", len(cls.studs), cls.shape, poses))
    return rows


def _scenarios(directory: Path | None) -> list[tuple[object, ...]]:
    from megapick.errors import MegapickError
    from megapick.model.scenario import SCENARIOS_DIR, list_scenarios, load_scenario

    rows = []
    for path in list_scenarios(directory or SCENARIOS_DIR):
        try:
            s = load_scenario(path)
            rows.append((s.name, path.name, s.description))
        except MegapickError as exc:
            rows.append((path.stem, path.name, f"[red]invalid:[/] {exc}"))
    return rows


def _planners() -> list[tuple[object, ...]]:
    from megapick.task.transfer_planners import PLANNERS

    return [(name, spec.description) for name, spec in PLANNERS.items()]


def run(args: argparse.Namespace) -> int:
    from megapick.console import console, print_table
    from megapick.model.scenario import PERCEPTION_MODES

    print_table("Block classes", ("class", "X x Y x Z (mm)", "studs", "shape", "resting poses"), _classes())
    console.print("resting poses: up/down = upright/upside down, x+ = lying on its side with +X up, ...")
    scen = _scenarios(args.scenarios)
    if scen:
        print_table("Scenarios", ("name", "file", "description"), scen)
    else:
        console.print("no scenarios found")
    print_table("Planners", ("planner", "description"), _planners())
    console.print("Perception modes: " + ", ".join(PERCEPTION_MODES))
    return 0
