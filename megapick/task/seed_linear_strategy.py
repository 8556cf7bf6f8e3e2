"""The seed-linear strategy: the seed's method, kept as the baseline (``planning.baseline.SeedLinearPlanner``).

Every move is the seed's straight tool-space line (0.3 m/s free, 0.1 m/s near the blocks; the free moves through
the checkpoint on the goal's side), not planned around obstacles, as the seed did; only a pair whose lines
would drive the arm into the cell itself is dropped for the next one.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np

from megapick.task.grasps import GraspChoice, GraspConfig, above
from megapick.task.motion_config import MotionConfig
from megapick.task.motion_plan import MotionStatus
from megapick.task.pick_strategy import PairPlan, PickAndPlaceStrategy, PickRequest, StrategyTools
from megapick.task.segment_timing import path_length, sigma_along
from megapick.task.stages import PICK_AND_PLACE, Segment, Stage, StageKind
from planning.baseline import BaselineResult, SeedLinearConfig, SeedLinearPlanner

log = logging.getLogger(__name__)


class SeedLinearStrategy(PickAndPlaceStrategy):
    """Plans a pick-and-place with the seed's straight lines (``TransferKind.SEED_LINEAR``).

    Built from the motion planner's tools (``StrategyTools``); it uses ``config.seed_free_speed``, ``seed_near_speed``,
    ``seed_wrist_margin`` and ``check_resolution``, and the grasp settings' ``approach_height``.
    """

    checks_grasps = False

    def __init__(self, tools: StrategyTools) -> None:
        super().__init__(tools)
        self.baseline = SeedLinearPlanner(
            self.robot, SeedLinearConfig(free_speed=self.config.seed_free_speed, near_speed=self.config.seed_near_speed)
        )

    @property
    def alternatives(self) -> int:
        """``config.seed_alternatives`` (its failures are quick: a joint limit, a singularity)."""
        return self.config.seed_alternatives

    @classmethod
    def default_grasp_config(cls, config: MotionConfig) -> GraspConfig:
        """The grasp settings with the seed's approach height (``config.seed_approach_height``)."""
        return dataclasses.replace(super().default_grasp_config(config), approach_height=config.seed_approach_height)

    def ranked(self, choice: GraspChoice, q_start: np.ndarray) -> GraspChoice:
        """The choice's (grasp, place) pairs reordered by the wrist_3 travel they cost.

        The seed's lines turn the tool by the shortest rotation, so wrist_3 ends where the chosen yaw puts
        it: of the yaws equivalent under the block's symmetry (the two gripper flips, and the target yaw
        modulo ``yaw_symmetry``), the pairs that keep wrist_3 inside its limits (with
        ``config.seed_wrist_margin``) all along the approach and the transfer come first (predicted by
        ``SeedLinearPlanner.coarse_transfer``), least wrist travel first (plus half the final distance from the
        middle of the range); ties keep the grasp planner's order.
        """
        h = self.grasp_config.approach_height
        lo, hi = self.robot.lower[-1], self.robot.upper[-1]
        m = self.config.seed_wrist_margin
        ranked = []
        cache: dict[bytes, np.ndarray] = {}

        def coarse(q: np.ndarray, T: np.ndarray) -> np.ndarray:
            key = np.round(np.concatenate([q, T.ravel()]), 5).tobytes()
            if key not in cache:
                cache[key] = self.baseline.coarse_transfer(q, T)
            return cache[key]

        for i, (g, p) in enumerate(choice.pairs):
            try:
                A = coarse(q_start, above(g.candidate.T_tcp, h))  # approach (the descent and lift keep wrist_3)
                X = coarse(A[-1], above(p.T_tcp, h))  # transfer
            except Exception as exc:  # noqa: BLE001 - a pair whose prediction fails goes last
                log.debug("wrist prediction failed for pair %d: %s", i, exc)
                ranked.append((True, math.inf, i, (g, p)))
                continue
            w = np.concatenate([A[:, -1], X[:, -1]])
            outside = bool(w.min() < lo + m or w.max() > hi - m)
            # least wrist travel, plus a pull towards the middle of the range so the wrist does not drift block
            # after block towards a limit
            cost = float(np.abs(np.diff(w)).sum() + 0.5 * abs(w[-1] - 0.5 * (lo + hi)))
            ranked.append((outside, cost, i, (g, p)))
        ranked.sort(key=lambda r: r[:3])
        pairs = tuple(r[3] for r in ranked)
        if not pairs:
            return choice
        g, p = pairs[0]
        return dataclasses.replace(choice, pick=g, place=p, pairs=pairs)

    def plan_pair(self, request: PickRequest, choice: GraspChoice, timings: dict[str, float]) -> PairPlan:
        """The seed's lines, one after the other (see :class:`PickAndPlaceStrategy`); a pair whose lines would
        hit the cell (the upper arm the back wall near the base) fails with ``COLLISION``."""
        cand, place = choice.pick.candidate, choice.place
        h = self.grasp_config.approach_height
        goals = {
            Stage.APPROACH: above(cand.T_tcp, h),
            Stage.DESCEND: cand.T_tcp,
            Stage.LIFT: above(cand.T_tcp, h),
            Stage.TRANSFER: above(place.T_tcp, h),
            Stage.PLACE: place.T_tcp,
            Stage.RETREAT: above(place.T_tcp, h),
        }
        segs: list[Segment] = []
        q = request.q_start
        for stage in PICK_AND_PLACE:
            ts = time.perf_counter()
            if stage.kind is StageKind.GRIPPER:
                segs.append(Segment(stage=stage, opening=cand.opening))
                continue
            if stage.kind is StageKind.FREE:
                res = self.baseline.transfer(q, goals[stage])  # via the checkpoint on the goal's side
                seg, why = self._segment(stage, "seed transfer", res, ts)
                status = MotionStatus.PLAN_FAILED
            else:
                res = self.baseline.move_linear(q, goals[stage], self.config.seed_near_speed)
                seg, why = self._segment(stage, "seed straight line", res, ts)
                status = MotionStatus.CARTESIAN_FAILED
            timings[stage.value] = timings.get(stage.value, 0.0) + time.perf_counter() - ts
            if seg is None:
                return PairPlan(status=status, reason=why)
            if seg.gripper is not None:
                seg = dataclasses.replace(seg, opening=cand.opening)
            segs.append(seg)
            q = seg.trajectory.end
        # the seed's lines are not planned around obstacles, but a pair whose lines would drive the arm into
        # the cell (the upper arm into the back wall near the base) is dropped for the next yaw/pair
        static = request.scene.checker(cand.opening, exclude=request.scene.blocks)
        for seg in segs:
            if seg.trajectory is None:
                continue
            _, qs, _, _ = seg.trajectory.sample_uniform(50.0)
            chk = static.check_path(qs, resolution=2 * self.config.check_resolution)
            if not chk.ok:
                pairs = static.colliding_pairs(chk.first_bad_q)[:3]
                why = f"{seg.stage.value}: the seed's line would hit the cell: {pairs}"
                return PairPlan(status=MotionStatus.COLLISION, reason=why)
        return PairPlan(status=MotionStatus.OK, segments=tuple(segs))

    def _segment(self, stage: Stage, what: str, res: BaselineResult, t0: float) -> tuple[Segment | None, str]:
        """The segment of a seed-linear result (planning time counted from ``t0``), or None and the reason."""
        if not res.ok:
            return None, f"{stage.value}: {what} failed: {res.reason}"
        _, q, _, _ = res.trajectory.sample_uniform(50.0)
        return Segment(
            stage=stage,
            trajectory=res.trajectory,
            planning_s=time.perf_counter() - t0,
            path_length=path_length(q),
            min_sigma=sigma_along(self.robot, q),
        ), ""
