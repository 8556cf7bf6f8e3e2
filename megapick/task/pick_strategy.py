"""The interface of a motion strategy: how the stages of one (grasp, place) pair are planned and timed.

``megapick.task.motion.MotionPlanner`` chooses the grasp and tries the (grasp, place) pairs in turn; a
strategy plans the motion of one pair. There are two, chosen by the planner spec's kind
(``megapick.task.transfer_planners``): ``sampling`` (:mod:`megapick.task.sampling_strategy`) and
``seed-linear`` (:mod:`megapick.task.seed_linear_strategy`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from megapick.model.detected_block import DetectedBlock
from megapick.task.grasps import GraspChoice, GraspConfig
from megapick.task.motion_config import MotionConfig
from megapick.task.motion_plan import MotionStatus
from megapick.task.scene import Scene
from megapick.task.segment_timing import SegmentTimer
from megapick.task.stages import Segment
from megapick.task.tool_lines import ToolLinePlanner
from megapick.task.transfer_planners import TransferPlanner
from planning.collision import CollisionChecker
from planning.robot import RobotModel
from planning.trajopt import TrajOptResult


@dataclass(frozen=True)
class PickRequest:
    """One pick-and-place to plan, with its planning scene.

    Attributes:
        q_start: (6,) arm configuration at the start (rad).
        block: the block to pick (its detected pose).
        others: every other detected block (obstacles).
        target: (3,) bottom-face centre at the destination, stack height included (m).
        scene: the planning scene of the block and the others.
        open_checker: ``opening (m) -> CollisionChecker`` of the scene without the block to pick, the fingers at
            that opening (cached: the grasp planner asks for the same ones).
        place_ignored: blocks the place and the retreat leave out besides the stack below the target (the
            bricks of a construction built so far, which the build order's grip clears).
    """

    q_start: np.ndarray
    block: DetectedBlock
    others: tuple[DetectedBlock, ...]
    target: np.ndarray
    scene: Scene
    open_checker: Callable[[float], CollisionChecker]
    place_ignored: tuple[DetectedBlock, ...] = ()


@dataclass(frozen=True)
class PairPlan:
    """The motion of one (grasp, place) pair: the segments in order, or the status and reason of the failure."""

    status: MotionStatus
    segments: tuple[Segment, ...] = ()
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status is MotionStatus.OK


@dataclass(frozen=True)
class StrategyTools:
    """What every strategy is built from: the motion planner's settings and solvers.

    Attributes:
        spec: the application planner.
        robot: the arm.
        config: motion settings.
        grasp_config: grasp settings (the approach height above the grasp and the release).
        tool_lines: straight tool lines as joint paths.
        timer: TOPP-RA timing of joint paths into segments.
        seed: seed of the strategy's randomness.
    """

    spec: TransferPlanner
    robot: RobotModel
    config: MotionConfig
    grasp_config: GraspConfig
    tool_lines: ToolLinePlanner
    timer: SegmentTimer
    seed: int = 0


class PickAndPlaceStrategy(ABC):
    """Plans the segments of one (grasp, place) pair of a pick-and-place.

    Args:
        tools: the motion planner's settings and solvers (kept as attributes of the same names).

    Attributes:
        checks_grasps: the grasp planner checks the grasp and place poses for collisions.
    """

    checks_grasps: bool

    def __init__(self, tools: StrategyTools) -> None:
        self.spec = tools.spec
        self.robot = tools.robot
        self.config = tools.config
        self.grasp_config = tools.grasp_config
        self.tool_lines = tools.tool_lines
        self.timer = tools.timer
        self.seed = int(tools.seed)
        self.optimized: list[TrajOptResult] = []  # the free moves' trajectory optimisations, in order

    @property
    @abstractmethod
    def alternatives(self) -> int:
        """How many (grasp, place) pairs are tried, best first, before the pick is given up."""

    @classmethod
    def default_grasp_config(cls, config: MotionConfig) -> GraspConfig:
        """The grasp settings the strategy uses unless it is given others."""
        return GraspConfig(sigma_min_margin=config.sigma_min_margin)

    def ranked(self, choice: GraspChoice, q_start: np.ndarray) -> GraspChoice:
        """The choice with its (grasp, place) pairs in the order to try them (the grasp planner's by default)."""
        return choice

    @abstractmethod
    def plan_pair(self, request: PickRequest, choice: GraspChoice, timings: dict[str, float]) -> PairPlan:
        """The segments of :data:`megapick.task.stages.PICK_AND_PLACE` for the choice's pick and place.

        Args:
            request: the pick-and-place and its scene.
            choice: an OK grasp choice; its ``pick`` and ``place`` are the pair to plan.
            timings: wall times (s) by part, added to in place.
        """
