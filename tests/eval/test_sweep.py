"""Sweeps with fake jobs (no simulator): results as they complete, crashes recorded, interrupt and resume."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from megapick.errors import MegapickError
from megapick.eval.sweep import RESULT_COLUMNS, Job, Sweep, SweepConfig, SweepStatus, read_results, summarize
from megapick.run.kpis import BlockRecord, RunRecord

HERE = Path(__file__).resolve().parents[2]  # the repository: this module imports as tests.eval.test_sweep
REQUIRED = [
    "scenario",
    "planner",
    "seed",
    "block",
    "class",
    "success",
    "kpi_1_1_detection_s",
    "kpi_1_2_move_s",
    "kpi_2_1_total_s",
    "placement_error_m",
    "yaw_error_rad",
    "planning_time_s",
    "collisions",
    "retries",
    "failure",
]


def fake_job(job: Job) -> RunRecord:
    """Three blocks; planner 'slow' takes ~20 s per block, others ~3 s; seed 2's last block fails."""
    rng = np.random.default_rng(job.seed)
    base = 20.0 if job.planner == "slow" else 3.0
    blocks = []
    for i in range(3):
        ok = not (job.seed == 2 and i == 2)
        blocks.append(
            BlockRecord(
                id=f"b{i}",
                cls="X1-Y2-Z2",
                detected_class="X1-Y2-Z2",
                success=ok,
                failure=None if ok else "no IK solution at the target",
                kpi_1_1_detection_s=0.1,
                kpi_1_2_planning_s=0.5,
                kpi_1_2_motion_s=base + float(rng.uniform(0, 1)),
                placement_error_m=float(rng.uniform(0, 0.004)) if ok else math.nan,
                yaw_error_rad=0.01,
            )
        )
    Path(job.out_dir).mkdir(parents=True, exist_ok=True)
    return RunRecord(job.scenario, job.planner, job.perception, job.seed, blocks_total=3, blocks=blocks)


def crashy_job(job: Job) -> RunRecord:
    if job.planner == "broken":
        raise RuntimeError("planner exploded\nwith a second line")
    return fake_job(job)


def interrupting_job(job: Job) -> RunRecord:
    if job.seed == 3:
        raise KeyboardInterrupt
    return fake_job(job)


def killing_job(job: Job) -> RunRecord:
    if job.seed == 3:
        os.kill(os.getpid(), signal.SIGKILL)  # the whole sweep dies hard, as with kill -9
    return fake_job(job)


def worker_killing_job(job: Job) -> RunRecord:
    if job.planner == "die":
        os._exit(3)  # the worker process dies (as on a segfault)
    return fake_job(job)


def _scenario(tmp_path: Path, name: str = "scen") -> str:
    p = tmp_path / f"{name}.yaml"
    p.write_text("name: fake\n")  # never loaded by the fake jobs (crash rows fall back to one row)
    return str(p)


def _config(tmp_path: Path, job, planners=("fast", "slow"), seeds=range(4), workers=0, scenarios=None) -> SweepConfig:
    return SweepConfig(
        scenarios=tuple(scenarios or [_scenario(tmp_path)]),
        planners=tuple(planners),
        seeds=tuple(seeds),
        out=tmp_path / "out",
        workers=workers,
        job=job,
        plots=False,
    )


def _keys(rows):
    return [(r["planner"], r["seed"], r["block"]) for r in rows]


def test_sweep_writes_rows_summary_and_plots(tmp_path):
    cfg = _config(tmp_path, fake_job, scenarios=[_scenario(tmp_path, "a"), _scenario(tmp_path, "b")])
    cfg = SweepConfig(**{**cfg.__dict__, "plots": True})
    seen = []
    res = Sweep(cfg).run(on_result=lambda r, done, total: seen.append((r.job.key, done, total)))
    assert res.status is SweepStatus.COMPLETE and res.done == 16 and res.skipped == 0 and res.crashed == 0
    assert [d for _, d, _ in seen] == list(range(1, 17)) and all(t == 16 for _, _, t in seen)
    with res.csv.open() as f:
        header = next(csv.reader(f))
    assert set(REQUIRED) <= set(header) and tuple(header) == RESULT_COLUMNS
    rows = read_results(res.csv)
    assert len(rows) == 2 * 2 * 4 * 3
    assert len(set((r["scenario"], *k) for r, k in zip(rows, _keys(rows), strict=True))) == len(rows)
    failed = [r for r in rows if r["success"] is False]
    assert len(failed) == 4 and all(r["failure"] == "no IK solution at the target" for r in failed)
    for r in rows:
        assert r["kpi_2_1_total_s"] == pytest.approx(r["kpi_1_1_detection_s"] + r["kpi_1_2_move_s"], abs=1e-9)
        assert r["planning_time_s"] == pytest.approx(0.5, abs=1e-12)
    stats = {(s["scenario"], s["planner"]): s for s in summarize(rows)}
    assert set(stats) == {(s, p) for s in ("a", "b", "all") for p in ("fast", "slow")}
    fast = stats[("a", "fast")]
    assert fast["blocks"] == 12 and fast["placed"] == 11 and fast["success_rate"] == pytest.approx(11 / 12)
    assert fast["runs"] == 4 and fast["runs_ok"] == 3
    assert (
        3.5 <= fast["kpi_1_2_move_s"]["median"] <= 4.5
        and 20.5 <= stats[("a", "slow")]["kpi_1_2_move_s"]["median"] <= 21.5
    )
    assert fast["kpi_1_2_move_s"]["p95"] >= fast["kpi_1_2_move_s"]["median"]
    assert stats[("all", "fast")]["blocks"] == 24
    text = res.summary.read_text()
    assert "| a | fast | 4 | 3 | 0 | 12 | 11 | 91.7 % | 75.0 % |" in text and "KPI 1-2 move" in text
    assert "| fast | 2 | no IK solution at the target |" in text  # failure reasons counted per planner
    assert set(res.plots) == {"kpis", "success"} and all(p.stat().st_size > 5000 for p in res.plots.values())


def test_crashing_job_is_recorded_and_the_sweep_goes_on(tmp_path):
    res = Sweep(_config(tmp_path, crashy_job, planners=("fast", "broken"), seeds=range(2))).run()
    assert res.status is SweepStatus.COMPLETE and res.done == 4 and res.crashed == 2
    rows = read_results(res.csv)
    crashed = [r for r in rows if r["planner"] == "broken"]
    assert len(crashed) == 2 and all(r["success"] is False for r in crashed)
    assert all(r["failure"] == "crashed: RuntimeError: planner exploded with a second line" for r in crashed)
    assert len([r for r in rows if r["planner"] == "fast"]) == 6
    # resume skips crashed jobs too: nothing runs again
    again = Sweep(_config(tmp_path, crashy_job, planners=("fast", "broken"), seeds=range(2))).run()
    assert again.done == 0 and again.skipped == 4 and len(read_results(res.csv)) == len(rows)
    # --rerun-crashed: the crashed jobs run again (now fixed), their old rows are replaced
    cfg = _config(tmp_path, fake_job, planners=("fast", "broken"), seeds=range(2))
    fixed = Sweep(SweepConfig(**{**cfg.__dict__, "rerun_crashed": True})).run()
    assert fixed.done == 2 and fixed.skipped == 2 and fixed.crashed == 0
    rows = read_results(res.csv)
    assert len(rows) == 12 and all(r["job_status"] == "ok" for r in rows) and len(set(_keys(rows))) == 12


def test_keyboard_interrupt_keeps_finished_rows_and_resume_completes(tmp_path):
    cfg = _config(tmp_path, interrupting_job, planners=("fast",), seeds=range(6))
    res = Sweep(cfg).run()
    assert res.status is SweepStatus.INTERRUPTED and res.done == 3
    rows = read_results(res.csv)
    assert sorted({r["seed"] for r in rows}) == [0, 1, 2] and len(rows) == 9
    res2 = Sweep(_config(tmp_path, fake_job, planners=("fast",), seeds=range(6))).run()
    assert res2.status is SweepStatus.COMPLETE and res2.skipped == 3 and res2.done == 3
    rows = read_results(res.csv)
    assert len(rows) == 18 and len(set(_keys(rows))) == 18  # nothing duplicated


def test_hard_killed_sweep_keeps_k_jobs_and_resumes_without_duplicates(tmp_path):
    scen = _scenario(tmp_path)
    code = textwrap.dedent(
        f"""
        from pathlib import Path
        from megapick.eval.sweep import Sweep, SweepConfig
        Sweep(SweepConfig(scenarios=({scen!r},), planners=("fast",), seeds=tuple(range(6)),
              out=Path({str(tmp_path / "out")!r}), workers=0, job="tests.eval.test_sweep:killing_job",
              plots=False)).run()
        """
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    csv_path = tmp_path / "out" / "results.csv"
    rows = read_results(csv_path)
    assert sorted({r["seed"] for r in rows}) == [0, 1, 2] and len(rows) == 9
    # a torn write (half a line) and a job with missing rows are dropped and run again
    with csv_path.open("a") as f:
        f.write("scen,fast,oracle,4,b0,X1-Y2-Z2,X1-Y2")
    res = Sweep(_config(tmp_path, fake_job, planners=("fast",), seeds=range(6), scenarios=[scen])).run()
    assert res.skipped == 3 and res.done == 3
    rows = read_results(csv_path)
    assert len(rows) == 18 and len(set(_keys(rows))) == 18
    lines = csv_path.read_text().splitlines()
    kept = [lines[0]] + [ln for ln in lines[1:] if not ln.startswith("scen,fast,oracle,5,b2")]
    csv_path.write_text("\n".join(kept) + "\n")  # seed 5 lost one of its 3 rows
    res = Sweep(_config(tmp_path, fake_job, planners=("fast",), seeds=range(6), scenarios=[scen])).run()
    assert res.done == 1 and res.skipped == 5
    rows = read_results(csv_path)
    assert len(rows) == 18 and len(set(_keys(rows))) == 18


def test_worker_processes_spawn_and_a_dying_worker_is_recorded(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    cfg = _config(
        tmp_path, "tests.eval.test_sweep:worker_killing_job", planners=("fast", "die"), seeds=range(2), workers=2
    )
    res = Sweep(cfg).run()
    assert res.status is SweepStatus.COMPLETE and res.done == 4 and res.crashed == 2
    rows = read_results(res.csv)
    assert len([r for r in rows if r["planner"] == "fast" and r["success"]]) == 6
    died = [r for r in rows if r["planner"] == "die"]
    assert len(died) == 2 and all(r["failure"] == "crashed: the worker process died" for r in died)


def test_config_misuse_raises(tmp_path):
    with pytest.raises(MegapickError, match="at least one"):
        SweepConfig(scenarios=(), planners=("a",), seeds=(0,), out=tmp_path)
    with pytest.raises(MegapickError, match="same name"):
        SweepConfig(scenarios=("x/s.yaml", "y/s.yaml"), planners=("a",), seeds=(0,), out=tmp_path)
    with pytest.raises(MegapickError, match="given twice"):
        SweepConfig(scenarios=("s.yaml",), planners=("a", "a"), seeds=(0,), out=tmp_path)
    res = Sweep(_config(tmp_path, "no_such_module:job", planners=("a",), seeds=(0,))).run()
    assert res.crashed == 1
    assert "cannot load the job runner" in read_results(res.csv)[0]["failure"]
    out = tmp_path / "other"
    out.mkdir()
    (out / "results.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(MegapickError, match="other columns"):
        Sweep(SweepConfig(scenarios=("s.yaml",), planners=("a",), seeds=(0,), out=out, workers=0, job=fake_job)).run()


def test_compare_cli_runs_resumes_and_rejects_bad_input(tmp_path, capsys):
    from megapick.cli import main

    scen = _scenario(tmp_path)
    out = tmp_path / "cmp"
    argv = ["compare", scen, "--planners", "fast,slow", "--seeds", "2", "--workers", "0"]
    argv += ["--job", "tests.eval.test_sweep:fake_job", "--out", str(out)]
    assert main(argv) == 0
    rows = read_results(out / "results.csv")
    assert len(rows) == 2 * 2 * 3 and (out / "summary.md").is_file() and (out / "compare_kpis.png").is_file()
    assert main(argv) == 0  # resume: nothing to run, nothing duplicated
    assert len(read_results(out / "results.csv")) == 12
    assert "resumed: 4 run(s)" in capsys.readouterr().out
    assert main(["compare", str(tmp_path / "missing.yaml"), "--out", str(out)]) == 2
    assert main(["compare", scen, "--seeds", "0", "--job", "tests.eval.test_sweep:fake_job", "--out", str(out)]) == 2
    assert "scenario file not found" in capsys.readouterr().err


def test_keyboard_interrupt_in_a_worker_process_stops_the_sweep(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    cfg = _config(tmp_path, "tests.eval.test_sweep:interrupting_job", planners=("fast",), seeds=range(6), workers=1)
    res = Sweep(cfg).run()
    assert res.status is SweepStatus.INTERRUPTED
    seeds = {r["seed"] for r in read_results(res.csv)}
    # the jobs before it finished; the interrupted one is not recorded (jobs queued behind it may have finished too)
    assert {0, 1, 2} <= seeds and 3 not in seeds and res.done == len(seeds)
    res = Sweep(
        _config(tmp_path, "tests.eval.test_sweep:fake_job", planners=("fast",), seeds=range(6), workers=1)
    ).run()
    rows = read_results(res.csv)
    assert res.status is SweepStatus.COMPLETE and len(rows) == 18 and len(set(_keys(rows))) == 18


def test_compare_cli_exit_status_when_a_job_crashes(tmp_path):
    from megapick.cli import main

    scen = _scenario(tmp_path)
    argv = ["compare", scen, "--planners", "fast,broken", "--seeds", "1", "--workers", "0", "--no-plots"]
    assert main(argv + ["--job", "tests.eval.test_sweep:crashy_job", "--out", str(tmp_path / "o")]) == 1
    assert not (tmp_path / "o" / "compare_kpis.png").exists()
