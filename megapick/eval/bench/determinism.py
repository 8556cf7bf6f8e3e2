"""``megapick bench determinism``: the same run repeated in fresh processes, several at once beside busy loops.

Every (planner, seed) of a scenario is run ``--repeats`` times, each run a process of its own (``megapick run``),
``--parallel`` runs at a time while ``--load`` processes spin on the CPU, so the runs meet different load at every
moment. A run's result is its ``kpis.json`` without the wall-time fields
(:func:`megapick.run.kpis.without_wall_times`); reported per (planner, seed): how many distinct results the
repeats gave (1 when the run is reproducible), blocks placed and simulated time. Planners whose budget is wall
time by design (the asymptotically optimal ones) are refused: their answer depends on the machine's speed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter, deque
from pathlib import Path

from megapick.console import console, print_error, print_table, progress
from megapick.errors import MegapickError
from megapick.model.scenario import SCENARIOS_DIR, load_scenario
from megapick.run.kpis import without_wall_times
from megapick.task.transfer_planners import get_planner

HELP = "the same runs repeated in fresh processes under CPU load: distinct results per (planner, seed)"
RUN_CODE = "import sys; from megapick.cli import main; sys.exit(main(sys.argv[1:]))"
BUSY_CODE = "while True:\n    pass\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, default=SCENARIOS_DIR / "assignment2.yaml")
    parser.add_argument("--planners", default="rrtconnect,seed-linear", help="comma-separated planner names")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--seed-start", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=10, help="runs of each (planner, seed)")
    parser.add_argument("--parallel", type=int, default=2, help="runs at a time")
    parser.add_argument("--load", type=int, default=1, help="busy-loop processes beside the runs")
    parser.add_argument("--perception", default="oracle", choices=("oracle", "detector"))
    parser.add_argument("--timeout", type=float, default=600.0, help="limit of one run (s)")
    parser.add_argument("--json", type=Path, default=None)


def fingerprint(kpis: dict) -> str:
    """The run's result as canonical JSON, wall times left out."""
    return json.dumps(without_wall_times(kpis), sort_keys=True)


def _check(args: argparse.Namespace) -> list[str]:
    load_scenario(args.scenario)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    for name in planners:
        if get_planner(name).optimizing:
            raise MegapickError(f"--planners: '{name}' spends a wall-clock budget by design; it cannot repeat itself")
    for field in ("seeds", "repeats", "parallel"):
        if getattr(args, field) < 1:
            raise MegapickError(f"--{field} must be >= 1, got {getattr(args, field)}")
    if args.load < 0:
        raise MegapickError(f"--load must be >= 0, got {args.load}")
    return planners


def run(args: argparse.Namespace) -> int:
    try:
        planners = _check(args)
    except MegapickError as exc:
        print_error(str(exc))
        return 2
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    jobs = deque((p, s, r) for r in range(args.repeats) for p in planners for s in seeds)
    results: dict[tuple[str, int], list[str]] = {}
    examples: dict[tuple[str, int], dict] = {}
    failed: list[str] = []
    load = [subprocess.Popen([sys.executable, "-c", BUSY_CODE]) for _ in range(args.load)]
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="megapick-determinism-") as tmp, progress() as bar:
            task = bar.add_task(f"{args.scenario.name}: {len(jobs)} runs", total=len(jobs))
            running: list[tuple[subprocess.Popen, tuple[str, int, int], Path]] = []
            while jobs or running:
                while jobs and len(running) < args.parallel:
                    planner, seed, rep = jobs.popleft()
                    out = Path(tmp) / f"{planner}-s{seed}-r{rep}"
                    argv = ["run", str(args.scenario), "--planner", planner, "--seed", str(seed)]
                    argv += ["--perception", args.perception, "--out", str(out)]
                    proc = subprocess.Popen(
                        [sys.executable, "-c", RUN_CODE, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
                    )
                    running.append((proc, (planner, seed, rep), out))
                time.sleep(0.2)
                for item in list(running):
                    proc, (planner, seed, rep), out = item
                    if proc.poll() is None:
                        continue
                    running.remove(item)
                    bar.advance(task)
                    kpis_file = out / "kpis.json"
                    if proc.returncode != 0 or not kpis_file.is_file():
                        failed.append(f"{planner} seed {seed} repeat {rep}: exit code {proc.returncode}")
                        continue
                    kpis = json.loads(kpis_file.read_text(encoding="utf-8"))
                    results.setdefault((planner, seed), []).append(fingerprint(kpis))
                    examples.setdefault((planner, seed), kpis)
    finally:
        for proc in load:
            proc.kill()
            proc.wait()
    rows, entries = [], []
    for (planner, seed), prints in sorted(results.items()):
        distinct = Counter(prints)
        k = examples[(planner, seed)]
        rows.append(
            [planner, seed, len(prints), len(distinct), f"{k['blocks_placed']} / {k['blocks_total']}", k["sim_time_s"]]
        )
        counts = list(distinct.values())
        entries.append(
            {"planner": planner, "seed": seed, "runs": len(prints), "distinct": len(distinct), "counts": counts}
        )
    print_table(
        f"{args.scenario.name}: {args.repeats} repeats, {args.parallel} at a time beside {args.load} busy loop(s)",
        ["planner", "seed", "runs", "distinct results", "placed (first run)", "sim time s (first run)"],
        rows,
    )
    total = sum(e["runs"] for e in entries)
    reproducible = sum(e["distinct"] == 1 for e in entries)
    console.print(
        f"{reproducible} of {len(entries)} (planner, seed) pairs gave one result over {total} runs; "
        f"{len(failed)} run(s) failed; {time.perf_counter() - t0:.0f} s, load average {os.getloadavg()[0]:.1f}"
    )
    for line in failed:
        console.print(f"  failed: {line}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"pairs": entries, "failed": failed}, indent=1), encoding="utf-8")
        console.print(f"wrote {args.json}")
    return 0 if not failed and reproducible == len(entries) else 1
