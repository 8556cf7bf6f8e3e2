"""Regrasp sequences of poses (megapick.task.regrasp)."""

from __future__ import annotations

import pytest

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG, STABILITY_MARGIN
from megapick.task.block_grasps import block_grasps
from megapick.task.regrasp import RegraspPlanner

PLANNER = RegraspPlanner()
CASES = [(name, p.name) for name, cls in CATALOG.items() for p in cls.resting_poses]


@pytest.mark.parametrize(("name", "resting"), CASES)
def test_each_stable_pose_gets_a_sequence_or_a_reason(name: str, resting: str) -> None:
    seqs = PLANNER.sequences(name, resting)
    if not seqs:
        why = PLANNER.why_none(name, resting)
        assert name in why and resting in why
        return
    cls = CATALOG[name]
    stable = {p.name: p for p in cls.resting_poses}
    grasps = {g.name: g for g in block_grasps(name)}
    shortest = seqs[0].transfers
    for seq in seqs:
        assert seq.poses[0] == resting and seq.poses[-1] == "upright"
        assert seq.transfers >= shortest
        assert len(set(seq.poses)) == len(seq.poses)  # no pose twice
        for i, (a, b) in enumerate(zip(seq.poses[:-1], seq.poses[1:], strict=True)):
            assert seq.grasps[i], (seq.poses, i)
            for g in seq.grasps[i]:
                assert {a, b} <= grasps[g].serves
        for mid in seq.poses[1:-1]:  # every intermediate pose is stable
            assert stable[mid].margin >= STABILITY_MARGIN
        assert seq.regrasps == max(0, seq.transfers - 1)


def test_lying_blocks_need_at_most_one_regrasp_and_upside_down_ones_one() -> None:
    for name, cls in CATALOG.items():
        for p in cls.resting_poses:
            seqs = PLANNER.sequences(name, p.name)
            if not seqs:
                continue
            if p.name == "upright":
                assert seqs[0].transfers == 0
            else:
                assert seqs[0].regrasps <= 1, (name, p.name, seqs[0].describe())


def test_a_low_block_upside_down_cannot_be_turned_and_says_why() -> None:
    # X1-Y2-Z1 rests stably only upright and upside down: a half turn in one carry is out of the gripper's reach
    assert PLANNER.sequences("X1-Y2-Z1", "upside_down") == []
    why = PLANNER.why_none("X1-Y2-Z1", "upside_down")
    assert "half turn" in why and "upright, upside_down" in why


def test_a_pose_that_is_not_stable_is_refused_with_a_reason() -> None:
    assert PLANNER.sequences("X1-Y2-Z1", "side_x_pos") == []
    assert "none of the stable poses" in PLANNER.why_none("X1-Y2-Z1", "side_x_pos")
    assert PLANNER.sequences("X1-Y2-Z2", "tilted") == []


def test_unknown_class_and_bad_settings_raise() -> None:
    with pytest.raises(MegapickError, match="unknown block class"):
        PLANNER.sequences("X9-Y9", "upright")
    with pytest.raises(MegapickError, match="extra_transfers"):
        RegraspPlanner(extra_transfers=-1)
