"""The sampling strategy: OMPL paths for the free moves, straight tool lines near the blocks, TOPP-RA timing.

The free moves (approach, transfer) are OMPL paths in joint space, collision-checked against the table, ledge,
wall and the other blocks (the held block attached to the tool during the transfer); the descents are straight
tool lines, and the lift and the retreat run the descent's and the place's lines backwards. Every path is timed
with TOPP-RA under the scenario's limits (acceleration scaled by ``holding_acceleration_scale`` while holding)
and the timed trajectory is re-checked densely. With ``MotionConfig.blend`` the moves between two gripper steps
are timed as one motion.

Every OMPL query of a run is seeded from the run's seed and the query's number in the run (0, 1, 2, ... in the
order the strategy plans them), so the same scenario, seed and planner plan the same paths in any process and
under any load (the library's step budgets, not the wall clock, end the search and the simplification).
"""

from __future__ import annotations

import dataclasses
import logging
import time

import numpy as np

from megapick.model.workcell import TABLE
from megapick.task.grasps import GraspChoice, ScoredGrasp, same_branch
from megapick.task.motion_plan import MotionStatus
from megapick.task.pick_strategy import PairPlan, PickAndPlaceStrategy, PickRequest, StrategyTools
from megapick.task.scene import HELD_BLOCK
from megapick.task.segment_timing import reversed_trajectory, sigma_along
from megapick.task.stages import PICK_AND_PLACE, Segment, Stage, StageKind, motions
from planning.collision import CollisionChecker
from planning.registry import make_planner
from planning.symbolic import SymbolicKinematics
from planning.trajopt import TrajectoryOptimizer

log = logging.getLogger(__name__)


class SamplingStrategy(PickAndPlaceStrategy):
    """Plans a pick-and-place with an OMPL planner for the free moves (``TransferKind.SAMPLING``).

    Built from the motion planner's tools (``StrategyTools``); it uses the spec's ``library_name``, ``time_limit`` and
    ``simplify``, and seeds query ``i`` of the strategy with ``query_seed(seed, i)``.

    Raises:
        MegapickError: the spec names no library planner.
    """

    checks_grasps = True

    def __init__(self, tools: StrategyTools) -> None:
        super().__init__(tools)
        self.library_name = str(tools.spec.library_name)  # set for every sampling planner (TransferPlanner)
        self.queries = 0  # OMPL queries planned so far: the number of the next one
        self.optimizers: dict[bool, TrajectoryOptimizer] = {}
        if self.spec.optimize:
            kin = SymbolicKinematics(self.robot)
            for holding, limits in ((False, self.timer.limits), (True, self.timer.holding_limits)):
                self.optimizers[holding] = TrajectoryOptimizer(kin, limits, self.config.trajopt)

    @property
    def alternatives(self) -> int:
        """``config.sampling_alternatives``: each failure may cost a planning budget."""
        return self.config.sampling_alternatives

    def plan_pair(self, request: PickRequest, choice: GraspChoice, timings: dict[str, float]) -> PairPlan:
        """Paths first (lines, then OMPL), then timing in three motions: approach + descend, lift + transfer +
        place, retreat (see :class:`PickAndPlaceStrategy`)."""
        g, p = choice.pick, choice.place
        checkers = self._checkers(request, g)
        ts = time.perf_counter()
        D, why = self.tool_lines.line(Stage.DESCEND, g.q_above, g.candidate.T_tcp, checkers[Stage.DESCEND])
        if D is None:
            return PairPlan(status=MotionStatus.CARTESIAN_FAILED, reason=why)
        P, why = self.tool_lines.line(Stage.PLACE, p.q_above, p.T_tcp, checkers[Stage.PLACE])
        if P is None:
            return PairPlan(status=MotionStatus.CARTESIAN_FAILED, reason=why)
        paths = {Stage.DESCEND: D, Stage.PLACE: P}
        for stage in (Stage.LIFT, Stage.RETREAT):
            path = paths[stage.retraces][::-1].copy()
            chk = checkers[stage].check_path(path, resolution=self.config.check_resolution)
            if not chk.ok:
                pairs = checkers[stage].colliding_pairs(chk.first_bad_q)[:3]
                return PairPlan(
                    status=MotionStatus.CARTESIAN_FAILED, reason=f"{stage.value}: straight line collides: {pairs}"
                )
            paths[stage] = path
        timings["lines"] = time.perf_counter() - ts
        for stage, q_from, q_to in ((Stage.APPROACH, request.q_start, D[0]), (Stage.TRANSFER, D[0], P[0])):
            ts = time.perf_counter()
            path, why = self._free_path(stage, q_from, q_to, checkers[stage])
            if path is None:
                return PairPlan(status=MotionStatus.PLAN_FAILED, reason=why)
            paths[stage] = path
            timings[stage.value] = time.perf_counter() - ts
        ts = time.perf_counter()
        segments, why = self._timed(paths, checkers, g.candidate.opening)
        if segments is None:
            return PairPlan(status=MotionStatus.TIMING_FAILED, reason=why)
        timings["timing"] = time.perf_counter() - ts
        if self.optimizers:
            ts = time.perf_counter()
            segments = [self._optimized(s, checkers) for s in segments]
            timings["trajopt"] = time.perf_counter() - ts
        return PairPlan(status=MotionStatus.OK, segments=tuple(segments))

    def _optimized(self, seg: Segment, checkers: dict[Stage, CollisionChecker]) -> Segment:
        """A free move's segment with the optimiser's trajectory when it improved on TOPP-RA's; others as they are."""
        if seg.stage not in (Stage.APPROACH, Stage.TRANSFER) or seg.trajectory is None:
            return seg
        res = self.optimizers[seg.stage.holding].optimize(seg.trajectory, checkers[seg.stage])
        self.optimized.append(res)
        log.debug("%s: trajopt %s (%s)", seg.stage.value, res.status.value, res.reason)
        if not res.improved:
            return seg
        _, q, _, _ = res.trajectory.sample_uniform(50.0)
        return dataclasses.replace(seg, trajectory=res.trajectory, min_sigma=sigma_along(self.robot, q))

    def _checkers(self, request: PickRequest, g: ScoredGrasp) -> dict[Stage, CollisionChecker]:
        """The collision checker of every move of the pair: the approach avoids every block (the one to pick
        too); the descent and the moves holding the block leave it out (the lift and the place let it touch the
        table it stands on); the place and the retreat also leave out the stack below the target and the request's
        ``place_ignored`` blocks."""
        scene, block, target = request.scene, request.block, request.target
        cand = g.candidate
        T_tcp_block = np.linalg.inv(cand.T_block_tcp)
        near_target = [
            b
            for b in request.others
            if np.linalg.norm(np.asarray(b.position)[:2] - target[:2]) < self.config.target_keepout
            or any(b is o for o in request.place_ignored)
        ]
        held = (block.cls, T_tcp_block)
        lift_checker = scene.checker(cand.width, exclude=[block], held=held)
        lift_checker.allow(HELD_BLOCK, TABLE.name)
        place_checker = scene.checker(cand.width, exclude=[block, *near_target], held=held)
        place_checker.allow(HELD_BLOCK, TABLE.name)
        return {
            Stage.APPROACH: scene.checker(cand.opening),
            Stage.DESCEND: request.open_checker(cand.opening),
            Stage.LIFT: lift_checker,
            Stage.TRANSFER: scene.checker(cand.width, exclude=[block], held=held),
            Stage.PLACE: place_checker,
            Stage.RETREAT: scene.checker(cand.opening, exclude=[block, *near_target]),
        }

    def _free_path(
        self, stage: Stage, q_start: np.ndarray, q_goal: np.ndarray, checker: CollisionChecker
    ) -> tuple[np.ndarray | None, str]:
        """An OMPL joint path (k, 6) from ``q_start`` to ``q_goal`` (simplified, densely re-checked by the
        library), or None and why."""
        # the sigma_min margin keeps the arm on its IK branch; when the two ends lie on different branches
        # the move has to cross a singular configuration, which is harmless in joint space: no margin then
        margin = (
            self.config.sigma_min_margin
            if same_branch(self.robot, q_start, q_goal, self.config.sigma_min_margin)
            else None
        )
        if margin is None:
            log.debug("%s: the ends lie on different IK branches; planning without the sigma_min margin", stage.value)
        planner = make_planner(
            self.library_name,
            checker.robot,
            checker,
            time_limit=self.spec.time_limit,
            simplify=self.spec.simplify,
            simplify_time=self.config.simplify_time,
            simplify_steps=self.config.simplify_steps,
            resolution=self.config.check_resolution,
            range=self.config.planner_range,
            sigma_min_margin=margin,
            certify=self.config.certify_paths,
        )
        seed = query_seed(self.seed, self.queries)
        self.queries += 1
        res = planner.plan(np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float), seed=seed)
        if res.capped:
            log.warning(
                "%s: wall-clock cap(s) %s fired (seed %d): this plan depends on the machine's load",
                stage.value,
                ", ".join(res.capped),
                seed,
            )
        if not res.ok:
            return None, f"{stage.value}: {self.spec.name} found no path ({res.status.name}: {res.reason})"
        return np.asarray(res.path, dtype=float), ""

    def _timed(
        self,
        paths: dict[Stage, np.ndarray],
        checkers: dict[Stage, CollisionChecker],
        opening: float,
    ) -> tuple[list[Segment] | None, str]:
        """The segments of :data:`PICK_AND_PLACE` from the paths of its moves: each motion between two gripper
        steps blended into one (``config.blend``), else (or when blending fails) its moves timed one by one; the
        gripper commands open the fingers to ``opening`` (m)."""
        segs: list[Segment] = []
        for motion in motions(PICK_AND_PLACE):
            if motion[0].kind is StageKind.GRIPPER:
                segs.append(Segment(stage=motion[0], opening=opening))
                continue
            part: list[Segment] | None = None
            if len(motion) > 1 and self.config.blend:
                part, why = self.timer.blended(motion, [paths[s] for s in motion], [checkers[s] for s in motion])
                if part is None:
                    log.debug("blending %s failed (%s): timing the pieces one by one", [s.value for s in motion], why)
            if part is None:
                part = []
                for stage in motion:
                    seg, why = self._one(stage, paths[stage], checkers[stage], segs)
                    if seg is None:
                        return None, why
                    part.append(seg)
            segs.extend(dataclasses.replace(s, opening=opening) if s.gripper is not None else s for s in part)
        return segs, ""

    def _one(
        self, stage: Stage, path: np.ndarray, checker: CollisionChecker, done: list[Segment]
    ) -> tuple[Segment | None, str]:
        """The segment of one move timed on its own; a move that retraces an earlier straight line under the
        same limits is that line's trajectory played backwards."""
        of = next((s for s in done if s.stage is stage.retraces), None) if stage.retraces is not None else None
        if of is not None and (
            of.holding == stage.holding
            or np.allclose(self.timer.limits.acceleration, self.timer.holding_limits.acceleration)
        ):
            return dataclasses.replace(of, stage=stage, trajectory=reversed_trajectory(of.trajectory), path=path), ""
        return self.timer.single(stage, path, checker)


def query_seed(run_seed: int, index: int) -> int:
    """The OMPL seed of query ``index`` (0, 1, ...) of a run seeded with ``run_seed``: both mixed by
    ``numpy.random.SeedSequence``, so neighbouring runs and queries get unrelated streams.

    Returns:
        An integer in [0, 2**31).
    """
    state = np.random.SeedSequence([int(run_seed), int(index)]).generate_state(1, dtype=np.uint32)
    return int(state[0] >> 1)
