"""Injected faults end to end in physics: the loop meets them as it would meet the real event and recovers."""

from __future__ import annotations

import pytest

from megapick.model.scenario import parse_scenario
from megapick.run.pipeline import PipelineConfig, run_scenario

BLOCK = {"class": "X1-Y2-Z2", "id": "b", "pose": {"x": 0.22, "y": 0.6, "yaw": 0.3}}
NEAR = {"class": "X1-Y2-Z2", "id": "b", "pose": {"x": 0.62, "y": 0.5, "yaw": 0.3}}  # its transfer stays over the table


def _scenario(name: str, faults: list[dict], block: dict = BLOCK):
    data = {"version": 1, "name": name, "seed": 0, "perception": "oracle", "blocks": [block], "faults": faults}
    return parse_scenario(data, source=f"<test {name}>")


@pytest.mark.slow
def test_a_block_that_slips_out_mid_transfer_stops_the_arm_and_is_picked_again():
    rec = run_scenario(_scenario("slip", [{"kind": "slip"}], NEAR))
    (fault,) = rec.extras["faults"]
    assert fault["kind"] == "slip" and fault["block"] == "b"
    assert "slipped out" in fault["response"] and "Ruckig" in fault["response"]
    b = rec.block("b")
    assert fault["recovered"] and b.success and b.retries >= 1, b.failure
    assert b.placement_error_m <= parse_scenario({"random": {"count": 1}}, source="t").tolerances.position


@pytest.mark.slow
@pytest.mark.parametrize("perception", ["oracle", "detector"])
def test_a_block_that_slips_off_the_table_is_reported_so(perception):
    """The oracle reports it on the floor; the detector does not see it again, and the record says where the
    cell found it."""
    block = BLOCK if perception == "oracle" else {**BLOCK, "pose": {"x": 0.2, "y": 0.65, "yaw": 0.0}}
    rec = run_scenario(_scenario("slip-off", [{"kind": "slip"}], block).with_overrides(perception=perception))
    b = rec.block("b")
    assert not b.success and "fell off the table" in b.failure, b.failure
    if perception == "detector":
        assert b.failure.startswith("not detected again") and "slipped out" in b.failure, b.failure
    assert not rec.extras["faults"][0]["recovered"]


@pytest.mark.slow
def test_without_a_retry_the_slipped_block_fails_with_the_reason():
    rec = run_scenario(_scenario("slip-no-retry", [{"kind": "slip"}], NEAR), config=PipelineConfig(max_retries=0))
    assert not rec.block("b").success
    assert "slipped out" in rec.block("b").failure
    assert not rec.extras["faults"][0]["recovered"]


@pytest.mark.slow
def test_a_lost_frame_and_a_missed_detection_are_looked_past():
    rec = run_scenario(_scenario("frames", [{"kind": "drop_frame"}, {"kind": "miss_detection"}]))
    kinds = [f["kind"] for f in rec.extras["faults"]]
    assert kinds == ["drop_frame", "miss_detection"]
    assert all(f["recovered"] for f in rec.extras["faults"]) and rec.block("b").success


@pytest.mark.slow
def test_without_looking_again_a_lost_frame_ends_the_run_with_the_block_unmoved():
    rec = run_scenario(_scenario("frames-no-look", [{"kind": "drop_frame"}]), config=PipelineConfig(look_again=0))
    b = rec.block("b")
    assert not b.success and b.failure  # accounted for, with a reason
    assert not rec.extras["faults"][0]["recovered"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "fault",
    [
        {"kind": "nudge", "distance": [0.015, 0.02]},
        {"kind": "weak_grasp"},
        {"kind": "noisy_frame", "distance": [0.006, 0.008]},
    ],
)
def test_a_pushed_block_a_weak_grasp_and_a_noisy_frame_are_recovered(fault):
    rec = run_scenario(_scenario(fault["kind"], [fault]))
    (f,) = rec.extras["faults"]
    assert f["kind"] == fault["kind"] and f["detail"]
    assert rec.block("b").success and f["recovered"], (rec.block("b").failure, f)


@pytest.mark.slow
def test_a_neighbour_knocked_over_is_turned_back_up_and_placed():
    """The first block's approach fells the other one, 12 cm away, into a lying pose; the loop sees it lying
    and carries it to its target all the same. Alone on the table, a block's knock_over strikes nothing."""
    near = {"class": "X1-Y3-Z2", "id": "n", "pose": {"x": 0.62, "y": 0.62, "yaw": 0.0}}
    data = {
        "version": 1,
        "name": "knock",
        "seed": 0,
        "perception": "oracle",
        "blocks": [NEAR, near],
        "faults": [{"kind": "knock_over"}],
    }
    rec = run_scenario(parse_scenario(data, source="<test knock>"))
    faults = rec.extras["faults"]
    assert len(faults) == 1, faults  # the second block has no neighbour left standing
    (f,) = faults
    lying = ("side_x_pos", "side_x_neg", "side_y_pos", "side_y_neg", "upside_down")
    assert f["kind"] == "knock_over" and f["detail"].split(": ")[-1] in lying
    fell = rec.block(f["block"])
    assert fell.start_resting == "upright"  # it stood when the run began
    assert f["recovered"] and fell.success and rec.success, (fell.failure, f)
    alone = run_scenario(_scenario("knock-alone", [{"kind": "knock_over"}], NEAR))
    assert alone.extras["faults"] == [] and alone.block("b").success


@pytest.mark.slow
def test_a_look_during_the_approach_sees_a_pushed_block_before_the_fingers_meet_it():
    """A block pushed 15-20 mm as the approach starts is seen in the frame taken 70 % into the approach: the
    arm stops in the air, over the block, and the pick is planned again; nothing touches the block before
    the grasp. Without the look, the same push is met by the fingers (a contact stop) or by the grasp."""
    nudge = [{"kind": "nudge", "distance": [0.015, 0.02]}]
    rec = run_scenario(_scenario("look", nudge))
    b = rec.block("b")
    (why,) = rec.extras["retry_reasons"]["b"]
    assert "mm from where it was planned" in why and "stopped on its path" in why, why
    assert 15.0 - 1.0 <= float(why.split("the block is ")[1].split(" mm")[0]) <= 20.0 + 1.0
    assert b.success and b.collisions == 0 and rec.extras["faults"][0]["recovered"]
    assert "back_offs" not in rec.extras  # stopped in the air: nothing to back off from
    blind = run_scenario(_scenario("blind", nudge), config=PipelineConfig(look_at=None))
    reasons = blind.extras["retry_reasons"]["b"]
    assert not any("where it was planned" in r for r in reasons), reasons
