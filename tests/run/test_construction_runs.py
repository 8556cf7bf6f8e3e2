"""Constructions built end to end in physics: the tower of designs/tower.yaml, and a design that cannot be built."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from megapick.model.scenario import SCENARIOS_DIR, parse_scenario
from megapick.run.pipeline import PipelineConfig, run_scenario


def _scenario(tmp_path: Path, design: str | dict) -> object:
    if isinstance(design, dict):
        p = tmp_path / "design.yaml"
        p.write_text(yaml.safe_dump(design), encoding="utf-8")
        design = str(p)
    data = {"name": "build", "construction": design, "random": {"orientation": "upright", "min_spacing": 0.04}}
    return parse_scenario(data, source=str(tmp_path / "build.yaml"))


@pytest.mark.slow
def test_the_tower_is_built_seated_and_stands_after_the_jolt(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, str(SCENARIOS_DIR / "designs" / "tower.yaml"))
    config = PipelineConfig()
    run = run_scenario(scenario, perception="oracle", seed=0, config=config)
    c = run.construction
    assert c is not None and c["design"] == "tower"
    assert run.success, [b.failure for b in run.blocks]
    assert c["ok"] and c["complete"] and c["bricks_placed"] == 4 and c["standing"] and c["standing_after_jolt"]
    assert c["push_worst_m"] is not None  # measured (a tall tower may rock under the push: not judged here)
    for row in c["bricks"]:
        assert row["position_error_m"] <= config.seat_position
        assert abs(row["z_error_m"]) <= config.seat_height
        assert row["after_jolt"]["position_error_m"] <= config.seat_position
    assert sum(b.collisions for b in run.blocks) == 0
    assert sorted(b.brick for b in run.blocks) == ["t0", "t1", "t2", "t3"]
    assert c["built_order"] == c["build_order"]


@pytest.mark.slow
@pytest.mark.parametrize("stud_fit", [True, False])
def test_a_running_bond_wall_holds_under_pushes_only_with_the_stud_fit(stud_fit: bool) -> None:
    config = PipelineConfig(stud_fit=stud_fit)
    scenario = parse_scenario(
        {"construction": "designs/wall.yaml", "random": {"min_spacing": 0.04}}, source=str(SCENARIOS_DIR / "w.yaml")
    )
    run = run_scenario(scenario, perception="oracle", seed=0, config=config)
    c = run.construction
    assert c is not None and c["complete"], [b.failure for b in run.blocks]
    # bricks on flat tops are placed and stand just as well: what the fit adds is holding them in place
    assert c["standing"]
    assert run.success and c["ok"]
    if stud_fit:
        assert c["holds_under_push"] and c["push_worst_m"] <= config.seat_position
    else:
        assert not c["holds_under_push"] and c["push_worst_m"] > 10 * config.seat_position


def test_a_design_that_cannot_be_built_fails_every_block_with_the_reason(tmp_path: Path) -> None:
    design = {
        "origin": {"x": 0.66, "y": 0.58},
        "bricks": [
            {"id": "A", "class": "X1-Y2-Z2", "at": [0, 0, 0]},
            {"id": "B", "class": "X1-Y2-Z2", "at": [1, 0, 0]},
        ],
    }
    run = run_scenario(_scenario(tmp_path, design), perception="oracle", seed=0)
    assert not run.success and run.blocks_placed == 0 and run.blocks_total == 2
    assert run.construction is not None and not run.construction["complete"]
    for b in run.blocks:
        assert b.failure is not None and "cannot be built" in b.failure and "fingers would meet" in b.failure
