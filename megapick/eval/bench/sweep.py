"""``megapick bench sweep``: the same jobs on the local process pool and as Ray tasks, side by side.

One scenario, one planner, ``--jobs`` seeds: the sweep runs once on the local pool and once on a local Ray
instance of the same number of workers (started by the sweep, its start-up counted), each in its own
temporary folder. Reported: the wall time of each whole sweep and per job, the crashed jobs, and whether the
two ``results.csv`` hold the same rows in every column that is not a wall-clock figure
(:data:`megapick.eval.sweep.WALL_COLUMNS`).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from megapick.console import console, print_error, print_table, progress
from megapick.errors import MegapickError
from megapick.eval.sweep import BACKENDS, WALL_COLUMNS, Sweep, SweepConfig, read_results

HELP = "the same sweep on the local pool and on Ray: wall time side by side, identical rows"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, default=Path("scenarios/assignment1.yaml"))
    parser.add_argument("--planner", default="rrtconnect")
    parser.add_argument("--jobs", type=int, default=100, help="seeds 0..N-1 (default 100)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--perception", default="oracle", choices=("oracle", "detector"))
    parser.add_argument("--json", type=Path, default=None)


def _comparable(csv: Path) -> list[dict]:
    rows = [{k: v for k, v in r.items() if k not in WALL_COLUMNS} for r in read_results(csv)]
    return sorted(rows, key=lambda r: (r["job"], r["block"]))


def run(args: argparse.Namespace) -> int:
    if args.jobs < 1 or args.workers < 1:
        print_error(f"--jobs and --workers must be at least 1, got {args.jobs} and {args.workers}")
        return 2
    if not args.scenario.is_file():
        print_error(f"scenario file not found: {args.scenario}")
        return 2
    out: dict = {"scenario": str(args.scenario), "planner": args.planner, "jobs": args.jobs, "workers": args.workers}
    csvs = {}
    with tempfile.TemporaryDirectory(prefix="megapick-bench-sweep-") as tmp:
        for backend in BACKENDS:
            config = SweepConfig(
                scenarios=(str(args.scenario),),
                planners=(args.planner,),
                seeds=tuple(range(args.jobs)),
                out=Path(tmp) / backend,
                workers=args.workers,
                perception=args.perception,
                plots=False,
                backend=backend,
            )
            with progress() as bar:
                task = bar.add_task(f"{backend}", total=args.jobs)
                t0 = time.perf_counter()
                try:
                    result = Sweep(config).run(on_result=lambda res, done, todo, t=task: bar.update(t, completed=done))
                except MegapickError as exc:
                    print_error(str(exc))
                    return 2
                wall = time.perf_counter() - t0
            out[backend] = {
                "wall_s": wall,
                "per_job_s": wall / args.jobs,
                "done": result.done,
                "crashed": result.crashed,
            }
            csvs[backend] = _comparable(result.csv)
    a, b = csvs["local"], csvs["ray"]
    differing = sum(1 for x, y in zip(a, b, strict=False) if x != y) + abs(len(a) - len(b))
    out["rows"] = len(a)
    out["rows_differing"] = differing
    out["ray_vs_local"] = out["ray"]["wall_s"] / out["local"]["wall_s"]
    print_table(
        f"{args.jobs} jobs of {args.scenario.name} ({args.planner}, {args.perception}), {args.workers} workers",
        ["backend", "wall s", "per job s", "done", "crashed"],
        [
            [k, f"{out[k]['wall_s']:.1f}", f"{out[k]['per_job_s']:.2f}", out[k]["done"], out[k]["crashed"]]
            for k in BACKENDS
        ],
    )
    console.print(
        f"Ray / local wall time: {out['ray_vs_local']:.3f}; rows identical but for wall times: "
        f"{'yes' if differing == 0 else f'no ({differing} of {len(a)} differ)'}"
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))
        console.print(f"wrote {args.json}")
    return 0 if differing == 0 else 1
