"""Sweeps: scenarios x planners x seeds run in worker processes, results kept as they complete.

Every job runs one scenario with one planner and one seed (``megapick.run.pipeline.run_scenario`` by
default, in its own folder ``OUT/runs/<scenario>-<planner>-s<seed>/``). As each job completes, its
rows (one per block) are appended to ``OUT/results.csv`` in one write, flushed and synced, so an
interrupted sweep keeps every finished job; a rerun with the same ``OUT`` skips them (resume). A
job that raises is recorded as crashed (one failed row per block, the error as the reason)
instead of stopping the sweep; a job that kills its worker process is retried once on its own
and then recorded as crashed. Ctrl-C (``KeyboardInterrupt``) stops the sweep and keeps what
finished; the interrupted jobs run again on resume. The same jobs run as Ray tasks with
``SweepConfig.backend = "ray"`` (:mod:`megapick.eval.ray_pool`), on a cluster or a local Ray instance.

The job runner is injectable: ``SweepConfig.job`` names a function ``"module:function"`` taking a
:class:`Job` and returning a ``RunRecord`` (or a ``kpis.json`` dict), so tests and other tools can
run the sweep machinery without the simulator. Workers use the ``spawn`` start method.
"""

from __future__ import annotations

import csv
import importlib
import io
import logging
import math
import multiprocessing
import os
import re
import time
import traceback
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from megapick.errors import MegapickError
from megapick.run.kpis import RunRecord, block_rows

log = logging.getLogger(__name__)

RESULT_COLUMNS: tuple[str, ...] = (
    "scenario",
    "planner",
    "perception",
    "seed",
    "block",
    "class",
    "detected_class",
    "success",
    "failure",
    "kpi_1_1_detection_s",
    "kpi_1_2_move_s",
    "kpi_1_2_planning_s",
    "kpi_1_2_motion_s",
    "kpi_2_1_total_s",
    "placement_error_m",
    "yaw_error_rad",
    "planning_time_s",
    "path_length_rad",
    "min_sigma",
    "collisions",
    "retries",
    "stack_level",
    "start_resting",
    "regrasps",
    "brick",
    "spare",
    "run_success",
    "run_sim_time_s",
    "run_wall_time_s",
    "job",
    "job_status",
    "job_rows",
    "job_wall_s",
)
#: Columns measured in wall-clock time (or holding such a figure): the only ones that may differ between two
#: runs of the same job.
WALL_COLUMNS = frozenset(
    {
        "kpi_1_1_detection_s",
        "kpi_1_2_move_s",
        "kpi_1_2_planning_s",
        "kpi_2_1_total_s",
        "planning_time_s",
        "run_wall_time_s",
        "job_wall_s",
    }
)
_INT_COLUMNS = {"seed", "collisions", "retries", "stack_level", "regrasps", "job_rows"}
_BOOL_COLUMNS = {"success", "run_success", "spare"}
_STR_COLUMNS = {
    "scenario",
    "planner",
    "perception",
    "block",
    "class",
    "detected_class",
    "failure",
    "start_resting",
    "brick",
    "job",
    "job_status",
}
# KPIs summarised per planner and scenario: (column, label, unit scale, unit, over placed blocks only)
SUMMARY_KPIS: tuple[tuple[str, str, float, str, bool], ...] = (
    ("kpi_1_1_detection_s", "KPI 1-1 detection", 1.0, "s", False),
    ("kpi_1_2_move_s", "KPI 1-2 move", 1.0, "s", True),
    ("kpi_1_2_planning_s", "KPI 1-2 planning part", 1.0, "s", True),
    ("kpi_1_2_motion_s", "KPI 1-2 motion part", 1.0, "s", True),
    ("kpi_2_1_total_s", "KPI 2-1 total", 1.0, "s", True),
    ("placement_error_m", "placement error", 1000.0, "mm", True),
    ("yaw_error_rad", "yaw error", 180.0 / math.pi, "deg", True),
    ("path_length_rad", "joint path length", 1.0, "rad", True),
    ("min_sigma", "min sigma_min (median / p5 / smallest)", 1.0, "", True),
    ("collisions", "collisions", 1.0, "", False),
    ("retries", "retries", 1.0, "", False),
    ("regrasps", "regrasps", 1.0, "", False),
)
DEFAULT_JOB = "megapick.eval.sweep:run_job"
BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class Job:
    """One run of the grid.

    Attributes:
        scenario_path: the scenario YAML.
        scenario: its short name (the file stem), used in the job key.
        planner: planner name.
        seed: layout / run seed.
        perception: ``"oracle"`` or ``"detector"``.
        out_dir: the run's folder (``OUT/runs/<key>``).
    """

    scenario_path: str
    scenario: str
    planner: str
    seed: int
    perception: str
    out_dir: str

    @property
    def key(self) -> str:
        return f"{self.scenario}-{self.planner}-s{self.seed}"


class JobStatus(Enum):
    OK = "ok"  # the job returned a record (its blocks may have failed)
    CRASHED = "crashed"  # the job raised or killed its worker
    INTERRUPTED = "interrupted"  # KeyboardInterrupt: nothing written, runs again on resume


@dataclass(frozen=True)
class JobResult:
    """What one job produced: its CSV rows, or why it crashed."""

    job: Job
    status: JobStatus
    rows: tuple[dict[str, Any], ...] = ()
    reason: str = ""
    wall_s: float = 0.0

    @property
    def placed(self) -> int:
        return sum(1 for r in self.rows if r.get("success") is True)


class SweepStatus(Enum):
    COMPLETE = "complete"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class SweepConfig:
    """A sweep: the grid and where its results go.

    Attributes:
        scenarios: scenario YAML paths.
        planners: planner names.
        seeds: seeds.
        out: output folder (``results.csv``, ``summary.md``, plots, ``runs/``).
        workers: worker processes (spawn); ``0`` runs the jobs in this process (debugging, tests).
        perception: perception mode for every job.
        job: the job runner, ``"module:function"`` (or a module-level callable) ``Job -> RunRecord | dict``.
        plots: write the comparison plots.
        rerun_crashed: on resume, run the jobs recorded as crashed again (their old rows are removed).
        backend: ``"local"`` (this machine's process pool) or ``"ray"`` (Ray tasks: :mod:`megapick.eval.ray_pool`).
        address: the Ray cluster's address (``backend="ray"`` only); None: a local Ray instance of ``workers`` CPUs.
    """

    scenarios: tuple[str, ...]
    planners: tuple[str, ...]
    seeds: tuple[int, ...]
    out: Path
    workers: int = 1
    perception: str = "oracle"
    job: str | Callable[[Job], Any] = DEFAULT_JOB
    plots: bool = True
    rerun_crashed: bool = False
    backend: str = "local"
    address: str | None = None

    def __post_init__(self) -> None:
        if not self.scenarios or not self.planners or not self.seeds:
            raise MegapickError(
                f"a sweep needs at least one scenario, planner and seed; got {list(self.scenarios)}, "
                f"{list(self.planners)}, {list(self.seeds)}"
            )
        if self.workers < 0:
            raise MegapickError(f"workers must be >= 0, got {self.workers}")
        if self.backend not in BACKENDS:
            raise MegapickError(f"unknown backend {self.backend!r}; known: {', '.join(BACKENDS)}")
        if self.address is not None and self.backend != "ray":
            raise MegapickError(f"an address ({self.address!r}) is for the Ray backend only (backend 'ray')")
        if self.backend == "ray" and self.workers == 0:
            raise MegapickError("workers 0 runs the jobs in this process; the Ray backend needs workers >= 1")
        dup = sorted({p for p in self.planners if list(self.planners).count(p) > 1})
        if dup:
            raise MegapickError(f"planners given twice: {dup}")
        stems = [Path(s).stem for s in self.scenarios]
        same = sorted({s for s in stems if stems.count(s) > 1})
        if same:
            raise MegapickError(f"scenario files with the same name {same}: rename one (the name keys the results)")


@dataclass(frozen=True)
class SweepResult:
    """Outcome of :meth:`Sweep.run`."""

    status: SweepStatus
    total: int  # jobs in the grid
    skipped: int  # already in results.csv (resume)
    done: int  # finished in this call (crashed included)
    crashed: int
    csv: Path
    summary: Path | None = None
    plots: dict[str, Path] = field(default_factory=dict)


# --- jobs ----------------------------------------------------------------------------------------
def run_job(job: Job) -> RunRecord:
    """The default job: load the scenario, apply the job's overrides, run it in the simulator."""
    from megapick.eval.report import run_and_report
    from megapick.model.scenario import load_scenario

    scenario = load_scenario(job.scenario_path).with_overrides(
        planner=job.planner, perception=job.perception, seed=job.seed
    )
    return run_and_report(scenario, planner=job.planner, perception=job.perception, seed=job.seed, out_dir=job.out_dir)


def resolve_job(spec: str | Callable[[Job], Any]) -> Callable[[Job], Any]:
    """The job function named by ``"module:function"`` (or the callable itself)."""
    if callable(spec):
        return spec
    mod_name, _, fn_name = str(spec).partition(":")
    if not mod_name or not fn_name:
        raise MegapickError(f"job runner must be 'module:function', got {spec!r}")
    try:
        fn = getattr(importlib.import_module(mod_name), fn_name)
    except (ImportError, AttributeError) as exc:
        raise MegapickError(f"cannot load the job runner {spec!r}: {exc}") from exc
    if not callable(fn):
        raise MegapickError(f"job runner {spec!r} is not callable")
    return fn


def _block_ids(job: Job) -> list[tuple[str, str]]:
    """(id, class) of the scenario's blocks for this seed, when the scenario can be loaded."""
    try:
        from megapick.model.scenario import load_scenario

        return [(b.id, b.cls) for b in load_scenario(job.scenario_path).layout(job.seed)]
    except Exception:  # noqa: BLE001 - only used to label a crashed job's rows
        return []


def _job_rows(job: Job, record: Any, status: JobStatus, wall_s: float) -> list[dict[str, Any]]:
    rec = record.to_dict() if isinstance(record, RunRecord) else dict(record)
    rows = block_rows(rec, RESULT_COLUMNS)
    for r in rows:
        r.update(scenario=job.scenario, planner=job.planner, seed=job.seed, perception=job.perception)
        r.update(job=job.key, job_status=status.value, job_rows=len(rows), job_wall_s=wall_s)
    return rows


def crash_rows(job: Job, reason: str, wall_s: float = 0.0) -> list[dict[str, Any]]:
    """Failed rows for a crashed job: one per block of its layout (one row ``*`` if unknown)."""
    blocks = _block_ids(job) or [("*", "")]
    rows = []
    for bid, cls in blocks:
        row = dict.fromkeys(RESULT_COLUMNS)
        row.update(
            scenario=job.scenario,
            planner=job.planner,
            perception=job.perception,
            seed=job.seed,
            block=bid,
            **{"class": cls},
            success=False,
            failure=f"crashed: {reason}",
            collisions=0,
            retries=0,
            run_success=False,
            job=job.key,
            job_status=JobStatus.CRASHED.value,
            job_rows=len(blocks),
            job_wall_s=wall_s,
        )
        rows.append(row)
    return rows


def execute_job(job: Job, spec: str | Callable[[Job], Any]) -> JobResult:
    """Run one job and turn its record into rows; an exception becomes a crashed result.

    ``KeyboardInterrupt`` gives an interrupted result (nothing is written for it).
    """
    t0 = time.perf_counter()
    try:
        fn = resolve_job(spec)
        record = fn(job)
        wall = time.perf_counter() - t0
        rows = _job_rows(job, record, JobStatus.OK, wall)
        if not rows:
            return JobResult(
                job,
                JobStatus.CRASHED,
                tuple(crash_rows(job, "the run returned no blocks", wall)),
                "the run returned no blocks",
                wall,
            )
        return JobResult(job, JobStatus.OK, tuple(rows), "", wall)
    except KeyboardInterrupt:
        return JobResult(job, JobStatus.INTERRUPTED, (), "interrupted", time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a crashing job is a result, not the end of the sweep
        wall = time.perf_counter() - t0
        reason = f"{type(exc).__name__}: {exc}".strip()
        log.warning("job %s crashed: %s\n%s", job.key, reason, traceback.format_exc())
        return JobResult(job, JobStatus.CRASHED, tuple(crash_rows(job, reason, wall)), reason, wall)


# --- results.csv ---------------------------------------------------------------------------------
def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return "True" if v else "False"
    if isinstance(v, float | np.floating):
        return "" if not math.isfinite(float(v)) else repr(float(v))
    return " ".join(str(v).split()) if isinstance(v, str) else str(v)  # one line per row: no newlines in cells


def _parse(col: str, text: str) -> Any:
    if text == "":
        return math.nan if col not in _STR_COLUMNS | _BOOL_COLUMNS | _INT_COLUMNS else None
    if col in _BOOL_COLUMNS:
        return text == "True"
    if col in _INT_COLUMNS:
        return int(float(text))
    if col in _STR_COLUMNS:
        return text
    try:
        return float(text)
    except ValueError:
        return text


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a ``results.csv`` with typed values (empty numbers are NaN, empty strings None)."""
    p = Path(path)
    if not p.is_file():
        return []
    with p.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        return [{k: _parse(k, v or "") for k, v in row.items() if k is not None} for row in reader]


class ResultsFile:
    """``results.csv`` opened for appending whole jobs (one write, flushed and synced, per job)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._repair()
        new = not path.is_file() or path.stat().st_size == 0
        self._f = path.open("a", newline="", encoding="utf-8")
        if new:
            self._write([list(RESULT_COLUMNS)])

    def _repair(self) -> None:
        """Check the header; drop a torn last line and the rows of jobs that were not written whole."""
        if not self.path.is_file() or self.path.stat().st_size == 0:
            return
        raw = self.path.read_text(encoding="utf-8")
        lines = raw.splitlines(keepends=True)
        header = next(csv.reader([lines[0]]))
        if tuple(header) != RESULT_COLUMNS:
            raise MegapickError(
                f"{self.path} has other columns than this version writes ({header[:5]}...); use another --out"
            )
        torn = not raw.endswith("\n")
        if torn:
            lines = lines[:-1]  # torn by a kill during the write
        rows = list(csv.DictReader(io.StringIO("".join(lines))))
        count: dict[str, int] = defaultdict(int)
        expected: dict[str, int] = {}
        for r in rows:
            count[r["job"]] += 1
            expected[r["job"]] = int(float(r["job_rows"] or 0))
        partial = {k for k, n in count.items() if n != expected[k]}
        if partial or torn:
            log.warning("results.csv: dropping incomplete rows of %s", sorted(partial) or "a torn line")
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(RESULT_COLUMNS)
            for r in rows:
                if r["job"] not in partial:
                    w.writerow([r.get(c, "") for c in RESULT_COLUMNS])
            self.path.write_text(buf.getvalue(), encoding="utf-8")

    def drop_crashed(self) -> set[str]:
        """Remove the rows of crashed jobs (so they run again); returns their keys."""
        rows = read_results(self.path)
        crashed = {r["job"] for r in rows if r.get("job_status") == JobStatus.CRASHED.value}
        if crashed:
            self._f.close()
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(RESULT_COLUMNS)
            for r in rows:
                if r["job"] not in crashed:
                    w.writerow([_cell(r.get(c)) for c in RESULT_COLUMNS])
            self.path.write_text(buf.getvalue(), encoding="utf-8")
            self._f = self.path.open("a", newline="", encoding="utf-8")
        return crashed

    def finished(self) -> set[str]:
        """Keys of the jobs already in the file."""
        return {r["job"] for r in read_results(self.path) if r.get("job")}

    def _write(self, rows: Iterable[Sequence[Any]]) -> None:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for r in rows:
            w.writerow(r)
        self._f.write(buf.getvalue())
        self._f.flush()
        os.fsync(self._f.fileno())

    def append(self, rows: Sequence[Mapping[str, Any]]) -> None:
        self._write([[_cell(r.get(c)) for c in RESULT_COLUMNS] for r in rows])

    def close(self) -> None:
        self._f.close()


# --- the sweep -----------------------------------------------------------------------------------
class Sweep:
    """Runs the grid of a :class:`SweepConfig` (see the module docstring)."""

    def __init__(self, config: SweepConfig) -> None:
        self.config = config
        self.out = Path(config.out)
        self.csv = self.out / "results.csv"

    def jobs(self) -> list[Job]:
        """Every job of the grid, scenario-major, then planner, then seed."""
        c = self.config
        return [
            Job(
                str(s), Path(s).stem, p, int(seed), c.perception, str(self.out / "runs" / f"{Path(s).stem}-{p}-s{seed}")
            )
            for s in c.scenarios
            for p in c.planners
            for seed in c.seeds
        ]

    def run(self, on_result: Callable[[JobResult, int, int], None] | None = None) -> SweepResult:
        """Run the jobs not yet in ``results.csv``, then write the summary and plots.

        Args:
            on_result: called in this process after each finished job with (result, jobs done, jobs to do).

        Returns:
            The sweep's outcome; ``status`` is ``INTERRUPTED`` after Ctrl-C (or a job's KeyboardInterrupt).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        results = ResultsFile(self.csv)
        all_jobs = self.jobs()
        if self.config.rerun_crashed:
            again = results.drop_crashed()
            if again:
                log.info("running %d crashed job(s) again", len(again))
        finished = results.finished()
        todo = [j for j in all_jobs if j.key not in finished]
        log.info("sweep: %d jobs, %d already done, %d to run", len(all_jobs), len(all_jobs) - len(todo), len(todo))
        counts = {"done": 0, "crashed": 0}

        def record(res: JobResult) -> None:
            results.append(res.rows)
            counts["done"] += 1
            counts["crashed"] += res.status is JobStatus.CRASHED
            if on_result is not None:
                on_result(res, counts["done"], len(todo))

        status = SweepStatus.COMPLETE
        try:
            if self.config.backend == "ray":
                from megapick.eval.ray_pool import run_on_ray

                run_on_ray(todo, self.config.job, record, workers=self.config.workers, address=self.config.address)
            elif self.config.workers == 0:
                for job in todo:
                    res = execute_job(job, self.config.job)
                    if res.status is JobStatus.INTERRUPTED:
                        raise KeyboardInterrupt
                    record(res)
            else:
                self._run_pool(todo, record)
        except KeyboardInterrupt:
            status = SweepStatus.INTERRUPTED
            log.warning("sweep interrupted after %d jobs; rerun with the same output folder to resume", counts["done"])
        finally:
            results.close()
        summary, plots = None, {}
        rows = read_results(self.csv)
        if rows:
            summary = write_summary(rows, self.out / "summary.md", plots=self.config.plots)
            if self.config.plots:
                plots = write_plots(rows, self.out)
        return SweepResult(
            status,
            len(all_jobs),
            len(all_jobs) - len(todo),
            counts["done"],
            counts["crashed"],
            self.csv,
            summary,
            plots,
        )

    def _pool(self, workers: int) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))

    def _run_pool(self, todo: list[Job], record: Callable[[JobResult], None]) -> None:
        """Run in worker pools. When a worker dies the pool breaks and every unfinished job comes back:
        they run again in a fresh pool, and a job that came back twice runs alone, so the job that kills
        its worker is recorded as crashed and its neighbours are not."""
        attempts: dict[str, int] = defaultdict(int)
        batch = todo
        while batch:
            broken = self._run_batch(batch, record, self.config.workers)
            batch = []
            for job in broken:
                attempts[job.key] += 1
                if attempts[job.key] == 1:
                    batch.append(job)
                    continue
                log.warning("job %s lost its worker process twice; running it alone", job.key)
                if self._run_batch([job], record, 1):
                    reason = "the worker process died"
                    record(JobResult(job, JobStatus.CRASHED, tuple(crash_rows(job, reason)), reason))

    def _run_batch(self, jobs: list[Job], record: Callable[[JobResult], None], workers: int) -> list[Job]:
        """Run ``jobs`` in a pool; returns the jobs whose worker died (pool broken)."""
        if not jobs:
            return []
        ex = self._pool(min(workers, len(jobs)))
        futures: dict[Future, Job] = {ex.submit(execute_job, j, self.config.job): j for j in jobs}
        broken: list[Job] = []
        try:
            order = {fut: i for i, fut in enumerate(futures)}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                interrupted = False
                for fut in sorted(done, key=order.__getitem__):  # every finished job is kept, in grid order
                    job = futures[fut]
                    try:
                        res = fut.result()
                    except BrokenProcessPool:
                        broken.append(job)
                        continue
                    except KeyboardInterrupt:
                        interrupted = True
                        continue
                    except Exception as exc:  # noqa: BLE001 - e.g. the job could not be sent to the worker
                        reason = f"{type(exc).__name__}: {exc}"
                        res = JobResult(job, JobStatus.CRASHED, tuple(crash_rows(job, reason)), reason)
                    if res.status is JobStatus.INTERRUPTED:
                        interrupted = True
                        continue
                    record(res)
                if interrupted:
                    raise KeyboardInterrupt
        except BaseException:
            procs = list((getattr(ex, "_processes", None) or {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:  # do not wait for long simulations: the interrupted jobs run again on resume
                p.terminate()
            for p in procs:
                p.join(timeout=5)
            raise
        ex.shutdown(wait=True)
        return broken


# --- summary -------------------------------------------------------------------------------------
def _stats(values: Sequence[float]) -> tuple[float, float, float, int]:
    a = np.asarray([v for v in values if v is not None], dtype=float)
    a = a[np.isfinite(a)]
    if not len(a):
        return math.nan, math.nan, math.nan, 0
    return float(np.median(a)), float(np.percentile(a, 95)), float(np.max(a)), len(a)


def building(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The rows of the blocks a run had to move: a construction's spare blocks (``spare``) are left out."""
    return [r for r in rows if r.get("spare") is not True]


def summarize(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (scenario, planner) figures: success rates and median / p95 / worst of each KPI.

    Time and error KPIs are taken over placed blocks; detection, collisions and retries over all blocks.
    A ``scenario`` of ``"all"`` aggregates every scenario when there are several.
    """
    rows = building(rows)
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(str(r["scenario"]), str(r["planner"]))].append(r)
    if len({k[0] for k in groups}) > 1:
        for r in rows:
            groups[("all", str(r["planner"]))].append(r)
    out = []
    # the order the scenarios and planners were given in (first appearance), "all" last
    s_order = {s: i for i, s in enumerate(dict.fromkeys(str(r["scenario"]) for r in rows))}
    p_order = {p: i for i, p in enumerate(dict.fromkeys(str(r["planner"]) for r in rows))}
    s_order["all"] = len(s_order)
    for (scen, planner), rs in sorted(groups.items(), key=lambda kv: (s_order[kv[0][0]], p_order[kv[0][1]])):
        runs: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
        for r in rs:
            runs[str(r["job"]) if scen != "all" else f"{r['scenario']}/{r['job']}"].append(r)
        placed = [r for r in rs if r.get("success") is True]
        s: dict[str, Any] = {
            "scenario": scen,
            "planner": planner,
            "runs": len(runs),
            "runs_ok": sum(1 for v in runs.values() if all(r.get("success") is True for r in v)),
            "crashed": sum(1 for v in runs.values() if any(r.get("job_status") == "crashed" for r in v)),
            "blocks": len(rs),
            "placed": len(placed),
        }
        s["success_rate"] = s["placed"] / s["blocks"] if s["blocks"] else math.nan
        s["run_success_rate"] = s["runs_ok"] / s["runs"] if s["runs"] else math.nan
        for col, _, _, _, placed_only in SUMMARY_KPIS:
            src = placed if placed_only else rs
            med, p95, worst, n = _stats([r.get(col) for r in src])
            if col == "min_sigma":  # small is bad: the bad tail is the 5th percentile, the worst the smallest
                a = np.asarray([v for v in (r.get(col) for r in src) if v is not None], dtype=float)
                a = a[np.isfinite(a)]
                p95 = float(np.percentile(a, 5)) if len(a) else math.nan
                worst = float(a.min()) if len(a) else math.nan
            s[col] = {"median": med, "p95": p95, "worst": worst, "n": n}
        out.append(s)
    return out


def _f(v: float, scale: float = 1.0, digits: int = 3) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v * scale:.{digits}g}"


def write_summary(rows: Sequence[Mapping[str, Any]], path: Path, plots: bool = True) -> Path:
    """``summary.md``: success rates per scenario and planner, then per scenario a KPI table (median / p95)."""
    rows = building(rows)
    stats = summarize(rows)
    lines = [
        "# Planner comparison",
        "",
        f"{len({r['job'] for r in rows})} runs, {len(rows)} block rows (results.csv). Success rate = blocks placed"
        " within tolerance / blocks; a run succeeds when all its blocks were placed.",
        "",
        "## Success",
        "",
        "| scenario | planner | runs | runs ok | crashed | blocks | placed | block success | run success |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in stats:
        lines.append(
            f"| {s['scenario']} | {s['planner']} | {s['runs']} | {s['runs_ok']} | {s['crashed']} | {s['blocks']} | "
            f"{s['placed']} | {100 * s['success_rate']:.1f} % | {100 * s['run_success_rate']:.1f} % |"
        )
    by_scen: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for s in stats:
        by_scen[s["scenario"]].append(s)
    for scen, ss in by_scen.items():
        lines += [
            "",
            f"## KPIs: {scen}" + (" (every scenario together)" if scen == "all" else ""),
            "",
            "Median / 95th percentile / worst, per block (time and error KPIs over placed blocks).",
            "",
            "| KPI | " + " | ".join(s["planner"] for s in ss) + " |",
            "|---|" + "---|" * len(ss),
        ]
        for col, label, scale, unit, _ in SUMMARY_KPIS:
            cells = []
            for s in ss:
                st = s[col]
                cells.append(f"{_f(st['median'], scale)} / {_f(st['p95'], scale)} / {_f(st['worst'], scale)}")
            lines.append(f"| {label}{f' ({unit})' if unit else ''} | " + " | ".join(cells) + " |")
    failures: dict[tuple[str, str], list[str]] = defaultdict(list)
    for r in rows:
        if r.get("success") is not True and r.get("failure"):
            # reasons that differ only in their numbers are one kind of failure
            kind = re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", str(r["failure"]))
            failures[(str(r["planner"]), kind)].append(str(r["failure"]))
    if failures:
        lines += ["", "## Failure reasons", "", "| planner | blocks | reason (one example) |", "|---|---|---|"]
        for (planner, _), examples in sorted(failures.items(), key=lambda kv: (-len(kv[1]), kv[0]))[:30]:
            ex = examples[0] if len(examples[0]) <= 200 else examples[0][:197] + "..."
            lines.append(f"| {planner} | {len(examples)} | {ex.replace('|', '/')} |")
    if plots:
        lines += [
            "",
            "## Plots",
            "",
            "![KPIs per planner](compare_kpis.png)",
            "",
            "![success per planner](compare_success.png)",
        ]
    lines.append("")
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def write_plots(rows: Sequence[Mapping[str, Any]], out: Path) -> dict[str, Path]:
    """``compare_kpis.png`` (box plots of KPI 1-2, KPI 2-1 and placement error per planner) and
    ``compare_success.png`` (block success rate per planner and scenario)."""
    from matplotlib.figure import Figure

    rows = building(rows)

    planners = list(dict.fromkeys(str(r["planner"]) for r in rows))
    scenarios = list(dict.fromkeys(str(r["scenario"]) for r in rows))
    colors = [f"C{i}" for i in range(10)]
    panels = (
        ("kpi_1_2_move_s", "KPI 1-2 move (s/block)", 1.0),
        ("kpi_2_1_total_s", "KPI 2-1 total (s/block)", 1.0),
        ("placement_error_m", "placement error (mm)", 1000.0),
    )
    fig = Figure(figsize=(4.2 * len(panels), 4.2), dpi=100, layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    width = 0.8 / max(1, len(scenarios))
    for ax, (col, label, scale) in zip(axes, panels, strict=True):
        for si, scen in enumerate(scenarios):
            data, pos = [], []
            for pi, pl in enumerate(planners):
                v = [
                    float(r[col]) * scale
                    for r in rows
                    if r["scenario"] == scen
                    and r["planner"] == pl
                    and r.get("success") is True
                    and isinstance(r.get(col), float)
                    and math.isfinite(r[col])
                ]
                data.append(v if v else [math.nan])
                pos.append(pi + (si - (len(scenarios) - 1) / 2) * width)
            bp = ax.boxplot(
                data, positions=pos, widths=width * 0.85, patch_artist=True, showfliers=True, manage_ticks=False
            )
            for patch in bp["boxes"]:
                patch.set(facecolor=colors[si % 10], alpha=0.55)
            for med in bp["medians"]:
                med.set(color="black")
        ax.set_xticks(range(len(planners)), planners, rotation=20, fontsize=8)
        ax.set_title(label, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    for ax, (lo, hi) in zip(axes[:2], ((24.0, 25.0), (27.0, 28.0)), strict=True):
        ax.axhspan(lo, hi, color="C3", alpha=0.15, label=f"seed report: {lo:g}-{hi:g} s")
        ax.legend(fontsize=7, loc="best")
    if len(scenarios) > 1:
        from matplotlib.patches import Patch

        fig.legend(
            handles=[Patch(color=colors[i % 10], alpha=0.55, label=s) for i, s in enumerate(scenarios)],
            loc="outside lower center",
            ncol=len(scenarios),
            fontsize=8,
        )
    fig.suptitle("per-block KPIs of placed blocks", fontsize=11)
    p_kpi = out / "compare_kpis.png"
    fig.savefig(p_kpi)

    fig = Figure(
        figsize=(max(5.0, 1.6 * len(planners) * max(1, len(scenarios)) + 2), 3.8), dpi=100, layout="constrained"
    )
    ax = fig.subplots()
    for si, scen in enumerate(scenarios):
        rates, labels = [], []
        for pl in planners:
            rs = [r for r in rows if r["scenario"] == scen and r["planner"] == pl]
            ok = sum(r.get("success") is True for r in rs)
            rates.append(100.0 * ok / len(rs) if rs else math.nan)
            labels.append(f"{100.0 * ok / len(rs):.0f}%\n{ok}/{len(rs)}" if rs else "")
        x = np.arange(len(planners)) + (si - (len(scenarios) - 1) / 2) * width
        bars = ax.bar(x, rates, width * 0.9, color=colors[si % 10], alpha=0.8, label=scen)
        for b, v, text in zip(bars, rates, labels, strict=True):
            if math.isfinite(v):
                ax.text(b.get_x() + b.get_width() / 2, v + 1, text, ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(planners)), planners, fontsize=9)
    ax.set_ylim(0, 118)
    ax.set_ylabel("blocks placed (%)")
    ax.set_title("block success rate per planner", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    p_succ = out / "compare_success.png"
    fig.savefig(p_succ)
    return {"kpis": p_kpi, "success": p_succ}
