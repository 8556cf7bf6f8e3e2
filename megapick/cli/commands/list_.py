"""``megapick list``: block classes, shipped scenarios, planners and perception modes."""

from __future__ import annotations

import argparse
import importlib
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
        try:
            poses = " ".join(_POSE_ABBREV.get(r.name, r.name) for r in cls.resting_poses)
        except (AttributeError, NotImplementedError):
            poses = "-"
        rows.append((cls.name, f"{x:g} x {y:g} x {z:g}", len(cls.studs), cls.shape, poses))
    return rows


def _scenarios(directory: Path | None) -> list[tuple[object, ...]]:
    try:
        from megapick.model.scenario import SCENARIOS_DIR, list_scenarios, load_scenario
    except ImportError:
        return []
    from megapick.errors import MegapickError

    rows = []
    for path in list_scenarios(directory or SCENARIOS_DIR):
        try:
            s = load_scenario(path)
            rows.append((s.name, path.name, s.description))
        except MegapickError as exc:
            rows.append((path.stem, path.name, f"[red]invalid:[/] {exc}"))
    return rows


def _planners() -> list[tuple[object, ...]]:
    try:
        from megapick.task.transfer_planners import PLANNERS
    except ImportError:
        PLANNERS = None
    if PLANNERS:
        return [(name, getattr(spec, "description", "")) for name, spec in PLANNERS.items()]
    try:
        registry = importlib.import_module("planning.registry")
    except ImportError:
        return []
    return [(name, "planning.registry") for name in getattr(registry, "PLANNERS", {})]


def _perception_modes() -> tuple[str, ...]:
    for mod, attr in (("megapick.run.perception_step", "MODES"), ("megapick.model.scenario", "PERCEPTION_MODES")):
        try:
            modes = getattr(importlib.import_module(mod), attr, None)
        except ImportError:
            continue
        if modes:
            return tuple(modes)
    return ()


def run(args: argparse.Namespace) -> int:
    from megapick.console import console, print_table

    print_table("Block classes", ("class", "X x Y x Z (mm)", "studs", "shape", "resting poses"), _classes())
    console.print("resting poses: up/down = upright/upside down, x+ = lying on its side with +X up, ...")
    scen = _scenarios(args.scenarios)
    if scen:
        print_table("Scenarios", ("name", "file", "description"), scen)
    else:
        console.print("no scenarios found")
    planners = _planners()
    if planners:
        print_table("Planners", ("planner", "description"), planners)
    modes = _perception_modes()
    if modes:
        console.print("Perception modes: " + ", ".join(modes))
    return 0
