"""``megapick bench build-order``: the build-order planner on the shipped designs (or the given ones).

Every design is planned ``--repeats`` times from the camera's default position (the viewpoint the detector
runs use); reported: whether an order was found (or why not), the nodes the search expanded, and the wall time
of a plan (median, p95, max).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from megapick.console import console, print_error, print_table
from megapick.errors import MegapickError
from megapick.model.scenario import SCENARIOS_DIR
from megapick.model.scenario.design_file import load_design
from megapick.model.workcell import CAMERA_POSITION
from megapick.task.build_order import plan_build_order

HELP = "the build-order planner on the shipped designs: found or why not, nodes, planning time"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("designs", nargs="*", type=Path, help="design files (default: scenarios/designs/*.yaml)")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", type=Path, default=None)


def run(args: argparse.Namespace) -> int:
    paths = args.designs or sorted((SCENARIOS_DIR / "designs").glob("*.yaml"))
    if args.repeats < 1:
        print_error(f"--repeats must be at least 1, got {args.repeats}")
        return 2
    viewpoint = tuple(float(c) for c in CAMERA_POSITION[:2])
    results = []
    for path in paths:
        try:
            design = load_design(path)
        except MegapickError as exc:
            print_error(str(exc))
            return 2
        times = []
        order = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            order = plan_build_order(design, viewpoint)
            times.append(time.perf_counter() - t0)
        assert order is not None
        ms = np.asarray(times) * 1e3
        results.append(
            {
                "design": design.name,
                "bricks": len(design),
                "ok": order.ok,
                "problem": order.problem,
                "nodes": order.nodes,
                "ms_median": float(np.median(ms)),
                "ms_p95": float(np.percentile(ms, 95)),
                "ms_max": float(ms.max()),
            }
        )
    print_table(
        f"build order ({args.repeats} plans per design)",
        ["design", "bricks", "found", "nodes", "ms median", "p95", "max"],
        [
            [
                r["design"],
                r["bricks"],
                "yes" if r["ok"] else f"no: {r['problem']}",
                r["nodes"],
                f"{r['ms_median']:.1f}",
                f"{r['ms_p95']:.1f}",
                f"{r['ms_max']:.1f}",
            ]
            for r in results
        ],
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"repeats": args.repeats, "designs": results}, indent=2))
        console.print(f"wrote {args.json}")
    return 0
