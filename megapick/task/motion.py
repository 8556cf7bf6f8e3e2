"""Motion of one pick-and-place: the entry point the pipeline uses (:class:`MotionPlanner`).

The stages (approach, descend, close, lift, transfer, place, open, retreat) are data in
:mod:`megapick.task.stages`; the result is a :class:`~megapick.task.motion_plan.MotionPlan`. The planner
chooses the grasp and place poses (:mod:`megapick.task.grasps`) and tries the (grasp, place) pairs in turn; the
motion of one pair comes from the strategy of the planner spec's kind (:mod:`megapick.task.pick_strategy`):

- ``sampling`` (``rrtconnect``, ``aorrtc``, ...): OMPL paths for the free moves, straight tool lines near
  the blocks, collision-checked and timed with TOPP-RA (:mod:`megapick.task.sampling_strategy`);
- ``seed-linear``: the seed's straight tool-space lines through its checkpoints, not collision-checked, as
  the seed did (:mod:`megapick.task.seed_linear_strategy`).

The planning scene (:mod:`megapick.task.scene`), the arm models (:mod:`megapick.task.arm_models`), the timing
(:mod:`megapick.task.segment_timing`) and the settings (:mod:`megapick.task.motion_config`) live in their own
modules; the names this module held before are re-exported here.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence

import numpy as np

from megapick import TCP_FRAME
from megapick.model.catalog import CATALOG
from megapick.model.detected_block import DetectedBlock
from megapick.model.scenario import RobotLimits
from megapick.model.workcell import TABLE, Box
from megapick.task.arm_models import FINGER_JOINTS_LOCKED, ArmModels
from megapick.task.block_grasps import block_grasps, world_candidates
from megapick.task.grasps import GraspChoice, GraspConfig, GraspPlanner, grasp_candidates
from megapick.task.motion_config import MotionConfig
from megapick.task.motion_plan import MotionPlan, MotionStatus
from megapick.task.pick_strategy import PairPlan, PickAndPlaceStrategy, PickRequest, StrategyTools
from megapick.task.sampling_strategy import SamplingStrategy
from megapick.task.scene import Scene
from megapick.task.seed_linear_strategy import SeedLinearStrategy
from megapick.task.segment_timing import SegmentTimer, make_limits, path_length, reversed_trajectory, sampled
from megapick.task.stages import Segment, Stage
from megapick.task.tool_lines import ToolLinePlanner
from megapick.task.transfer_planners import TransferKind, TransferPlanner
from planning.collision import CollisionChecker
from planning.ik import IKConfig, IKSolver

__all__ = [
    "FINGER_JOINTS_LOCKED",
    "ArmModels",
    "MotionConfig",
    "MotionPlan",
    "MotionPlanner",
    "MotionStatus",
    "Scene",
    "Segment",
    "make_limits",
    "path_length",
    "reversed_trajectory",
    "sampled",
]

log = logging.getLogger(__name__)

STRATEGIES: dict[TransferKind, type[PickAndPlaceStrategy]] = {
    TransferKind.SAMPLING: SamplingStrategy,
    TransferKind.SEED_LINEAR: SeedLinearStrategy,
}


class MotionPlanner:
    """Plans the segments of one pick-and-place with the selected planner.

    Args:
        spec: the application planner (``megapick.task.transfer_planners``); its ``kind`` picks the strategy.
        robot_limits: the scenario's joint limits.
        static_boxes: the cell's table, ledge and wall (``Cell.static_boxes()``).
        config: motion settings.
        grasp_config: grasp settings (``None``: the strategy's defaults).
        models: shared arm models (built if ``None``).
        seed: seed of the sampling planners and the IK restarts.

    Raises:
        MegapickError: the spec's kind is none of ``STRATEGIES``.
    """

    def __init__(
        self,
        spec: TransferPlanner,
        robot_limits: RobotLimits,
        static_boxes: Sequence[Box],
        config: MotionConfig | None = None,
        grasp_config: GraspConfig | None = None,
        models: ArmModels | None = None,
        seed: int = 0,
    ) -> None:
        strategy_type = STRATEGIES[spec.kind]
        self.spec = spec
        self.config = config or MotionConfig()
        if grasp_config is None:
            grasp_config = strategy_type.default_grasp_config(self.config)
        self.grasp_config = grasp_config
        self.models = models or ArmModels()
        self.robot = self.models.base
        self.static_boxes = tuple(static_boxes)
        self.seed = int(seed)
        self.ik = IKSolver(
            self.robot, IKConfig(seed=self.seed, sigma_min_margin=self.config.sigma_min_margin), frame=TCP_FRAME
        )
        self.limits = make_limits(robot_limits, self.robot.n)
        self.holding_limits = make_limits(robot_limits, self.robot.n, robot_limits.holding_acceleration_scale)
        self.timer = SegmentTimer(self.robot, self.limits, self.holding_limits, self.config)
        self.tool_lines = ToolLinePlanner(self.robot, self.ik, self.config)
        self.strategy = strategy_type(
            StrategyTools(
                spec=spec,
                robot=self.robot,
                config=self.config,
                grasp_config=self.grasp_config,
                tool_lines=self.tool_lines,
                timer=self.timer,
                seed=self.seed,
            )
        )

    def warm_up(self) -> float:
        """Load and exercise the solvers once (CasADi graphs, TOPP-RA), so that the first block's planning time
        measures planning, not start-up. Returns the wall time spent (s)."""
        t0 = time.perf_counter()
        q = np.asarray(self.robot.home, dtype=float)
        self.ik.solve(self.robot.fk(q), q_current=q)
        self.timer.time(np.vstack([q, q + 0.05]), holding=False)
        return time.perf_counter() - t0

    def under_the_arm(
        self, q: np.ndarray, blocks: Sequence[DetectedBlock], opening: float = 0.075
    ) -> list[DetectedBlock]:
        """The blocks whose (unpadded) boxes the arm occupies at ``q`` (6,) with its fingers at ``opening`` (m):
        where the arm is, no block is, so a detection there is the arm itself (a finger of the gripper
        hovering over the table was read as a block)."""
        if not blocks:
            return []
        return Scene((), blocks, self.models, 0.0, 0.0).touched(q, opening)

    def touching(self, q: np.ndarray, blocks: Sequence[DetectedBlock], opening: float) -> list[tuple[str, str]]:
        """The contacts of the arm at ``q`` (6,), fingers at ``opening`` (m), with the blocks' padded boxes and the
        cell's boxes, as (robot link, object) name pairs: a plan cannot start there."""
        scene = Scene(self.static_boxes, blocks, self.models, self.config.block_padding, self.config.static_padding)
        return scene.checker(opening).colliding_pairs(np.asarray(q, dtype=float))

    def back_off(
        self,
        q_start: np.ndarray,
        blocks: Sequence[DetectedBlock],
        opening: float,
        rise: float,
        current: float | None = None,
    ) -> tuple[Segment | None, str]:
        """A straight tool line ``rise`` m up from ``q_start`` (6,) with the fingers at ``opening`` (m): the way out
        after a pick that failed with the gripper at the block (a grasp that did not close, a block that
        slipped on the lift, a stop on contact), so that the next plan starts clear. The blocks the arm touches
        at the start with its fingers at ``current`` (m; default ``opening``: the fingers open to ``opening``
        before the line) are left out of the check (those it was picking or pushed), and so are the links that
        rest on the table at the start: the line rises off it. Everything else must stay clear.

        Returns:
            (the ``back off`` segment, "") or (None, the reason).
        """
        q_start = np.asarray(q_start, dtype=float)
        scene = Scene(self.static_boxes, blocks, self.models, self.config.block_padding, self.config.static_padding)
        now = opening if current is None else float(current)
        checker = scene.checker(opening, exclude=scene.touched(q_start, now))
        for a, b in checker.colliding_pairs(q_start):
            if TABLE.name in (a, b):
                checker.allow(a, b)
        still = checker.colliding_pairs(q_start)
        if still:
            return None, f"back off: the arm starts in contact with {still[:3]}"
        T_goal = np.array(self.robot.fk(q_start), dtype=float)
        T_goal[2, 3] += float(rise)
        path, why = self.tool_lines.line(Stage.BACK_OFF, q_start, T_goal, checker)
        if path is None:
            return None, why
        return self.timer.single(Stage.BACK_OFF, path, checker)

    def plan(
        self,
        q_start: np.ndarray,
        block: DetectedBlock,
        others: Sequence[DetectedBlock],
        target: np.ndarray,
        target_yaw: float,
        clearance: float | None = None,
        *,
        grasps: Sequence[str] = (),
        target_resting: str = "upright",
        target_yaws: Sequence[float] | None = None,
        axes: Sequence[str] = (),
        grip_height: float | None = None,
        place_ignored: Sequence[DetectedBlock] = (),
    ) -> MotionPlan:
        """Plan the whole pick-and-place of ``block``.

        Args:
            q_start: (6,) current arm configuration (rad).
            block: the block to pick (its detected pose).
            others: every other detected block (obstacles).
            target: (3,) footprint centre at the destination, stack height included (m): for an upright block
                its bottom-face centre.
            target_yaw: destination yaw (rad).
            clearance: finger opening minus block width for this pick (m); None: the grasp settings'.
            grasps: names of the grasps that may carry the block (``megapick.task.block_grasps``); empty: every
                grasp that serves its pose and ``target_resting`` (the top-down ones for an upright block put
                down upright).
            target_resting: the resting pose the block is put down in.
            target_yaws: the yaws to try at the destination; None: ``target_yaw`` and its equivalents.
            axes: finger axes (``"x"``, ``"y"``) of the top-down grasps to try on an upright block; empty: all.
            grip_height: fingertips this far above the block's bottom (m; ``GraspConfig.grip_height``), or None.
            place_ignored: blocks among ``others`` that the place and the retreat leave out (``PickRequest``).
        """
        t0 = time.perf_counter()
        timings: dict[str, float] = {}
        q_start = np.asarray(q_start, dtype=float)
        target = np.asarray(target, dtype=float)
        scene = Scene(
            self.static_boxes, [block, *others], self.models, self.config.block_padding, self.config.static_padding
        )

        def fail(status: MotionStatus, reason: str, grasp: GraspChoice) -> MotionPlan:
            return MotionPlan(
                status=status,
                grasp=grasp,
                reason=reason,
                planning_s=time.perf_counter() - t0,
                target=target,
                target_yaw=target_yaw,
                timings=timings,
            )

        open_checkers: dict[float, CollisionChecker] = {}

        def open_checker(opening: float) -> CollisionChecker:
            if opening not in open_checkers:
                open_checkers[opening] = scene.checker(opening, exclude=[block])
            return open_checkers[opening]

        grasp_config = self.grasp_config
        if clearance is not None:
            wider = max(float(clearance), grasp_config.min_clearance)
            grasp_config = dataclasses.replace(grasp_config, clearance=wider)
        if grip_height is not None:
            grasp_config = dataclasses.replace(grasp_config, grip_height=float(grip_height))
        strategy = self.strategy
        gp = GraspPlanner(self.robot, self.ik, open_checker if strategy.checks_grasps else None, grasp_config)
        candidates = None
        if grasps or block.resting != "upright" or target_resting != "upright":
            names = set(grasps)
            pool = tuple(
                g
                for g in block_grasps(block.cls, grasp_config)
                if block.resting in g.serves and target_resting in g.serves and (not names or g.name in names)
            )
            candidates = world_candidates(block.cls, block.position, block.rotation, pool)
        elif axes:
            cls = CATALOG[block.cls]
            top_down = grasp_candidates(cls, np.asarray(block.position, dtype=float), float(block.yaw), grasp_config)
            candidates = [c for c in top_down if c.name[0] in axes]
        choice = gp.choose(
            block.cls,
            block.position,
            block.yaw,
            target,
            target_yaw,
            q_start,
            block.resting,
            candidates=candidates,
            target_resting=target_resting,
            target_yaws=target_yaws,
        )
        timings["grasp"] = choice.compute_time
        if not choice.ok:
            return fail(MotionStatus.NO_GRASP, choice.reason, choice)
        choice = strategy.ranked(choice, q_start)
        request = PickRequest(
            q_start=q_start,
            block=block,
            others=tuple(others),
            target=target,
            scene=scene,
            open_checker=open_checker,
            place_ignored=tuple(place_ignored),
        )
        # the best (grasp, place) pair first; the next ones when a motion cannot be planned for it
        first_failure: PairPlan | None = None
        for i in range(min(len(choice.pairs), max(1, strategy.alternatives))):
            alt = choice.alternative(i)
            pair = strategy.plan_pair(request, alt, timings)
            if pair.ok:
                total = time.perf_counter() - t0
                if i:
                    timings["alternative"] = float(i)
                log.debug("planned %s with %s in %.3f s (pair %d): %s", block.key, self.spec.name, total, i, timings)
                return MotionPlan(
                    status=MotionStatus.OK,
                    segments=pair.segments,
                    grasp=alt,
                    planning_s=total,
                    target=target,
                    target_yaw=target_yaw,
                    timings=timings,
                )
            log.debug("pair %d of %s failed: %s", i, block.key, pair.reason)
            if first_failure is None:
                first_failure = pair
        assert first_failure is not None
        return fail(first_failure.status, first_failure.reason, choice)
