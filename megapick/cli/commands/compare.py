"""``megapick compare``: run scenarios x planners x seeds and compare the planners' KPIs."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

HELP = "compare planners on scenarios over seeds (parallel, resumable): results.csv, summary.md, plots"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenarios", nargs="+", type=Path, metavar="SCENARIO", help="scenario YAML files")
    parser.add_argument(
        "--planners",
        default="rrtconnect",
        help="comma-separated planner names (default: rrtconnect; see `megapick list`)",
    )
    parser.add_argument(
        "--seeds", default="5", help="number of seeds N (seeds START..START+N-1), or a comma-separated list (default 5)"
    )
    parser.add_argument("--seed-start", type=int, default=0, metavar="START", help="first seed when --seeds is a count")
    parser.add_argument(
        "--workers", type=int, default=1, metavar="K", help="worker processes (default 1; 0 = run in this process)"
    )
    parser.add_argument(
        "--perception",
        default="oracle",
        choices=("oracle", "detector"),
        help="perception mode (default oracle: planners compared on the simulator's block poses)",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("results/compare"), metavar="DIR", help="output folder (rerun to resume)"
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the comparison plots")
    parser.add_argument("--rerun-crashed", action="store_true", help="on resume, run the crashed jobs again")
    parser.add_argument(
        "--backend",
        default="local",
        choices=("local", "ray"),
        help="local: this machine's process pool (default); ray: Ray tasks, on --address or a local Ray instance",
    )
    parser.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="the Ray cluster to run on (ray://HEAD:10001 or HEAD:6379); default: a local Ray instance of --workers "
        "CPUs. Every node needs megapick and the same paths to the scenarios and --out",
    )
    parser.add_argument("--job", default=None, metavar="MODULE:FUNC", help=argparse.SUPPRESS)  # testing hook


def _seeds(text: str, start: int) -> tuple[int, ...]:
    from megapick.errors import MegapickError

    try:
        if "," in text:
            seeds = tuple(int(s) for s in text.split(",") if s.strip())
        else:
            n = int(text)
            if n < 1:
                raise ValueError
            seeds = tuple(range(start, start + n))
    except ValueError:
        raise MegapickError(
            f"--seeds must be a positive count or a comma-separated list of integers, got {text!r}"
        ) from None
    if not seeds:
        raise MegapickError(f"--seeds gave no seeds: {text!r}")
    return seeds


def _check(args: argparse.Namespace, planners: tuple[str, ...]) -> None:
    """Fail before starting workers: missing or invalid scenarios, unknown planners."""
    from megapick.errors import MegapickError

    for path in args.scenarios:
        if not path.is_file():
            raise MegapickError(f"scenario file not found: {path}")
    if args.job is not None:
        return  # a custom job runner decides what the names mean
    from megapick.model.scenario import load_scenario
    from megapick.task.transfer_planners import get_planner

    for name in planners:
        get_planner(name)
    for path in args.scenarios:
        load_scenario(path)


def run(args: argparse.Namespace) -> int:
    from megapick.console import console, print_error, print_table, progress
    from megapick.errors import MegapickError
    from megapick.eval.sweep import DEFAULT_JOB, JobStatus, Sweep, SweepConfig, SweepStatus, read_results, summarize

    planners = tuple(p.strip() for p in args.planners.split(",") if p.strip())
    if not planners:
        raise MegapickError(f"--planners gave no planner names: {args.planners!r}")
    seeds = _seeds(args.seeds, args.seed_start)
    _check(args, planners)
    config = SweepConfig(
        scenarios=tuple(str(p) for p in args.scenarios),
        planners=planners,
        seeds=seeds,
        out=args.out,
        workers=args.workers,
        perception=args.perception,
        job=args.job or DEFAULT_JOB,
        plots=not args.no_plots,
        rerun_crashed=args.rerun_crashed,
        backend=args.backend,
        address=args.address,
    )
    sweep = Sweep(config)
    total = len(sweep.jobs())
    console.print(
        f"{len(config.scenarios)} scenario(s) x {len(planners)} planner(s) x {len(seeds)} seed(s) = {total} runs, "
        + (
            f"{args.workers} worker(s)"
            if args.backend == "local"
            else f"Ray ({args.address or f'local, {args.workers} CPUs'})"
        )
        + f" -> {args.out}"
    )
    with progress() as bar:
        task = bar.add_task("runs", total=None)

        def on_result(res, done: int, todo: int) -> None:
            bar.update(
                task, total=todo, completed=done, description=f"{res.job.key}: {res.placed}/{len(res.rows)} placed"
            )
            if res.status is JobStatus.CRASHED:
                bar.console.print(f"[red]crashed[/] {res.job.key}: {res.reason}", highlight=False)

        result = sweep.run(on_result=on_result)
    if result.skipped:
        console.print(f"resumed: {result.skipped} run(s) were already in {result.csv}")
    rows = read_results(result.csv)
    table = []
    for s in summarize(rows):
        move, tot, err = s["kpi_1_2_move_s"], s["kpi_2_1_total_s"], s["placement_error_m"]
        table.append(
            (
                s["scenario"],
                s["planner"],
                s["runs"],
                f"{100 * s['success_rate']:.1f} %" if math.isfinite(s["success_rate"]) else "-",
                move["median"],
                move["p95"],
                tot["median"],
                err["worst"] * 1000 if math.isfinite(err["worst"]) else "-",
                s["crashed"],
            )
        )
    print_table(
        "planner comparison (per block)",
        (
            "scenario",
            "planner",
            "runs",
            "placed",
            "1-2 med s",
            "1-2 p95 s",
            "2-1 med s",
            "err max mm",
            "crashed",
        ),
        table,
    )
    console.print(f"wrote {result.csv}" + (f", {result.summary}" if result.summary else ""))
    for p in result.plots.values():
        console.print(f"wrote {p}")
    if result.status is SweepStatus.INTERRUPTED:
        print_error(f"interrupted after {result.done} run(s); rerun the same command to resume")
        return 130
    if result.crashed:
        print_error(f"{result.crashed} run(s) crashed; see the failure column of {result.csv}")
        return 1
    return 0
