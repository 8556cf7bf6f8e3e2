"""The same scenario, seed and planner give the same kpis.json, wall times aside, in separate processes and beside a
CPU-bound load (every OMPL query is seeded from the run's seed and its number; budgets count steps, not seconds)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from megapick.run.kpis import without_wall_times
from megapick.task.sampling_strategy import query_seed

RUN_TIMEOUT_S = 300  # s per run; a two-block run takes about 10 s on an idle core
LOAD_S = 240  # longest life of a busy loop (s): it is stopped when the run ends, this bounds it if the test dies
TWO_BLOCKS = """\
version: 1
name: two-blocks
description: Two random upright blocks of distinct classes, moved to their class targets.
seed: 3
random:
  count: 2
  classes: all
  distinct: true
  orientation: upright
"""


def _env() -> dict[str, str]:
    repo = Path(__file__).resolve().parents[2]
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(repo), os.environ.get("PYTHONPATH")])))


def _run(scenario: Path, out: Path) -> subprocess.Popen:
    """``megapick run SCENARIO --perception oracle --out OUT`` in a process of its own."""
    code = "import sys; from megapick.cli import main; sys.exit(main(sys.argv[1:]))"
    args = ["run", str(scenario), "--perception", "oracle", "--out", str(out)]
    return subprocess.Popen(
        [sys.executable, "-c", code, *args], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def _finish(proc: subprocess.Popen, out: Path) -> dict:
    log, _ = proc.communicate(timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 0, log[-3000:]
    return json.loads((out / "kpis.json").read_text(encoding="utf-8"))


def _busy_loop() -> subprocess.Popen:
    """A process that keeps one core busy for at most ``LOAD_S`` seconds."""
    code = f"import time\nend = time.monotonic() + {LOAD_S}\nwhile time.monotonic() < end:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", code])


def test_query_seeds_differ_by_query_and_by_run_and_repeat() -> None:
    seeds = [[query_seed(run, i) for i in range(50)] for run in range(4)]
    flat = [s for row in seeds for s in row]
    assert len(set(flat)) == len(flat)
    assert all(0 <= s < 2**31 for s in flat)
    assert seeds[2] == [query_seed(2, i) for i in range(50)]


def test_wall_time_fields_are_left_out_and_nothing_else() -> None:
    kpis = {
        "seed": 1,
        "sim_time_s": 3.0,
        "wall_time_s": 9.0,
        "extras": {"warm_up_s": 0.4, "false_detections": 0},
        "blocks": [
            {
                "kpi_1_2_motion_s": 2.0,
                "kpi_1_2_planning_s": 0.3,
                "path_length_rad": 4.0,
                "phases": {"plan_transfer": 0.1, "perception_render": 0.2, "transfer": 1.0},
            }
        ],
    }
    assert without_wall_times(kpis) == {
        "seed": 1,
        "sim_time_s": 3.0,
        "extras": {"false_detections": 0},
        "blocks": [{"kpi_1_2_motion_s": 2.0, "path_length_rad": 4.0, "phases": {"transfer": 1.0}}],
    }


@pytest.mark.slow
def test_the_same_run_gives_the_same_kpis_in_another_process_and_under_load(tmp_path: Path) -> None:
    scenario = tmp_path / "two_blocks.yaml"
    scenario.write_text(TWO_BLOCKS, encoding="utf-8")
    first = _finish(_run(scenario, tmp_path / "a"), tmp_path / "a")
    assert first["blocks_total"] == 2 and first["blocks_placed"] == 2, first
    second = _finish(_run(scenario, tmp_path / "b"), tmp_path / "b")
    load = [_busy_loop() for _ in range(max(2, os.cpu_count() or 1))]
    try:
        loaded = _finish(_run(scenario, tmp_path / "c"), tmp_path / "c")
    finally:
        for proc in load:
            proc.kill()
            proc.wait()
    assert without_wall_times(second) == without_wall_times(first)
    assert without_wall_times(loaded) == without_wall_times(first)
