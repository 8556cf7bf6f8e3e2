"""``megapick bench faults``: a scenario with injected faults over many seeds: how many of which faults the loop
survives.

The runs go through the sweep (``megapick compare``'s machinery: worker processes, resumable ``--out``, a crashed
run run again on resume); each
run's ``kpis.json`` lists its faults (``extras.faults``: kind, block, what was done, what the loop did, whether
the block still reached its target). Reported per kind: faults injected, recovered (the block ended at its
target) and the rate; and the blocks unaccounted for (neither placed nor failed with a reason), which must
be 0.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from megapick.console import console, print_error, print_table, progress
from megapick.errors import MegapickError
from megapick.eval.sweep import Sweep, SweepConfig, read_results
from megapick.model.scenario import SCENARIOS_DIR, load_scenario
from megapick.model.scenario.fault_section import FAULT_KINDS

HELP = "injected faults over many seeds: faults recovered per kind, blocks unaccounted for"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, default=SCENARIOS_DIR / "faults.yaml")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seed-start", type=int, default=0)
    parser.add_argument("--perception", default="oracle", choices=("oracle", "detector"))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("runs/bench-faults"), help="runs folder (rerun to resume)")
    parser.add_argument("--json", type=Path, default=None)


def tally(kpis: list[dict]) -> dict:
    """Faults per kind (injected, recovered) and the blocks unaccounted for, over runs' ``kpis.json``."""
    injected: Counter[str] = Counter()
    recovered: Counter[str] = Counter()
    unaccounted = []
    for k in kpis:
        for f in k.get("extras", {}).get("faults", []):
            injected[f["kind"]] += 1
            recovered[f["kind"]] += bool(f["recovered"])
        for b in k["blocks"]:
            if not b["success"] and not b.get("failure"):
                unaccounted.append(f"{k['scenario']} seed {k['seed']}: {b['id']}")
    return {
        "kinds": {kind: {"injected": injected[kind], "recovered": recovered[kind]} for kind in FAULT_KINDS},
        "injected": sum(injected.values()),
        "recovered": sum(recovered.values()),
        "unaccounted": unaccounted,
        "blocks": sum(len(k["blocks"]) for k in kpis),
        "placed": sum(b["success"] for k in kpis for b in k["blocks"]),
    }


def run(args: argparse.Namespace) -> int:
    try:
        scenario = load_scenario(args.scenario)
        if not scenario.faults:
            raise MegapickError(f"{args.scenario}: the scenario has no faults section")
        config = SweepConfig(
            scenarios=(str(args.scenario),),
            planners=(scenario.planner,),
            seeds=tuple(range(args.seed_start, args.seed_start + args.seeds)),
            out=args.out,
            workers=args.workers,
            perception=args.perception,
            plots=False,
            rerun_crashed=True,  # on resume, a crashed run runs again
        )
    except MegapickError as exc:
        print_error(str(exc))
        return 2
    sweep = Sweep(config)
    with progress() as bar:
        task = bar.add_task(f"{scenario.name} ({args.perception})", total=args.seeds)
        result = sweep.run(on_result=lambda res, done, todo: bar.update(task, completed=done, total=todo))
    crashed = sorted({r["job"] for r in read_results(result.csv) if r["job_status"] == "crashed"})
    kpis = []
    for job in sweep.jobs():
        path = Path(job.out_dir) / "kpis.json"
        if path.is_file():
            kpis.append(json.loads(path.read_text()))
    t = tally(kpis)
    rows = []
    for kind, c in t["kinds"].items():
        rate = f"{100 * c['recovered'] / c['injected']:.1f} %" if c["injected"] else "-"
        rows.append([kind, c["injected"], c["recovered"], rate])
    total = f"{100 * t['recovered'] / t['injected']:.1f} %" if t["injected"] else "-"
    rows.append(["all", t["injected"], t["recovered"], total])
    print_table(
        f"faults: {scenario.name}, {len(kpis)} runs, {args.perception} perception",
        ["kind", "injected", "recovered", "rate"],
        rows,
    )
    console.print(
        f"blocks placed {t['placed']} / {t['blocks']}; unaccounted for: {len(t['unaccounted'])}"
        + (f" ({', '.join(t['unaccounted'][:5])})" if t["unaccounted"] else "")
    )
    if crashed:
        print_error(f"{len(crashed)} run(s) crashed (their faults are not counted): {', '.join(crashed)}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {"scenario": str(args.scenario), "perception": args.perception, "runs": len(kpis), **t}
        payload["crashed_runs"] = crashed
        args.json.write_text(json.dumps(payload, indent=2))
        console.print(f"wrote {args.json}")
    return 0 if not t["unaccounted"] and not crashed else 1
