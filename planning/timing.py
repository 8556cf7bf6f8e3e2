"""Time-scaling of joint paths: TOPP-RA retiming (verified at 1 kHz) and Ruckig point-to-point moves.

``retime(path, limits)``:

1. the geometric path (k, n) is densified (linear interpolation, L-inf steps <= ``densify`` rad) so that the
   cubic spline TOPP-RA interpolates stays close to the collision-checked straight segments;
2. TOPP-RA (``ParametrizeConstAccel``) under per-joint velocity and acceleration limits on a grid of
   grid (default: every spline knot and every knot-interval midpoint, at most 3000 points; the default grid
   of TOPP-RA overshoots the acceleration limit by up to 25 %);
3. the result is sampled at 1 kHz: the worst velocity/acceleration excess over the limits (as a fraction of
   the limit) and the largest distance (rad, L2) of the timed configurations from the piecewise-linear path
   are measured. If the excess is above ``tolerance`` the limits are scaled down by the measured excess and
   the computation repeated (at most ``max_retries`` times). A trajectory is returned with status OK only
   once verified; otherwise the status says why.

Trajectories start and end at rest. ``point_to_point`` uses Ruckig (jerk-limited, state to state; the offline
edition cannot do intermediate waypoints).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from planning.collision import CollisionChecker
from planning.collision import densify as densify_path
from planning.errors import PlanningError
from planning.trajectory import RuckigTrajectory, ToppraTrajectory, Trajectory

log = logging.getLogger(__name__)

__all__ = ["Limits", "TimingResult", "TimingStatus", "deviation", "point_to_point", "retime", "verify", "violations"]


@dataclass(frozen=True)
class Limits:
    """Per-joint limits: velocity (rad/s), acceleration (rad/s^2), jerk (rad/s^3, optional), shapes (n,)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None = None

    def __post_init__(self) -> None:
        v = np.atleast_1d(np.asarray(self.velocity, dtype=float))
        a = np.broadcast_to(np.asarray(self.acceleration, dtype=float), v.shape).copy()
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "acceleration", a)
        for name, x in (("velocity", v), ("acceleration", a)):
            if not (np.all(np.isfinite(x)) and np.all(x > 0)):
                raise PlanningError(f"{name} limits must be positive and finite, got {x}")
        if self.jerk is not None:
            j = np.broadcast_to(np.asarray(self.jerk, dtype=float), v.shape).copy()
            if not (np.all(np.isfinite(j)) and np.all(j > 0)):
                raise PlanningError(f"jerk limits must be positive and finite, got {j}")
            object.__setattr__(self, "jerk", j)

    @classmethod
    def uniform(cls, n: int, velocity: float, acceleration: float, jerk: float | None = None) -> Limits:
        return cls(np.full(n, velocity), np.full(n, acceleration), None if jerk is None else np.full(n, jerk))

    @property
    def n(self) -> int:
        return int(self.velocity.shape[0])

    def scaled(self, factor: float) -> Limits:
        """Velocity scaled by ``factor``, acceleration by ``factor``, jerk by ``factor`` (0 < factor <= 1)."""
        return Limits(
            self.velocity * factor, self.acceleration * factor, None if self.jerk is None else self.jerk * factor
        )


class TimingStatus(Enum):
    OK = "ok"
    FAILED = "failed"
    LIMIT_VIOLATION = "limit_violation"


@dataclass(frozen=True)
class TimingResult:
    """Outcome of a time-scaling.

    Attributes:
        status: OK only when verified (limits within tolerance, deviation within tolerance).
        trajectory: the timed trajectory (None when the computation failed).
        compute_time: wall time (s), retries and verification included.
        max_violation: worst excess over the velocity/acceleration limits at 1 kHz, fraction of the limit.
        max_deviation: largest distance (rad, L2) of the 1 kHz samples from the piecewise-linear path.
        reason: explanation when not OK.
        attempts: TOPP-RA runs made.
        scale: the smaller of the velocity and acceleration scale factors finally used.
        check_time: part of ``compute_time`` spent re-checking collisions on the timed path (s).
    """

    status: TimingStatus
    trajectory: Trajectory | None
    compute_time: float
    max_violation: float
    max_deviation: float
    reason: str = ""
    attempts: int = 1
    scale: float = 1.0
    check_time: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status is TimingStatus.OK

    @property
    def duration(self) -> float:
        return float(self.trajectory.duration) if self.trajectory is not None else float("nan")


def violations(trajectory: Trajectory, limits: Limits, rate: float = 1000.0) -> dict[str, float]:
    """Worst ratio |x| / limit - 1 for velocity, acceleration (and jerk when limited, by finite differences
    of the sampled acceleration) at ``rate`` Hz; negative values mean margin."""
    if trajectory.n != limits.n:
        raise PlanningError(f"trajectory has {trajectory.n} joints, limits {limits.n}")
    _, _, qd, qdd = trajectory.sample_uniform(rate)
    out = {
        "velocity": float(np.max(np.abs(qd) / limits.velocity)) - 1.0,
        "acceleration": float(np.max(np.abs(qdd) / limits.acceleration)) - 1.0,
    }
    if limits.jerk is not None and qdd.shape[0] > 2:
        jerk = np.diff(qdd, axis=0) * rate
        out["jerk"] = float(np.max(np.abs(jerk) / limits.jerk)) - 1.0
    return out


def verify(trajectory: Trajectory, limits: Limits, rate: float = 1000.0) -> float:
    """Worst velocity/acceleration excess over the limits, as a fraction of the limit (0 when within)."""
    v = violations(trajectory, Limits(limits.velocity, limits.acceleration), rate)
    return max(0.0, v["velocity"], v["acceleration"])


def deviation(q: np.ndarray, path: np.ndarray, chunk: int = 2048) -> float:
    """Largest L2 distance (rad) of the states ``q`` (k, n) from the polyline ``path`` (m, n)."""
    q = np.asarray(q, dtype=float)
    path = np.asarray(path, dtype=float)
    if path.shape[0] == 1:
        return float(np.max(np.linalg.norm(q - path[0], axis=1)))
    a = path[:-1]
    d = path[1:] - a
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    worst = 0.0
    for s in range(0, q.shape[0], chunk):
        x = q[s : s + chunk]
        t = np.clip(np.einsum("kij,ij->ki", x[:, None, :] - a[None], d) / dd, 0.0, 1.0)
        p = a[None] + t[..., None] * d[None]
        dist = np.min(np.linalg.norm(x[:, None, :] - p, axis=2), axis=1)
        worst = max(worst, float(np.max(dist)))
    return worst


def _toppra(waypoints: np.ndarray, limits: Limits, grid_points: int | None):
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    s = s / s[-1]
    spline = ta.SplineInterpolator(s, waypoints)
    vel = constraint.JointVelocityConstraint(limits.velocity)
    acc = constraint.JointAccelerationConstraint(limits.acceleration)
    if grid_points is None:
        # every knot and every knot-interval midpoint (the spline's curvature changes at the knots)
        grid = np.unique(np.concatenate([s, (s[1:] + s[:-1]) / 2]))
        if grid.shape[0] > 3000:
            grid = np.linspace(0.0, 1.0, 3000)
    else:
        grid = np.linspace(0.0, 1.0, grid_points)
    instance = algo.TOPPRA([vel, acc], spline, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    return instance.compute_trajectory(0.0, 0.0), spline, s


def _spline_deviation(spline, s: np.ndarray, seg_of_knot: np.ndarray, path: np.ndarray, per_interval: int = 8) -> float:
    """Largest distance (rad) of the geometric spline from the polyline ``path``: the timed trajectory is
    ``spline(s(t))`` with s(t) monotone onto [0, 1], so this equals the timed path's deviation. Each sample is
    compared with the original segment its knot interval came from and the two neighbours."""
    f = np.arange(per_interval) / per_interval
    ss = np.concatenate([(s[:-1, None] + (s[1:] - s[:-1])[:, None] * f[None]).ravel(), s[-1:]])
    q = np.asarray(spline(ss), dtype=float).reshape(ss.shape[0], -1)
    j = np.clip(np.searchsorted(s, ss, side="right") - 1, 0, s.shape[0] - 2)
    base = seg_of_knot[j]
    nseg = path.shape[0] - 1
    best = np.full(ss.shape[0], np.inf)
    for off in (-1, 0, 1):
        k = np.clip(base + off, 0, nseg - 1)
        a, b = path[k], path[k + 1]
        d = b - a
        t = np.clip(np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-18), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(q - (a + t[:, None] * d), axis=1))
    return float(np.max(best))


def retime(
    path: np.ndarray,
    limits: Limits,
    *,
    densify: float = 0.05,
    grid_points: int | None = None,
    tolerance: float = 0.01,
    deviation_tolerance: float = 0.02,
    max_retries: int = 4,
    checker: CollisionChecker | None = None,
) -> TimingResult:
    """Time-optimal retiming of a joint path with TOPP-RA, verified at 1 kHz.

    Args:
        path: (k, n) geometric path (rad), k >= 2; consecutive duplicates are dropped.
        limits: per-joint velocity/acceleration limits.
        densify: largest joint step (rad, L-inf) between spline knots.
        grid_points: TOPP-RA grid size (uniform in s); default knots + midpoints (at most 3000).
        tolerance: allowed limit excess (fraction of the limit) at 1 kHz.
        deviation_tolerance: allowed distance (rad) of the timed path from the polyline.
        max_retries: limit rescalings after a violation (velocity and acceleration limits are scaled
            separately, each by the excess measured on it).
        checker: when given, the timed trajectory sampled at 1 kHz is also collision-checked (the spline
            strays a few mm from the checked segments); on a collision the path is densified twice as
            finely and retimed (at most twice) before the status becomes FAILED.
    """
    t0 = time.perf_counter()
    res = _retime(path, limits, densify, grid_points, tolerance, deviation_tolerance, max_retries)
    if checker is None or not res.ok:
        return res
    step = densify
    check_time = 0.0
    for _ in range(3):
        tc = time.perf_counter()
        _, q, _, _ = res.trajectory.sample_uniform(1000.0)
        # keep the 1 kHz samples where some joint has moved 0.01 rad since the last kept one; check_path
        # interpolates between kept samples at <= 0.01 rad, so no state of the timed path is skipped by more
        cum = np.concatenate([[0.0], np.cumsum(np.max(np.abs(np.diff(q, axis=0)), axis=1))])
        keep = np.concatenate([[True], np.diff(np.floor(cum / 0.01)) > 0])
        keep[-1] = True
        check = checker.check_path(q[keep], 0.01)
        check_time += time.perf_counter() - tc
        if check.ok:
            return replace(res, compute_time=time.perf_counter() - t0, check_time=check_time)
        bad = f"timed path collides ({check.pairs}) near sample {check.first_bad_index} with knots every {step} rad"
        step /= 2
        again = _retime(path, limits, step, grid_points, tolerance, deviation_tolerance, max_retries)
        if not again.ok:
            break
        res = again
    return replace(
        res, status=TimingStatus.FAILED, compute_time=time.perf_counter() - t0, reason=bad, check_time=check_time
    )


def _retime(
    path: np.ndarray,
    limits: Limits,
    densify: float,
    grid_points: int | None,
    tolerance: float,
    deviation_tolerance: float,
    max_retries: int,
) -> TimingResult:
    t0 = time.perf_counter()
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != limits.n or not np.all(np.isfinite(path)):
        raise PlanningError(f"path must be a finite (k, {limits.n}) array, got shape {path.shape}")
    if not densify > 0:
        raise PlanningError(f"densify must be positive (rad), got {densify}")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    path = path[keep]
    if path.shape[0] < 2:
        from planning.trajectory import SampledTrajectory

        return TimingResult(TimingStatus.OK, SampledTrajectory.hold(path[0], 0.0), time.perf_counter() - t0, 0.0, 0.0)
    waypoints, seg_of_knot = densify_path(path, densify)
    n_grid = grid_points
    vscale, ascale, scale = 1.0, 1.0, 1.0
    last_v, last_d = float("nan"), float("nan")
    traj = None
    for attempt in range(1, max_retries + 2):
        try:
            spline, geo, s_knots = _toppra(
                waypoints, Limits(limits.velocity * vscale, limits.acceleration * ascale), n_grid
            )
        except Exception as exc:  # noqa: BLE001 - toppra raises assorted errors
            return TimingResult(
                TimingStatus.FAILED, None, time.perf_counter() - t0, last_v, last_d, f"TOPP-RA: {exc}", attempt, scale
            )
        if spline is None:
            return TimingResult(
                TimingStatus.FAILED,
                None,
                time.perf_counter() - t0,
                last_v,
                last_d,
                "TOPP-RA found no parametrisation",
                attempt,
                scale,
            )
        traj = ToppraTrajectory(spline)
        viol = violations(traj, Limits(limits.velocity, limits.acceleration))
        last_v = max(0.0, viol["velocity"], viol["acceleration"])
        last_d = _spline_deviation(geo, s_knots, seg_of_knot[1:] if seg_of_knot.shape[0] > 1 else seg_of_knot, path)
        scale = min(vscale, ascale)
        if last_d > deviation_tolerance:
            return TimingResult(
                TimingStatus.FAILED,
                traj,
                time.perf_counter() - t0,
                last_v,
                last_d,
                f"timed path deviates {last_d:.4f} rad from the geometric path (> {deviation_tolerance}); densify more",
                attempt,
                scale,
            )
        if last_v <= tolerance:
            return TimingResult(TimingStatus.OK, traj, time.perf_counter() - t0, last_v, last_d, "", attempt, scale)
        if viol["velocity"] > tolerance:
            vscale *= 0.995 / (1.0 + viol["velocity"])
        if viol["acceleration"] > tolerance:
            ascale *= 0.995 / (1.0 + viol["acceleration"])
        log.debug("TOPP-RA overshoot %.3f; retrying with limits x%.4f / x%.4f", last_v, vscale, ascale)
    return TimingResult(
        TimingStatus.LIMIT_VIOLATION,
        traj,
        time.perf_counter() - t0,
        last_v,
        last_d,
        f"limits exceeded by {last_v * 100:.2f} % after {max_retries} rescalings",
        max_retries + 1,
        scale,
    )


def point_to_point(
    q0: np.ndarray,
    q1: np.ndarray,
    limits: Limits,
    qd0: np.ndarray | None = None,
    qd1: np.ndarray | None = None,
) -> TimingResult:
    """A jerk-limited, time-optimal state-to-state move with Ruckig (straight in joint space only when both
    velocities are zero; otherwise not path-following: check collisions on the samples).

    Args:
        q0, q1: (n,) start and target positions (rad).
        limits: velocity, acceleration and jerk limits; jerk None uses 10 x acceleration (1/s).
        qd0, qd1: (n,) start and target velocities (rad/s); default zero (at rest).
    """
    from ruckig import InputParameter, Result, Ruckig
    from ruckig import Trajectory as RTrajectory

    t0 = time.perf_counter()
    n = limits.n
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    for name, x in (("q0", q0), ("q1", q1)):
        if x.shape != (n,) or not np.all(np.isfinite(x)):
            raise PlanningError(f"{name} must be a finite array of shape ({n},), got {x!r}")
    qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, dtype=float)
    qd1 = np.zeros(n) if qd1 is None else np.asarray(qd1, dtype=float)
    jerk = limits.jerk if limits.jerk is not None else 10.0 * limits.acceleration
    otg = Ruckig(n)
    inp = InputParameter(n)
    inp.current_position = q0.tolist()
    inp.current_velocity = qd0.tolist()
    inp.current_acceleration = [0.0] * n
    inp.target_position = q1.tolist()
    inp.target_velocity = qd1.tolist()
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = jerk.tolist()
    rt = RTrajectory(n)
    try:
        result = otg.calculate(inp, rt)
    except RuntimeError as exc:
        return TimingResult(
            TimingStatus.FAILED, None, time.perf_counter() - t0, float("nan"), float("nan"), f"Ruckig: {exc}"
        )
    if result not in (Result.Working, Result.Finished):
        return TimingResult(
            TimingStatus.FAILED, None, time.perf_counter() - t0, float("nan"), float("nan"), f"Ruckig: {result}"
        )
    traj = RuckigTrajectory(rt, n)
    compute = time.perf_counter() - t0
    v = violations(traj, Limits(limits.velocity, limits.acceleration, jerk))
    worst = max(0.0, v["velocity"], v["acceleration"])
    if worst > 0.01:
        return TimingResult(
            TimingStatus.LIMIT_VIOLATION, traj, compute, worst, 0.0, f"Ruckig exceeded limits by {worst:.3%}"
        )
    return TimingResult(TimingStatus.OK, traj, compute, worst, 0.0)
