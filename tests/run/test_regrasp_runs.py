"""Blocks in any resting pose turned upright by regrasps, and same-class towers, end to end in physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from megapick.model.scenario import parse_scenario
from megapick.run.pipeline import PipelineConfig, run_scenario


def _scenario(name: str, blocks: list[dict], targets: dict | None = None):
    data = {"version": 1, "name": name, "seed": 0, "perception": "oracle", "blocks": blocks}
    if targets:
        data["targets"] = targets
    return parse_scenario(data, source=f"<test {name}>")


LYING = [
    {"class": "X1-Y2-Z2", "id": "lying", "pose": {"x": 0.30, "y": 0.55, "yaw": 0.5, "resting": "side_x_pos"}},
    {"class": "X2-Y2-Z2", "id": "flipped", "pose": {"x": 0.65, "y": 0.40, "yaw": 0.3, "resting": "upside_down"}},
]


@pytest.mark.slow
def test_a_lying_and_an_upside_down_block_end_upright_at_their_targets() -> None:
    scenario = _scenario("turn-upright", LYING)
    rec = run_scenario(scenario)
    tol = scenario.tolerances
    lying, flipped = rec.block("lying"), rec.block("flipped")
    assert rec.success, [(b.id, b.failure) for b in rec.blocks]
    for b in (lying, flipped):
        assert b.placement_error_m <= tol.position and b.yaw_error_rad <= tol.yaw
        assert b.collisions == 0
        assert b.steps[-1].startswith(("side", "upright")) and "upright at the target" in b.steps[-1]
    assert lying.start_resting == "side_x_pos" and flipped.start_resting == "upside_down"
    # a half turn takes two carries: one put-down on a free spot in between
    assert flipped.regrasps >= 1 and len(flipped.steps) == flipped.regrasps + 1
    assert "measured" in flipped.steps[0]
    assert lying.regrasps <= 1


@pytest.mark.slow
def test_without_regrasps_the_same_blocks_fail_with_the_reason() -> None:
    rec = run_scenario(_scenario("turn-upright-off", LYING), config=PipelineConfig(regrasp=False))
    for b in rec.blocks:
        assert not b.success
        assert "regrasps are off" in b.failure


@pytest.mark.slow
def test_a_three_block_tower_of_one_class_stands_at_the_end() -> None:
    blocks = [
        {"class": "X1-Y2-Z2", "id": f"t{i}", "pose": {"x": x, "y": y, "yaw": yaw}}
        for i, (x, y, yaw) in enumerate(((0.30, 0.50, 0.2), (0.42, 0.62, -0.6), (0.20, 0.62, 1.1)))
    ]
    scenario = _scenario("tower", blocks)
    rec = run_scenario(scenario)
    assert rec.success, [(b.id, b.failure) for b in rec.blocks]
    levels = sorted(b.stack_level for b in rec.blocks)
    assert levels == [0, 1, 2]
    for b in rec.blocks:  # measured again at the end of the run
        assert b.placement_error_m <= 0.003 and b.yaw_error_rad <= math.radians(3)
        assert b.collisions == 0
    z = sorted(b.final_position[2] for b in rec.blocks)
    np.testing.assert_allclose(np.diff(z), 0.0379, atol=0.002)  # studs seated in the block above
