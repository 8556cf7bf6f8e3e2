"""Motion of one pick-and-place: the segments, each planned and timed.

Segments, in order:

1. ``approach``: from the current configuration to the pose above the block (free move, fingers opening);
2. ``descend``: straight down to the grasp (Cartesian);
3. ``close``: the gripper closes with the scenario's force;
4. ``lift``: straight up (Cartesian, holding the block);
5. ``transfer``: to the pose above the place pose (free move, holding);
6. ``place``: straight down to the release pose (Cartesian, holding);
7. ``open``: the gripper opens;
8. ``retreat``: straight up.

With a sampling planner (``rrtconnect``, ``aorrtc``, ...) the free moves are OMPL paths in joint space,
collision-checked against the table, ledge, wall and the other blocks (the held block attached to the
tool during the transfer); every path is timed with TOPP-RA under the scenario's limits (acceleration
scaled by ``holding_acceleration_scale`` while holding) and the timed trajectory is re-checked densely.
With ``seed-linear`` every move is the seed's straight tool-space line (0.3 m/s free, 0.1 m/s near the
blocks, free moves through the checkpoints on the start's and the goal's side), not collision-checked,
as the seed did.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from megapick import TCP_FRAME
from megapick.errors import MegapickError
from megapick.model.detected_block import DetectedBlock
from megapick.task.arm_models import FINGER_JOINTS_LOCKED, ArmModels
from megapick.task.grasps import GraspChoice, GraspConfig, GraspPlanner, above, same_branch
from megapick.task.motion_config import MotionConfig
from megapick.task.scene import Scene
from megapick.task.transfer_planners import PlannerSpec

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


class MotionStatus(Enum):
    """Outcome of planning one pick-and-place."""

    OK = "ok"
    NO_GRASP = "no_grasp"
    PLAN_FAILED = "plan_failed"
    CARTESIAN_FAILED = "cartesian_failed"
    TIMING_FAILED = "timing_failed"
    COLLISION = "collision"


@dataclass(frozen=True)
class Segment:
    """One step of a pick-and-place.

    Attributes:
        name: ``approach``, ``descend``, ``close``, ``lift``, ``transfer``, ``place``, ``open`` or ``retreat``.
        trajectory: timed joint trajectory (``None`` for gripper steps).
        gripper: ``"open"`` or ``"close"`` for gripper steps; for moves, a gripper command issued as the move
            starts (``"open"`` on the approach), else ``None``.
        opening: finger opening for ``open`` (m).
        holding: the block is in the fingers during this segment.
        planning_s: wall time spent planning and timing it (s).
        path_length: joint-space length of the timed path (rad).
        min_sigma: smallest ``sigma_min`` along it.
    """

    name: str
    trajectory: Any = None
    gripper: str | None = None
    opening: float = 0.0
    holding: bool = False
    planning_s: float = 0.0
    path_length: float = 0.0
    min_sigma: float = math.nan
    path: np.ndarray | None = None  # (k, 6) geometric path (straight segments), for reuse in reverse
    settle: bool = True  # the arm comes to rest at the end (False: the next segment continues the motion)

    @property
    def duration(self) -> float:
        return float(self.trajectory.duration) if self.trajectory is not None else 0.0


@dataclass(frozen=True)
class MotionPlan:
    """A planned pick-and-place: segments in order, with status and reason."""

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
        return float(sum(s.path_length for s in self.segments))

    @property
    def min_sigma(self) -> float:
        vals = [s.min_sigma for s in self.segments if not math.isnan(s.min_sigma)]
        return float(min(vals)) if vals else math.nan

    @property
    def motion_time(self) -> float:
        """Sum of the timed segments' durations (s) (gripper waits excluded)."""
        return float(sum(s.duration for s in self.segments))


def _ok(result: Any) -> bool:
    """True when a planning-library result succeeded (``ok`` property or an OK-like status)."""
    ok = getattr(result, "ok", None)
    if ok is not None:
        return bool(ok)
    status = getattr(result, "status", None)
    return getattr(status, "name", str(status)).upper() in ("OK", "SUCCESS", "SOLVED", "CONVERGED", "REACHED")


def path_length(q: np.ndarray) -> float:
    """Joint-space length (rad) of a path (k, n): sum of the 2-norms of its steps."""
    q = np.asarray(q, dtype=float)
    if q.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())


def sampled(trajectory: Any, rate: float = 250.0) -> Any:
    """The trajectory resampled into a ``SampledTrajectory`` (cubic Hermite through exact positions and velocities).

    TOPP-RA's splines are slow to evaluate one time at a time (a few ms per call); the executor samples every
    physics step, so every timed segment is converted once.
    """
    from planning.trajectory import SampledTrajectory

    if isinstance(trajectory, SampledTrajectory) or trajectory.duration <= 0:
        return trajectory
    t, q, qd, _ = trajectory.sample_uniform(rate)
    return SampledTrajectory(t, q, qd)


def reversed_trajectory(trajectory: Any, rate: float = 250.0) -> Any:
    """The trajectory played backwards (q(T - t), -qd(T - t)) as a ``SampledTrajectory``."""
    from planning.trajectory import SampledTrajectory

    t, q, qd, _ = trajectory.sample_uniform(rate)
    T = t[-1]
    return SampledTrajectory(T - t[::-1], q[::-1], -qd[::-1])


def make_limits(robot_limits: Any, n: int = 6, acceleration_scale: float = 1.0) -> Any:
    """``planning.timing.Limits`` from a scenario's ``RobotLimits`` (scalars broadcast to n joints)."""
    from planning.timing import Limits

    def vec(x: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()

    jerk = getattr(robot_limits, "jerk", None)
    return Limits(
        velocity=vec(robot_limits.velocity),
        acceleration=vec(robot_limits.acceleration) * float(acceleration_scale),
        jerk=None if jerk is None else vec(jerk),
    )


class MotionPlanner:
    """Plans the segments of one pick-and-place with the selected planner.

    Args:
        spec: the application planner (``megapick.task.transfer_planners``).
        robot_limits: the scenario's ``RobotLimits``.
        static_boxes: the cell's table, ledge and wall (``Cell.static_boxes()``).
        config: motion settings.
        grasp_config: grasp settings.
        models: shared arm models (built if ``None``).
        seed: seed of the sampling planners and the IK restarts.
    """

    _ompl_seeded = False  # OMPL's RNG is process-wide: seeded once

    def __init__(
        self,
        spec: PlannerSpec,
        robot_limits: Any,
        static_boxes: Sequence[Any],
        config: MotionConfig | None = None,
        grasp_config: GraspConfig | None = None,
        models: ArmModels | None = None,
        seed: int = 0,
    ) -> None:
        from planning.ik import IKConfig, IKSolver

        self.spec = spec
        self.config = config or MotionConfig()
        if grasp_config is None:
            grasp_config = GraspConfig(sigma_min_margin=self.config.sigma_min_margin)
            if spec.kind == "seed-linear":
                grasp_config = dataclasses.replace(grasp_config, approach_height=self.config.seed_approach_height)
        self.grasp_config = grasp_config
        self.models = models or ArmModels()
        self.robot = self.models.base
        self.static_boxes = tuple(static_boxes)
        self.seed = int(seed)
        self.ik = IKSolver(
            self.robot, IKConfig(seed=self.seed, sigma_min_margin=self.config.sigma_min_margin), frame=TCP_FRAME
        )
        scale = float(getattr(robot_limits, "holding_acceleration_scale", 1.0))
        self.limits = make_limits(robot_limits, self.robot.n)
        self.holding_limits = make_limits(robot_limits, self.robot.n, scale)
        self._baseline = None
        self._calls = 0
        if spec.kind == "seed-linear":
            from planning.baseline import SeedLinearConfig, SeedLinearPlanner

            self._baseline = SeedLinearPlanner(
                self.robot,
                SeedLinearConfig(free_speed=self.config.seed_free_speed, near_speed=self.config.seed_near_speed),
            )
        elif spec.kind != "sampling":
            raise MegapickError(f"planner {spec.name!r} has an unknown kind {spec.kind!r}")

    def warm_up(self) -> float:
        """Load and exercise the solvers once (imports, CasADi graphs, OMPL, TOPP-RA), so that the first
        block's planning time measures planning, not start-up. Returns the wall time spent (s)."""
        t0 = time.perf_counter()
        q = np.asarray(self.robot.home, dtype=float)
        self.ik.solve(self.robot.fk(q), q_current=q)
        self._time(np.vstack([q, q + 0.05]), holding=False)
        if self._baseline is None:
            import planning.registry  # noqa: F401 - loads OMPL
        return time.perf_counter() - t0

    # --- helpers ---------------------------------------------------------------------------------
    def _sigma_along(self, q: np.ndarray) -> float:
        step = max(1, len(q) // 40)
        qs = list(q[::step]) + [q[-1]]
        return float(min(self.robot.sigma_min(x) for x in qs))

    def _time(self, path: np.ndarray, holding: bool) -> tuple[Any, str]:
        from planning.timing import retime

        path = np.asarray(path, dtype=float)
        if path.shape[0] < 2 or path_length(path) < 1e-6:
            from planning.trajectory import SampledTrajectory

            q = path[0]
            return SampledTrajectory(np.array([0.0, 0.02]), np.vstack([q, q]), np.zeros((2, len(q)))), ""
        res = retime(path, self.holding_limits if holding else self.limits)
        if not _ok(res) or res.trajectory is None:
            return None, f"TOPP-RA failed: {getattr(res, 'reason', res)}"
        return sampled(res.trajectory), ""

    def _recheck(self, trajectory: Any, checker: Any) -> tuple[bool, str]:
        if checker is None:
            return True, ""
        _, q, _, _ = trajectory.sample_uniform(self.config.recheck_rate)
        chk = checker.check_path(q, resolution=self.config.check_resolution)
        if not chk.ok:
            bad = chk.first_bad_q
            pairs = checker.colliding_pairs(bad) if bad is not None else []
            return False, f"timed trajectory collides at index {chk.first_bad_index}: {pairs[:3]}"
        return True, ""

    def _cartesian(
        self, name: str, q_start: np.ndarray, T_goal: np.ndarray, holding: bool, checker: Any
    ) -> tuple[Segment | None, str]:
        """A straight tool line of seed-linear, at the seed's near speed."""
        t0 = time.perf_counter()
        res = self._baseline.move_linear(q_start, T_goal, self.config.seed_near_speed)
        return self._seed_segment(name, "seed straight line", res, holding, t0)

    def _free(
        self, name: str, q_start: np.ndarray, q_goal: np.ndarray | None, T_goal: np.ndarray, holding: bool, checker: Any
    ) -> tuple[Segment | None, str]:
        """A free move of seed-linear: the seed's transfer via the checkpoint on the goal's side."""
        t0 = time.perf_counter()
        res = self._baseline.transfer(q_start, T_goal)
        return self._seed_segment(name, "seed transfer", res, holding, t0)

    def _seed_segment(self, name: str, what: str, res: Any, holding: bool, t0: float) -> tuple[Segment | None, str]:
        """The ``Segment`` of a seed-linear result (planning time counted from ``t0``), or the failure reason."""
        if not _ok(res):
            return None, f"{name}: {what} failed: {res.reason}"
        _, q, _, _ = res.trajectory.sample_uniform(50.0)
        return Segment(
            name,
            res.trajectory,
            holding=holding,
            planning_s=time.perf_counter() - t0,
            path_length=path_length(q),
            min_sigma=self._sigma_along(q),
        ), ""

    # --- blended motion (sampling planners) ------------------------------------------------------
    def _ompl(self, name: str, q_start: np.ndarray, q_goal: np.ndarray, checker: Any) -> tuple[np.ndarray | None, str]:
        """An OMPL joint path from q_start to q_goal (simplified, densely re-checked by the library)."""
        from planning.registry import make_planner

        self._calls += 1
        # the sigma_min margin keeps the arm on its IK branch; when the two ends lie on different branches
        # the move has to cross a singular configuration, which is harmless in joint space: no margin then
        margin = (
            self.config.sigma_min_margin
            if same_branch(self.robot, q_start, q_goal, self.config.sigma_min_margin)
            else None
        )
        if margin is None:
            log.debug("%s: the ends lie on different IK branches; planning without the sigma_min margin", name)
        planner = make_planner(
            self.spec.library_name,
            checker.robot,
            checker,
            time_limit=self.spec.time_limit,
            simplify=self.spec.simplify,
            simplify_time=self.config.simplify_time,
            resolution=self.config.check_resolution,
            seed=self.seed if not MotionPlanner._ompl_seeded else None,
            sigma_min_margin=margin,
        )
        MotionPlanner._ompl_seeded = True
        res = planner.plan(np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float))
        if not _ok(res):
            return (
                None,
                f"{name}: {self.spec.name} found no path ({getattr(res.status, 'name', res.status)}: {res.reason})",
            )
        return np.asarray(res.path, dtype=float), ""

    def _line(self, name: str, q_start: np.ndarray, T_goal: np.ndarray, checker: Any) -> tuple[np.ndarray | None, str]:
        """A straight tool line as a joint path, collision-checked."""
        from planning.cartesian import straight_line

        res = None
        for step in (self.config.cartesian_step, self.config.cartesian_step / 4):
            # near a stretched elbow the joints move fast per tool step: a finer step keeps each joint
            # step under the jump limit (a real branch flip still fails)
            res = straight_line(
                self.robot, self.ik, q_start, T_goal, step=step, sigma_min_margin=self.config.line_sigma_margin
            )
            if _ok(res):
                break
        if not _ok(res):
            path = self._near_line(q_start, T_goal)
            if path is None:
                return None, f"{name}: straight line failed: {res.reason}"
            log.debug("%s: straight line failed (%s); a joint interpolation stays on the line", name, res.reason)
        else:
            path = np.asarray(res.path, dtype=float)
        chk = checker.check_path(path, resolution=self.config.check_resolution)
        if not chk.ok:
            return None, f"{name}: straight line collides: {checker.colliding_pairs(chk.first_bad_q)[:3]}"
        return path, ""

    def _near_line(self, q_start: np.ndarray, T_goal: np.ndarray, samples: int = 41) -> np.ndarray | None:
        """Fallback for a straight line the IK cannot follow (near the reach limit): the joint interpolation
        from ``q_start`` to the goal's IK solution on the same branch, if the tool stays within
        ``config.line_tolerance`` of the straight line and keeps its orientation. Returns the path or None."""
        r = self.ik.solve(T_goal, q_current=q_start)
        if not _ok(r) or r.q is None:
            return None
        q_goal = np.asarray(r.q, dtype=float)
        if np.abs(q_goal - q_start).max() > 1.0:  # another branch, not a short move
            return None
        p0, p1 = self.robot.fk(q_start)[:3, 3], np.asarray(T_goal)[:3, 3]
        d = p1 - p0
        path = np.linspace(q_start, q_goal, samples)
        for q in path:
            T = self.robot.fk(q)
            p = T[:3, 3]
            s = float(np.clip((p - p0) @ d / max(d @ d, 1e-12), 0.0, 1.0))
            if np.linalg.norm(p - (p0 + s * d)) > self.config.line_tolerance:
                return None
            if T[:3, 2] @ np.asarray(T_goal)[:3, 2] < np.cos(0.02):
                return None
            if self.robot.sigma_min(q) < self.config.line_sigma_margin:
                return None
        return path

    def _group(
        self, names: Sequence[str], paths: Sequence[np.ndarray], checkers: Sequence[Any], holding: Sequence[bool]
    ) -> tuple[list[Segment] | None, str]:
        """Time consecutive paths as one motion (TOPP-RA), split it at the junctions and re-check each piece.

        Returns the segments (only the last comes to rest), or None and why when the blended timing
        fails or a piece collides (the caller then times the pieces one by one).
        """
        from planning.trajectory import SampledTrajectory

        # round each corner: drop the waypoints within corner_radius of the junction, so the spline cuts it
        r = self.config.corner_radius
        trimmed = []
        for i, p in enumerate(paths):
            keep = np.ones(len(p), dtype=bool)
            if i > 0:
                keep &= np.linalg.norm(p - p[0], axis=1) >= r
            if i < len(paths) - 1:
                keep &= np.linalg.norm(p - p[-1], axis=1) >= r
            if i == 0:
                keep[0] = True
            if i == len(paths) - 1:
                keep[-1] = True
            trimmed.append(p[keep])
        full = np.vstack(trimmed)
        traj, why = self._time(full, any(holding))
        if traj is None:
            return None, why
        t, q, qd, _ = traj.sample_uniform(250.0)
        cuts = [0]
        for p in paths[:-1]:
            start = cuts[-1]
            k = start + int(np.argmin(np.linalg.norm(q[start:] - p[-1], axis=1)))
            cuts.append(max(k, start + 1))
        cuts.append(len(t) - 1)
        segs = []
        for i, name in enumerate(names):
            a, b = cuts[i], cuts[i + 1]
            if b <= a:
                return None, f"{name}: empty piece after blending"
            piece = SampledTrajectory(t[a : b + 1] - t[a], q[a : b + 1], qd[a : b + 1])
            ok, why = self._recheck(piece, checkers[i])
            if not ok:
                return None, f"{name}: {why}"
            segs.append(
                Segment(
                    name,
                    piece,
                    holding=holding[i],
                    path_length=path_length(q[a : b + 1]),
                    min_sigma=self._sigma_along(q[a : b + 1]),
                    path=paths[i],
                    settle=(i == len(names) - 1),
                )
            )
        return segs, ""

    def _single(self, name: str, path: np.ndarray, checker: Any, holding: bool) -> tuple[Segment | None, str]:
        """Time one path on its own (rest to rest), re-checked (densified once if the spline strays)."""
        traj, why = self._time(path, holding)
        if traj is None:
            return None, f"{name}: {why}"
        ok, why = self._recheck(traj, checker)
        if not ok:
            from planning.collision import densify

            traj, why2 = self._time(densify(path, 0.02)[0], holding)
            if traj is None:
                return None, f"{name}: {why2}"
            ok, why = self._recheck(traj, checker)
            if not ok:
                return None, f"{name}: {why}"
        _, q, _, _ = traj.sample_uniform(50.0)
        return Segment(
            name, traj, holding=holding, path_length=path_length(q), min_sigma=self._sigma_along(q), path=path
        ), ""

    def _plan_blended(
        self, q_start: np.ndarray, g: Any, p: Any, cand: Any, checkers: dict[str, Any], timings: dict[str, float]
    ) -> tuple[list[Segment] | None, MotionStatus, str]:
        """Paths first (lines, then OMPL), then timing in three motions: approach + descend, lift + transfer +
        place, retreat."""
        ts = time.perf_counter()
        D, why = self._line("descend", g.q_above, cand.T_tcp, checkers["descend"])
        if D is None:
            return None, MotionStatus.CARTESIAN_FAILED, why
        P, why = self._line("place", p.q_above, p.T_tcp, checkers["place"])
        if P is None:
            return None, MotionStatus.CARTESIAN_FAILED, why
        L, R = D[::-1].copy(), P[::-1].copy()
        for name, path in (("lift", L), ("retreat", R)):
            chk = checkers[name].check_path(path, resolution=self.config.check_resolution)
            if not chk.ok:
                return (
                    None,
                    MotionStatus.CARTESIAN_FAILED,
                    f"{name}: straight line collides: {checkers[name].colliding_pairs(chk.first_bad_q)[:3]}",
                )
        timings["lines"] = time.perf_counter() - ts
        ts = time.perf_counter()
        A, why = self._ompl("approach", q_start, D[0], checkers["approach"])
        if A is None:
            return None, MotionStatus.PLAN_FAILED, why
        timings["approach"] = time.perf_counter() - ts
        ts = time.perf_counter()
        X, why = self._ompl("transfer", D[0], P[0], checkers["transfer"])
        if X is None:
            return None, MotionStatus.PLAN_FAILED, why
        timings["transfer"] = time.perf_counter() - ts
        ts = time.perf_counter()
        groups = [
            (("approach", "descend"), (A, D), (False, False)),
            (("lift", "transfer", "place"), (L, X, P), (True, True, True)),
            (("retreat",), (R,), (False,)),
        ]
        segs: list[Segment] = []
        for names, paths, holding in groups:
            chks = [checkers[n] for n in names]
            part, why = self._group(names, paths, chks, holding) if len(names) > 1 and self.config.blend else (None, "")
            if part is None:
                if why:
                    log.debug("blending %s failed (%s): timing the pieces one by one", names, why)
                part = []
                for n, path, hold, chk in zip(names, paths, holding, chks, strict=True):
                    rev = {"lift": "descend", "retreat": "place"}.get(n)
                    of = next((x for x in segs if x.name == rev), None) if rev else None
                    if of is not None and (
                        of.holding == hold or np.allclose(self.limits.acceleration, self.holding_limits.acceleration)
                    ):
                        # the same straight line backwards under the same limits: the time-reversed trajectory
                        seg = dataclasses.replace(
                            of, name=n, trajectory=reversed_trajectory(of.trajectory), holding=hold, path=path
                        )
                    else:
                        seg, why = self._single(n, path, chk, hold)
                    if seg is None:
                        return None, MotionStatus.TIMING_FAILED, why
                    part.append(seg)
            if names[0] == "approach":
                part[0] = dataclasses.replace(part[0], gripper="open", opening=cand.opening)
            segs.extend(part)
            if names[0] == "approach":
                segs.append(Segment("close", None, gripper="close", opening=cand.opening, holding=True))
            if names[0] == "lift":
                segs.append(Segment("open", None, gripper="open", opening=cand.opening))
        timings["timing"] = time.perf_counter() - ts
        return segs, MotionStatus.OK, ""

    # --- the plan --------------------------------------------------------------------------------
    def under_the_arm(
        self, q: np.ndarray, blocks: Sequence[DetectedBlock], opening: float = 0.075
    ) -> list[DetectedBlock]:
        """The blocks whose (unpadded) boxes the arm occupies at ``q`` with its fingers at ``opening``:
        where the arm is, no block is, so a detection there is the arm itself (a finger of the gripper
        hovering over the table was read as a block)."""
        if not blocks:
            return []
        return Scene((), blocks, self.models, 0.0, 0.0).touched(q, opening)

    def back_off(
        self, q_start: np.ndarray, blocks: Sequence[DetectedBlock], opening: float, rise: float
    ) -> tuple[Segment | None, str]:
        """A straight tool line ``rise`` m up from ``q_start`` with the fingers at ``opening``: the way out
        after a pick that failed with the gripper at the block (a grasp that did not close, a block that
        slipped on the lift), so that the next plan starts clear. The blocks the arm touches at the start
        (those it was picking or pushed) are left out of the check; everything else must stay clear.

        Returns:
            (segment, "") or (None, the reason).
        """
        q_start = np.asarray(q_start, dtype=float)
        scene = Scene(self.static_boxes, blocks, self.models, self.config.block_padding, self.config.static_padding)
        checker = scene.checker(opening, exclude=scene.touched(q_start, opening))
        still = checker.colliding_pairs(q_start)
        if still:
            return None, f"back off: the arm starts in contact with {still[:3]}"
        T_goal = np.array(self.robot.fk(q_start), dtype=float)
        T_goal[2, 3] += float(rise)
        path, why = self._line("back off", q_start, T_goal, checker)
        if path is None:
            return None, why
        return self._single("back off", path, checker, holding=False)

    def plan(
        self,
        q_start: np.ndarray,
        block: DetectedBlock,
        others: Sequence[DetectedBlock],
        target: np.ndarray,
        target_yaw: float,
        clearance: float | None = None,
    ) -> MotionPlan:
        """Plan the whole pick-and-place of ``block``.

        Args:
            q_start: (6,) current arm configuration.
            block: the block to pick (its detected pose).
            others: every other detected block (obstacles).
            target: (3,) bottom-face centre at the destination, stack height included (m).
            target_yaw: destination yaw (rad).
            clearance: finger opening minus block width for this pick (m); None: the grasp settings'.
        """
        t0 = time.perf_counter()
        timings: dict[str, float] = {}
        q_start = np.asarray(q_start, dtype=float)
        target = np.asarray(target, dtype=float)
        scene = Scene(
            self.static_boxes, [block, *others], self.models, self.config.block_padding, self.config.static_padding
        )
        sampling = self._baseline is None

        def fail(status: MotionStatus, reason: str, grasp: GraspChoice | None = None) -> MotionPlan:
            return MotionPlan(status, (), grasp, reason, time.perf_counter() - t0, target, target_yaw, timings)

        open_checkers: dict[float, Any] = {}

        def open_checker(opening: float) -> Any:
            if opening not in open_checkers:
                open_checkers[opening] = scene.checker(opening, exclude=[block])
            return open_checkers[opening]

        grasp_config = self.grasp_config
        if clearance is not None:
            wider = max(float(clearance), grasp_config.min_clearance)
            grasp_config = dataclasses.replace(grasp_config, clearance=wider)
        gp = GraspPlanner(self.robot, self.ik, open_checker if sampling else None, grasp_config)
        choice = gp.choose(block.cls, block.position, block.yaw, target, target_yaw, q_start, block.resting)
        timings["grasp"] = choice.compute_time
        if not choice.ok:
            return fail(MotionStatus.NO_GRASP, choice.reason, choice)
        if not sampling:
            choice = self._seed_wrist_order(choice, q_start)
        # the best (grasp, place) pair first; the next ones when a motion cannot be planned for it
        n_alt = self.config.sampling_alternatives if sampling else self.config.seed_alternatives
        first_failure: tuple[MotionStatus, str] | None = None
        for i in range(min(len(choice.pairs), max(1, n_alt))):
            alt = choice.alternative(i)
            segs, status, why = self._plan_pair(q_start, block, others, target, alt, scene, open_checker, timings)
            if segs is not None:
                total = time.perf_counter() - t0
                if i:
                    timings["alternative"] = float(i)
                log.debug("planned %s with %s in %.3f s (pair %d): %s", block.key, self.spec.name, total, i, timings)
                return MotionPlan(MotionStatus.OK, tuple(segs), alt, "", total, target, target_yaw, timings)
            log.debug("pair %d of %s failed: %s", i, block.key, why)
            if first_failure is None:
                first_failure = (status, why)
        assert first_failure is not None
        return fail(first_failure[0], first_failure[1], choice)

    def _seed_wrist_order(self, choice: GraspChoice, q_start: np.ndarray) -> GraspChoice:
        """The choice's (grasp, place) pairs reordered for seed-linear by the wrist_3 travel they cost.

        The seed's lines turn the tool by the shortest rotation, so wrist_3 ends where the chosen yaw puts
        it: of the yaws equivalent under the block's symmetry (the two gripper flips, and the target yaw
        modulo ``yaw_symmetry``), the pairs that keep wrist_3 inside its limits (with
        ``config.seed_wrist_margin``) all along the approach and the transfer come first (predicted by
        ``SeedLinearPlanner.coarse_transfer``), least wrist travel first (plus half the final distance from the
        middle of the range); ties keep the grasp planner's order.
        """
        base = self._baseline
        h = self.grasp_config.approach_height
        lo, hi = self.robot.lower[-1], self.robot.upper[-1]
        m = self.config.seed_wrist_margin
        ranked = []
        cache: dict[bytes, np.ndarray] = {}

        def coarse(q: np.ndarray, T: np.ndarray) -> np.ndarray:
            key = np.round(np.concatenate([q, T.ravel()]), 5).tobytes()
            if key not in cache:
                cache[key] = base.coarse_transfer(q, T)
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

    def _plan_pair(
        self,
        q_start: np.ndarray,
        block: DetectedBlock,
        others: Sequence[DetectedBlock],
        target: np.ndarray,
        choice: GraspChoice,
        scene: Scene,
        open_checker: Any,
        timings: dict[str, float],
    ) -> tuple[list[Segment] | None, MotionStatus, str]:
        """The segments for the choice's pick and place, or None with the status and reason of the failure."""
        sampling = self._baseline is None
        g, p = choice.pick, choice.place
        cand = g.candidate
        if sampling:
            T_tcp_block = np.linalg.inv(cand.T_block_tcp)
            near_target = [
                b
                for b in others
                if np.linalg.norm(np.asarray(b.position)[:2] - target[:2]) < self.config.target_keepout
            ]
            held = (block.cls, T_tcp_block)
            # the held block starts (lift) and ends (place) on its support: those two may touch the table
            lift_checker = scene.checker(cand.width, exclude=[block], held=held)
            lift_checker.allow("held_block", "table")
            place_checker = scene.checker(cand.width, exclude=[block, *near_target], held=held)
            place_checker.allow("held_block", "table")
            checkers = {
                "approach": scene.checker(cand.opening),  # every block, the target block too
                "descend": open_checker(cand.opening),
                "lift": lift_checker,
                "transfer": scene.checker(cand.width, exclude=[block], held=held),
                "place": place_checker,
                "retreat": scene.checker(cand.opening, exclude=[block, *near_target]),
            }
            return self._plan_blended(q_start, g, p, cand, checkers, timings)

        # seed-linear: the seed's lines, one after the other
        h = self.grasp_config.approach_height
        T_grasp, T_place = cand.T_tcp, p.T_tcp
        steps = [
            ("approach", "free", above(T_grasp, h)),
            ("descend", "line", T_grasp),
            ("close", "gripper", None),
            ("lift", "line", above(T_grasp, h)),
            ("transfer", "free", above(T_place, h)),
            ("place", "line", T_place),
            ("open", "gripper", None),
            ("retreat", "line", above(T_place, h)),
        ]
        segs: list[Segment] = []
        q = q_start
        for name, kind, T_goal in steps:
            ts = time.perf_counter()
            if kind == "gripper":
                segs.append(Segment(name, None, gripper=name, opening=cand.opening, holding=(name == "close")))
                continue
            holding = name in ("lift", "transfer", "place")
            if kind == "free":
                seg, why = self._free(name, q, None, T_goal, holding, None)
                status = MotionStatus.PLAN_FAILED
            else:
                seg, why = self._cartesian(name, q, T_goal, holding, None)
                status = MotionStatus.CARTESIAN_FAILED
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - ts
            if seg is None:
                return None, status, why
            if name == "approach":
                seg = dataclasses.replace(seg, gripper="open", opening=cand.opening)
            segs.append(seg)
            q = seg.trajectory.end
        # the seed's lines are not planned around obstacles, but a pair whose lines would drive the arm into
        # the cell (the upper arm into the back wall near the base) is dropped for the next yaw/pair
        static = scene.checker(cand.opening, exclude=scene.blocks)
        for seg in segs:
            if seg.trajectory is None:
                continue
            _, qs, _, _ = seg.trajectory.sample_uniform(50.0)
            chk = static.check_path(qs, resolution=2 * self.config.check_resolution)
            if not chk.ok:
                pairs = static.colliding_pairs(chk.first_bad_q)[:3]
                return None, MotionStatus.COLLISION, f"{seg.name}: the seed's line would hit the cell: {pairs}"
        return segs, MotionStatus.OK, ""
