"""The planned pick-and-place of one block: its segments in order, with a status and a reason."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from megapick.task.grasps import GraspChoice
from megapick.task.stages import Segment


class MotionStatus(Enum):
    """Outcome of planning one pick-and-place."""

    OK = "ok"
    NO_GRASP = "no_grasp"
    PLAN_FAILED = "plan_failed"
    CARTESIAN_FAILED = "cartesian_failed"
    TIMING_FAILED = "timing_failed"
    COLLISION = "collision"


@dataclass(frozen=True)
class MotionPlan:
    """A planned pick-and-place: segments in order, with status and reason.

    Attributes:
        status: outcome.
        segments: the planned stages in order (empty unless OK).
        grasp: the grasp choice the segments realise (the failing choice when it is not OK; ``None`` when no
            grasp was chosen).
        reason: why planning failed ("" when OK).
        planning_s: wall time of the whole planning (s).
        target: (3,) bottom-face centre at the destination (m).
        target_yaw: destination yaw (rad).
        timings: wall times of its parts (s), by name (``grasp``, ``lines``, ``approach``, ...).
    """

    status: MotionStatus
    segments: tuple[Segment, ...] = ()
    grasp: GraspChoice | None = None
    reason: str = ""
    planning_s: float = 0.0
    target: np.ndarray | None = None
    target_yaw: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status is MotionStatus.OK

    @property
    def path_length(self) -> float:
        """Joint-space length of the timed segments (rad)."""
        return float(sum(s.path_length for s in self.segments))

    @property
    def min_sigma(self) -> float:
        """Smallest ``sigma_min`` along the segments (nan without a timed segment)."""
        vals = [s.min_sigma for s in self.segments if not math.isnan(s.min_sigma)]
        return float(min(vals)) if vals else math.nan

    @property
    def motion_time(self) -> float:
        """Sum of the timed segments' durations (s) (gripper waits excluded)."""
        return float(sum(s.duration for s in self.segments))
