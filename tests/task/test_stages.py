"""The pick sequence as data (megapick.task.stages): stage names, kinds, holding, gripper commands, segments."""

from __future__ import annotations

import numpy as np
import pytest

from megapick.errors import MegapickError
from megapick.task.stages import PICK_AND_PLACE, GripperAction, Segment, Stage, StageKind, motions
from planning.trajectory import SampledTrajectory


def test_the_stage_values_are_the_phase_names_written_to_events_and_kpis() -> None:
    names = ["approach", "descend", "close", "lift", "transfer", "place", "open", "retreat"]
    assert [s.value for s in PICK_AND_PLACE] == names
    assert Stage.BACK_OFF.value == "back off"
    assert Stage("lift") is Stage.LIFT


def test_an_unknown_stage_name_is_refused() -> None:
    with pytest.raises(ValueError, match="teleport"):
        Stage("teleport")


def test_kinds_holding_and_gripper_commands() -> None:
    kinds = [s.kind for s in PICK_AND_PLACE]
    F, L, G = StageKind.FREE, StageKind.LINE, StageKind.GRIPPER
    assert kinds == [F, L, G, L, F, L, G, L]
    assert Stage.BACK_OFF.kind is L
    # the block is held from the close to the open
    assert [s for s in PICK_AND_PLACE if s.holding] == [Stage.CLOSE, Stage.LIFT, Stage.TRANSFER, Stage.PLACE]
    assert not Stage.BACK_OFF.holding
    assert Stage.CLOSE.gripper is GripperAction.CLOSE and Stage.OPEN.gripper is GripperAction.OPEN
    assert Stage.APPROACH.gripper is GripperAction.OPEN  # the fingers open while the arm approaches
    assert [s for s in Stage if s.gripper is None] == [
        Stage.DESCEND,
        Stage.LIFT,
        Stage.TRANSFER,
        Stage.PLACE,
        Stage.RETREAT,
        Stage.BACK_OFF,
    ]
    assert Stage.LIFT.retraces is Stage.DESCEND and Stage.RETREAT.retraces is Stage.PLACE
    assert Stage.TRANSFER.retraces is None
    assert [s for s in Stage if s.at_block] == [Stage.DESCEND, Stage.CLOSE, Stage.LIFT]


def test_motions_cut_the_sequence_at_the_gripper_steps() -> None:
    A, D, C, L, T, P, O, R = PICK_AND_PLACE
    assert motions(PICK_AND_PLACE) == [(A, D), (C,), (L, T, P), (O,), (R,)]
    assert motions([C, O]) == [(C,), (O,)]
    assert motions([]) == []
    # every stage once, in order
    assert [s for m in motions(PICK_AND_PLACE) for s in m] == list(PICK_AND_PLACE)


def test_a_segment_takes_its_gripper_command_and_holding_from_its_stage() -> None:
    traj = SampledTrajectory.hold(np.zeros(6), 0.5)
    approach = Segment(stage=Stage.APPROACH, trajectory=traj, opening=0.04)
    assert approach.gripper is GripperAction.OPEN and not approach.holding and approach.duration == 0.5
    close = Segment(stage=Stage.CLOSE, opening=0.04)
    assert close.gripper is GripperAction.CLOSE and close.holding and close.duration == 0.0
    assert Segment(stage=Stage.TRANSFER, trajectory=traj).holding


def test_a_segment_with_a_stage_name_instead_of_a_stage_is_refused() -> None:
    with pytest.raises(MegapickError, match="'lift'"):
        Segment(stage="lift")  # type: ignore[arg-type]


def test_a_gripper_step_with_a_trajectory_is_refused() -> None:
    with pytest.raises(MegapickError, match="'close'"):
        Segment(stage=Stage.CLOSE, trajectory=SampledTrajectory.hold(np.zeros(6), 0.5))
