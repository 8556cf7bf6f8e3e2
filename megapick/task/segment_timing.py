"""Joint paths into timed segments: TOPP-RA under the scenario's limits, then a dense collision re-check.

Every timed trajectory is resampled once into a ``SampledTrajectory`` (TOPP-RA's splines are slow to evaluate
one time at a time, and the executor samples every physics step).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from megapick.model.scenario import RobotLimits
from megapick.task.motion_config import MotionConfig
from megapick.task.stages import Segment, Stage
from planning.collision import CollisionChecker, densify
from planning.robot import RobotModel
from planning.timing import Limits, certify_sampled, retime
from planning.trajectory import SampledTrajectory, Trajectory


def path_length(q: np.ndarray) -> float:
    """Joint-space length (rad) of a path (k, n): sum of the 2-norms of its steps."""
    q = np.asarray(q, dtype=float)
    if q.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())


def sampled(trajectory: Trajectory, rate: float = 250.0) -> Trajectory:
    """The trajectory resampled at ``rate`` (Hz) into a ``SampledTrajectory`` (cubic Hermite through exact
    positions and velocities); a ``SampledTrajectory`` or an empty trajectory is returned as it is."""
    if isinstance(trajectory, SampledTrajectory) or trajectory.duration <= 0:
        return trajectory
    t, q, qd, _ = trajectory.sample_uniform(rate)
    return SampledTrajectory(t, q, qd)


def reversed_trajectory(trajectory: Trajectory, rate: float = 250.0) -> SampledTrajectory:
    """The trajectory played backwards (q(T - t), -qd(T - t)), sampled at ``rate`` (Hz)."""
    t, q, qd, _ = trajectory.sample_uniform(rate)
    T = t[-1]
    return SampledTrajectory(T - t[::-1], q[::-1], -qd[::-1])


def make_limits(robot_limits: RobotLimits, n: int = 6, acceleration_scale: float = 1.0) -> Limits:
    """``planning.timing.Limits`` (n joints) from a scenario's ``RobotLimits``, the acceleration scaled by
    ``acceleration_scale``."""
    return Limits(
        velocity=robot_limits.vector("velocity", n),
        acceleration=robot_limits.vector("acceleration", n) * float(acceleration_scale),
        jerk=robot_limits.vector("jerk", n),
    )


def sigma_along(robot: RobotModel, q: np.ndarray) -> float:
    """Smallest ``sigma_min`` of ``robot`` over about 40 configurations of the path ``q`` (k, n), its end included."""
    step = max(1, len(q) // 40)
    qs = list(q[::step]) + [q[-1]]
    return float(min(robot.sigma_min(x) for x in qs))


class SegmentTimer:
    """Times joint paths into :class:`Segment` objects and re-checks the timed trajectories for collisions.

    Args:
        robot: the arm (for ``sigma_min``).
        limits: joint limits of free moves.
        holding_limits: joint limits while a block is held (the acceleration scaled down).
        config: motion settings (``check_resolution``, ``recheck_rate``, ``corner_radius``).
    """

    def __init__(self, robot: RobotModel, limits: Limits, holding_limits: Limits, config: MotionConfig) -> None:
        self.robot = robot
        self.limits = limits
        self.holding_limits = holding_limits
        self.config = config

    def time(self, path: np.ndarray, holding: bool) -> tuple[Trajectory | None, str]:
        """TOPP-RA timing of the joint path (k, n), rest to rest, under the limits of ``holding``.

        Returns:
            (the sampled trajectory, "") or (None, the reason). A path shorter than 1e-6 rad is a 0.02 s hold.
        """
        path = np.asarray(path, dtype=float)
        if path.shape[0] < 2 or path_length(path) < 1e-6:
            return SampledTrajectory.hold(path[0], 0.02), ""
        res = retime(path, self.holding_limits if holding else self.limits)
        if not res.ok or res.trajectory is None:
            return None, f"TOPP-RA failed: {res.reason}"
        return sampled(res.trajectory), ""

    def recheck(self, trajectory: Trajectory, checker: CollisionChecker) -> tuple[bool, str]:
        """The timed trajectory proven collision-free as it is executed (``config.certify_paths``: its knots and
        the Hermite pieces between them, ``planning.timing.certify_sampled``), or else sampled at
        ``config.recheck_rate`` and checked densely.

        Returns:
            (True, "") or (False, where it collides, or is not proven free, and with what).
        """
        if self.config.certify_paths and isinstance(trajectory, SampledTrajectory):
            chk = certify_sampled(trajectory, checker)
            if not chk.ok:
                return False, f"timed trajectory not proven free in piece {chk.first_bad_index}: {chk.pairs[:3]}"
            return True, ""
        _, q, _, _ = trajectory.sample_uniform(self.config.recheck_rate)
        chk = checker.check_path(q, resolution=self.config.check_resolution)
        if not chk.ok:
            bad = chk.first_bad_q
            pairs = checker.colliding_pairs(bad) if bad is not None else []
            return False, f"timed trajectory collides at index {chk.first_bad_index}: {pairs[:3]}"
        return True, ""

    def single(self, stage: Stage, path: np.ndarray, checker: CollisionChecker) -> tuple[Segment | None, str]:
        """The segment of ``stage``: its path (k, n) timed on its own (rest to rest) and re-checked (the path
        densified once if the spline strays into a collision).

        Returns:
            (the segment, "") or (None, the reason, prefixed with the stage's name).
        """
        holding = stage.holding
        traj, why = self.time(path, holding)
        if traj is None:
            return None, f"{stage.value}: {why}"
        ok, why = self.recheck(traj, checker)
        if not ok:
            traj, why2 = self.time(densify(path, 0.02)[0], holding)
            if traj is None:
                return None, f"{stage.value}: {why2}"
            ok, why = self.recheck(traj, checker)
            if not ok:
                return None, f"{stage.value}: {why}"
        _, q, _, _ = traj.sample_uniform(50.0)
        return Segment(
            stage=stage,
            trajectory=traj,
            path_length=path_length(q),
            min_sigma=sigma_along(self.robot, q),
            path=path,
        ), ""

    def blended(
        self, stages: Sequence[Stage], paths: Sequence[np.ndarray], checkers: Sequence[CollisionChecker]
    ) -> tuple[list[Segment] | None, str]:
        """Consecutive stages timed as one motion (TOPP-RA), split again at the junctions, each piece re-checked.

        The corners are rounded: the waypoints within ``config.corner_radius`` of a junction are dropped, so
        that the spline cuts it. Only the last segment comes to rest.

        Args:
            stages: the stages in order.
            paths: their joint paths, each (k_i, n), each starting where the previous one ends.
            checkers: their collision checkers.

        Returns:
            (the segments, "") or (None, why) when the blended timing fails or a piece collides (the caller
            then times the pieces one by one).
        """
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
        traj, why = self.time(full, any(s.holding for s in stages))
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
        for i, stage in enumerate(stages):
            a, b = cuts[i], cuts[i + 1]
            if b <= a:
                return None, f"{stage.value}: empty piece after blending"
            piece = SampledTrajectory(t[a : b + 1] - t[a], q[a : b + 1], qd[a : b + 1])
            ok, why = self.recheck(piece, checkers[i])
            if not ok:
                return None, f"{stage.value}: {why}"
            segs.append(
                Segment(
                    stage=stage,
                    trajectory=piece,
                    path_length=path_length(q[a : b + 1]),
                    min_sigma=sigma_along(self.robot, q[a : b + 1]),
                    path=paths[i],
                    settle=(i == len(stages) - 1),
                )
            )
        return segs, ""
