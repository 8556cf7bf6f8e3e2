"""The pick sequence as data: the stages of one pick-and-place, and a stage once planned (``Segment``).

A pick-and-place runs :data:`PICK_AND_PLACE`, in order:

1. ``approach``: from the current configuration to the pose above the block (free move, fingers opening);
2. ``descend``: straight down to the grasp (tool line);
3. ``close``: the gripper closes with the scenario's force;
4. ``lift``: straight up (tool line, holding the block);
5. ``transfer``: to the pose above the place pose (free move, holding);
6. ``place``: straight down to the release pose (tool line, holding);
7. ``open``: the gripper opens;
8. ``retreat``: straight up.

``back off`` is the way out after a pick that failed at the block: a tool line straight up. A stage's value
is the name that progress events, traces and ``kpis.json`` carry.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from megapick.errors import MegapickError
from planning.trajectory import Trajectory


class StageKind(Enum):
    """How a stage moves the arm."""

    FREE = "free"  # a free move between two configurations (the planner's)
    LINE = "line"  # a straight tool line
    GRIPPER = "gripper"  # the arm stands still while the fingers move


class GripperAction(Enum):
    """A command to the fingers."""

    OPEN = "open"
    CLOSE = "close"


class Stage(Enum):
    """One stage of a pick-and-place; the value is the name written to events, traces and KPI phases."""

    APPROACH = "approach"
    DESCEND = "descend"
    CLOSE = "close"
    LIFT = "lift"
    TRANSFER = "transfer"
    PLACE = "place"
    OPEN = "open"
    RETREAT = "retreat"
    BACK_OFF = "back off"

    @property
    def kind(self) -> StageKind:
        """Free move, straight tool line or gripper step."""
        return _KIND[self]

    @property
    def holding(self) -> bool:
        """The block is in the fingers during this stage (from the close to the open)."""
        return self in _HOLDING

    @property
    def gripper(self) -> GripperAction | None:
        """The gripper command of the stage: the action of a gripper step, the command a move issues as it
        starts (the approach opens the fingers), else ``None``."""
        return _GRIPPER.get(self)

    @property
    def retraces(self) -> Stage | None:
        """The stage whose straight line this one runs backwards (the lift the descent, the retreat the place)."""
        return _RETRACES.get(self)

    @property
    def at_block(self) -> bool:
        """The fingers are at the block to pick during this stage (from the descent to the lift)."""
        return self in _AT_BLOCK


_KIND = {
    Stage.APPROACH: StageKind.FREE,
    Stage.DESCEND: StageKind.LINE,
    Stage.CLOSE: StageKind.GRIPPER,
    Stage.LIFT: StageKind.LINE,
    Stage.TRANSFER: StageKind.FREE,
    Stage.PLACE: StageKind.LINE,
    Stage.OPEN: StageKind.GRIPPER,
    Stage.RETREAT: StageKind.LINE,
    Stage.BACK_OFF: StageKind.LINE,
}
_HOLDING = frozenset({Stage.CLOSE, Stage.LIFT, Stage.TRANSFER, Stage.PLACE})
_GRIPPER = {Stage.APPROACH: GripperAction.OPEN, Stage.CLOSE: GripperAction.CLOSE, Stage.OPEN: GripperAction.OPEN}
_RETRACES = {Stage.LIFT: Stage.DESCEND, Stage.RETREAT: Stage.PLACE}
_AT_BLOCK = frozenset({Stage.DESCEND, Stage.CLOSE, Stage.LIFT})

PICK_AND_PLACE: tuple[Stage, ...] = (
    Stage.APPROACH,
    Stage.DESCEND,
    Stage.CLOSE,
    Stage.LIFT,
    Stage.TRANSFER,
    Stage.PLACE,
    Stage.OPEN,
    Stage.RETREAT,
)


def motions(sequence: Sequence[Stage]) -> list[tuple[Stage, ...]]:
    """The sequence cut at its gripper steps: each run of consecutive moves is one motion (the arm stops only
    at its end, when the moves are timed together), and each gripper step stands alone.

    Example: :data:`PICK_AND_PLACE` gives ``(approach, descend), (close,), (lift, transfer, place), (open,),
    (retreat,)``.
    """
    out: list[tuple[Stage, ...]] = []
    run: list[Stage] = []
    for stage in sequence:
        if stage.kind is StageKind.GRIPPER:
            if run:
                out.append(tuple(run))
                run = []
            out.append((stage,))
        else:
            run.append(stage)
    if run:
        out.append(tuple(run))
    return out


@dataclass(frozen=True)
class Segment:
    """One stage of a pick-and-place, planned (and timed, for a move).

    Attributes:
        stage: which stage.
        trajectory: timed joint trajectory (``None`` for gripper steps).
        opening: finger opening (m) of the gripper command (``stage.gripper``): what ``open`` and the approach
            open the fingers to.
        planning_s: wall time spent planning and timing it (s).
        path_length: joint-space length of the timed path (rad).
        min_sigma: smallest ``sigma_min`` along it.
        path: (k, 6) geometric joint path (rad) of a straight or planned move, for reuse in reverse; ``None``
            for the seed's lines and gripper steps.
        settle: the arm comes to rest at the end (``False``: the next segment continues the motion).

    Raises:
        MegapickError: ``stage`` is not a :class:`Stage`, or a gripper step carries a trajectory.
    """

    stage: Stage
    trajectory: Trajectory | None = None
    opening: float = 0.0
    planning_s: float = 0.0
    path_length: float = 0.0
    min_sigma: float = math.nan
    path: np.ndarray | None = None
    settle: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.stage, Stage):
            raise MegapickError(f"a segment's stage must be a Stage, got {self.stage!r}")
        if self.stage.kind is StageKind.GRIPPER and self.trajectory is not None:
            raise MegapickError(f"the gripper step {self.stage.value!r} cannot carry a trajectory")

    @property
    def gripper(self) -> GripperAction | None:
        """The gripper command of the segment's stage (see :attr:`Stage.gripper`)."""
        return self.stage.gripper

    @property
    def holding(self) -> bool:
        """The block is in the fingers during this segment."""
        return self.stage.holding

    @property
    def duration(self) -> float:
        """Duration of the trajectory (s); 0 for a gripper step."""
        return float(self.trajectory.duration) if self.trajectory is not None else 0.0
