"""``megapick bench determinism``: results compared without wall times; refusals; a small campaign end to end."""

from __future__ import annotations

import json

import pytest

from megapick.cli import main
from megapick.eval.bench.determinism import fingerprint
from megapick.model.scenario import SCENARIOS_DIR


def _kpis(wall: float, placed: float) -> dict:
    return {
        "seed": 0,
        "wall_time_s": wall,
        "sim_time_s": 5.0,
        "extras": {"warm_up_s": wall},
        "blocks": [{"kpi_1_2_planning_s": wall, "placement_error_m": placed, "phases": {"plan_approach": wall}}],
    }


def test_fingerprint_ignores_wall_times_only() -> None:
    assert fingerprint(_kpis(1.0, 0.001)) == fingerprint(_kpis(7.5, 0.001))
    assert fingerprint(_kpis(1.0, 0.001)) != fingerprint(_kpis(1.0, 0.0011))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--planners", "rrtstar"], "spends a wall-clock budget"),
        (["--planners", "nope"], "nope"),
        (["--repeats", "0"], "--repeats must be >= 1"),
        (["--load", "-1"], "--load must be >= 0"),
        (["--scenario", "missing.yaml"], "missing.yaml"),
    ],
)
def test_bad_arguments_are_refused(argv: list[str], message: str, capsys) -> None:
    assert main(["bench", "determinism", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_two_repeats_beside_a_busy_loop_give_one_result(tmp_path, capsys) -> None:
    out = tmp_path / "d.json"
    argv = ["bench", "determinism", "--scenario", str(SCENARIOS_DIR / "assignment1.yaml"), "--planners", "rrtconnect"]
    argv += ["--seeds", "1", "--repeats", "2", "--load", "1", "--json", str(out)]
    assert main(argv) == 0, capsys.readouterr().out
    result = json.loads(out.read_text())
    assert result["failed"] == [] and result["pairs"] == [
        {"planner": "rrtconnect", "seed": 0, "runs": 2, "distinct": 1, "counts": [2]}
    ]
