"""Time-scaling of joint paths: TOPP-RA retiming (verified at 1 kHz) and Ruckig point-to-point moves.

``retime(path, limits)``:

1. the geometric path (k, n) is densified (linear interpolation, L-inf steps <= ``densify`` rad) so that the
   cubic spline TOPP-RA interpolates stays close to the collision-checked straight segments;
2. TOPP-RA (``ParametrizeConstAccel``, interpolation discretisation) under per-joint velocity and acceleration
   limits. Between its grid points the joint acceleration of a piece of the spline is a quadratic in the path
   parameter whose bulge grows with the change of the path's curvature over the grid interval, so each knot
   interval is cut into ``m`` grid intervals with ``ds * |dq''| / |q'| / m^2 <= grid_tolerance`` (dimensionless;
   few points on straight stretches, up to 16 per knot interval at corners). With the default 0.01 the 1 kHz
   acceleration stays within 1 % of the limit on the first run (MBM paths: 0.9 % worst, 0.3 % median); the
   former grid (every knot and knot midpoint, ``grid_tolerance=None``) overshot by 16 % median, 45 % worst;
3. the result is sampled at 1 kHz: the worst velocity/acceleration excess over the limits (as a fraction of
   the limit) and the largest distance (rad, L2) of the timed path from the piecewise-linear path are
   measured. A small excess (<= ``time_scaling_max``) is removed by slowing the whole trajectory uniformly
   (time x k scales velocities by 1/k and accelerations by 1/k^2 exactly), a larger one by scaling the limits
   down and running TOPP-RA again (at most ``max_retries`` times); either way the final trajectory is
   sampled at 1 kHz again. A trajectory is returned with status OK only once verified; otherwise the status
   says why;
4. with a ``checker`` the timed path is proven collision-free (``certify``, the default): the spline TOPP-RA
   follows is cut at its knots, and further inside knot intervals until each piece stays within
   ``CURVE_DEVIATION`` rad (per joint) of its chord (a cubic's distance from its chord is at most
   ``max |q''| h^2 / 8``), and the chords are certified with that deviation added to every pair's margin
   (:meth:`~planning.collision.CollisionChecker.certify_curve`). Without ``certify`` the timed path is checked
   at states <= 0.01 rad apart, and where it collides the piecewise-linear path around that place is re-checked
   at 0.001 rad: if the geometric path itself collides there the result is FAILED at once with that reason
   (retiming cannot fix a path that grazes an obstacle). Either way a timed path that fails is re-timed with
   knots twice as dense (at most twice) so that the spline hugs the checked segments more tightly.

Trajectories start and end at rest. ``point_to_point`` uses Ruckig (jerk-limited, state to state; the offline
edition cannot do intermediate waypoints).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from enum import Enum
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from planning.collision import CollisionChecker, PathCheck
from planning.errors import PlanningError
from planning.trajectory import RuckigTrajectory, SampledTrajectory, ToppraTrajectory, Trajectory

if TYPE_CHECKING:
    from planning.robot import RobotModel

log = logging.getLogger(__name__)

CURVE_DEVIATION = 2e-4  # rad per joint: a certified timed path's pieces stay this close to their chords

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

    @classmethod
    def from_robot(cls, robot: RobotModel, acceleration_scale: float = 1.0) -> Limits:
        """The limits of a robot model: its velocity (the URDF's or given), its acceleration times
        ``acceleration_scale`` and its jerk (None when the model has none), each shape (n,).

        Args:
            robot: the arm; its acceleration limits must have been given (a URDF has none).
            acceleration_scale: factor (> 0) on the acceleration, for gentler moves (while holding, say);
                velocity and jerk are kept.

        Raises:
            PlanningError: the robot has no acceleration limits, or the scale is not positive and finite.
        """
        scale = float(acceleration_scale)
        if not (np.isfinite(scale) and scale > 0):
            raise PlanningError(f"acceleration_scale must be positive and finite, got {acceleration_scale}")
        jerk = None if robot.jerk is None else robot.jerk.copy()
        return cls(velocity=robot.velocity.copy(), acceleration=robot.acceleration * scale, jerk=jerk)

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
        time_scale: uniform time scaling k applied to TOPP-RA's result to remove a small overshoot (1: none).
        collision_retimes: re-timings with denser knots after the timed path collided where the geometric
            path is free (each counted in ``attempts`` too).
        phases: wall time (s) by phase: ``prepare`` (densify, spline, grid, deviation), ``toppra`` (all runs),
            ``verify`` (1 kHz limit checks), ``check`` (collision re-check, with a checker).
        cpu_time: CPU time of this process over the call (s; less sensitive than wall time to other jobs on a
            shared machine), retries and re-check included; 0 for Ruckig.
        check_cpu_time: the collision re-check's part of ``cpu_time`` (s).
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
    time_scale: float = 1.0
    phases: dict[str, float] = field(default_factory=dict)
    collision_retimes: int = 0
    cpu_time: float = 0.0
    check_cpu_time: float = 0.0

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


GRID_MAX_SUBDIVISION = 16
"""Most grid intervals per knot interval of the spline."""
GRID_MIN_INTERVALS = 32
"""Fewest grid intervals over a path (a straight path has no curvature to refine on, and TOPP-RA needs room
to speed up and slow down: a grid of its two end points gives an infinite duration)."""
GRID_MAX_POINTS = 6000
"""Largest TOPP-RA grid (its solve time grows linearly with the grid)."""


def _densify(path: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised linear densification, same output as ``planning.collision.densify``: states (m, n) with
    every waypoint and L-inf steps <= ``step`` rad, and for each state the index of its path segment."""
    d = np.diff(path, axis=0)
    m = np.maximum(1, np.ceil(np.max(np.abs(d), axis=1) / step - 1e-12).astype(int))
    seg = np.repeat(np.arange(d.shape[0]), m)
    frac = (np.arange(seg.shape[0]) - np.repeat(np.cumsum(m) - m, m) + 1) / np.repeat(m, m)
    states = np.vstack([path[:1], path[seg] + frac[:, None] * d[seg]])
    return states, np.concatenate([[0], seg])


@lru_cache(maxsize=16)
def _constraints(velocity: tuple[float, ...], acceleration: tuple[float, ...]) -> tuple[Any, Any]:
    """TOPP-RA's joint velocity and acceleration constraints (stateless; building them formats the limit
    arrays into strings, ~1 ms, so they are cached per limit set)."""
    import toppra.constraint as constraint

    return (
        constraint.JointVelocityConstraint(np.array(velocity)),
        constraint.JointAccelerationConstraint(np.array(acceleration)),
    )


def _grid(spline: Any, s: np.ndarray, grid_tolerance: float | None, grid_points: int | None) -> np.ndarray:
    """TOPP-RA grid over the knots ``s`` (k,) of ``spline`` (see the module docstring)."""
    if grid_points is not None:
        return np.linspace(0.0, 1.0, grid_points)
    if grid_tolerance is None:
        # the former default: every knot and every knot-interval midpoint
        grid = np.unique(np.concatenate([s, (s[1:] + s[:-1]) / 2]))
        return grid if grid.shape[0] <= 3000 else np.linspace(0.0, 1.0, 3000)
    d1 = np.abs(np.asarray(spline(s, 1), dtype=float).reshape(s.shape[0], -1))
    d2 = np.asarray(spline(s, 2), dtype=float).reshape(s.shape[0], -1)
    ds = np.diff(s)
    speed = np.maximum(np.maximum(np.max(d1[:-1], axis=1), np.max(d1[1:], axis=1)), 1e-12)
    bulge = ds * np.max(np.abs(np.diff(d2, axis=0)), axis=1) / speed
    m = np.clip(np.ceil(np.sqrt(bulge / grid_tolerance)), 1, GRID_MAX_SUBDIVISION)
    m = np.maximum(m, np.ceil(ds * GRID_MIN_INTERVALS - 1e-9)).astype(int)
    if m.sum() > GRID_MAX_POINTS:
        m = np.maximum(1, (m * (GRID_MAX_POINTS / m.sum())).astype(int))
    start = np.repeat(np.arange(ds.shape[0]), m)
    sub = np.arange(start.shape[0]) - np.repeat(np.cumsum(m) - m, m)
    return np.concatenate([s[start] + ds[start] * sub / m[start], [1.0]])


def _spline(waypoints: np.ndarray) -> tuple[Any, np.ndarray]:
    """Cubic spline through ``waypoints`` (k, n) over the normalised polyline length s in [0, 1]."""
    import toppra as ta

    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    s = s / s[-1]
    return ta.SplineInterpolator(s, waypoints), s


def _toppra(spline: Any, grid: np.ndarray, limits: Limits) -> Any:
    import toppra.algorithm as algo

    vel, acc = _constraints(tuple(limits.velocity.tolist()), tuple(limits.acceleration.tolist()))
    instance = algo.TOPPRA([vel, acc], spline, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    return instance.compute_trajectory(0.0, 0.0)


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


def _nearest_segment(path: np.ndarray, q: np.ndarray) -> int:
    """Index i of the segment path[i] -> path[i+1] closest (L2) to the state ``q`` (n,)."""
    a = path[:-1]
    d = path[1:] - a
    t = np.clip(np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-18), 0.0, 1.0)
    return int(np.argmin(np.linalg.norm(q - (a + t[:, None] * d), axis=1)))


def curve_pieces(spline: Any, s: np.ndarray, deviation: float = CURVE_DEVIATION) -> tuple[np.ndarray, np.ndarray]:
    """Knots of the geometric spline TOPP-RA follows, dense enough that each piece between consecutive knots
    stays within ``deviation`` (rad, per joint) of its chord.

    On a knot interval of length h the cubic's second derivative is linear, so its largest magnitude is at an
    end and the curve lies within ``max |q''| h^2 / 8`` of the chord; intervals above ``deviation`` are cut into
    equal parts until each part is below it.

    Args:
        spline: the spline over ``s`` (``spline(s, 2)`` is its second derivative).
        s: (k,) its knots.
        deviation: the bound to reach (rad).

    Returns:
        (knots (m, n) on the curve, in order; deviation bound of each piece (m - 1, n)).
    """
    d2 = np.abs(np.asarray(spline(s, 2), dtype=float).reshape(s.shape[0], -1))
    h = np.diff(s)
    bulge = np.max(np.maximum(d2[:-1], d2[1:]), axis=1) * h * h / 8.0
    parts = np.maximum(1, np.ceil(np.sqrt(bulge / deviation) - 1e-12)).astype(int)
    piece = np.repeat(np.arange(h.shape[0]), parts)
    frac = (np.arange(piece.shape[0]) - np.repeat(np.cumsum(parts) - parts, parts)) / np.repeat(parts, parts)
    ss = np.concatenate([s[piece] + h[piece] * frac, s[-1:]])
    q = np.asarray(spline(ss), dtype=float).reshape(ss.shape[0], -1)
    d2 = np.abs(np.asarray(spline(ss, 2), dtype=float).reshape(ss.shape[0], -1))
    hh = np.diff(ss)
    return q, np.maximum(d2[:-1], d2[1:]) * (hh * hh)[:, None] / 8.0


def certify_sampled(trajectory: SampledTrajectory, checker: CollisionChecker) -> PathCheck:
    """Prove a ``SampledTrajectory`` collision-free everywhere, between its knots too.

    Between two knots its cubic Hermite piece has a second derivative linear in time, so the largest is at an
    end: ``(6 (q1 - q0) - h (4 v0 + 2 v1)) / h^2`` and ``(-6 (q1 - q0) + h (2 v0 + 4 v1)) / h^2``; the piece lies
    within that times ``h^2 / 8`` of its chord, and the chords are certified with that deviation
    (:meth:`~planning.collision.CollisionChecker.certify_curve`).

    Args:
        trajectory: the trajectory as it is executed.
        checker: the collision checker of its world.

    Returns:
        The check (``first_bad_index``: the knot interval where the proof stopped).
    """
    q, v, t = trajectory.q, trajectory.qd, trajectory.times
    if q.shape[0] < 2:
        return checker.certify_path(np.vstack([q[0], q[0]]))
    h = np.diff(t)[:, None]
    dq = np.diff(q, axis=0)
    a0 = (6.0 * dq - h * (4.0 * v[:-1] + 2.0 * v[1:])) / (h * h)
    a1 = (-6.0 * dq + h * (2.0 * v[:-1] + 4.0 * v[1:])) / (h * h)
    return checker.certify_curve(q, np.maximum(np.abs(a0), np.abs(a1)) * h * h / 8.0)


def _timed_states(trajectory: Trajectory, step: float = 0.01) -> np.ndarray:
    """The 1 kHz samples of ``trajectory`` thinned to those where some joint has moved ``step`` rad (L-inf,
    summed along the samples) since the last kept one, first and last kept; ``check_path`` interpolates
    linearly between kept samples at <= ``step``, so no state of the timed path is skipped by more than that.

    (Sampling the geometric spline at a uniform 0.0095 rad arc length instead needs 20 % fewer checks but
    missed a 0.3 mm contact on MBM bookshelf_thin/0008 that these samples hit: contacts that shallow fall
    between any 0.01 rad checks by chance.)
    """
    _, q, _, _ = trajectory.sample_uniform(1000.0)
    cum = np.concatenate([[0.0], np.cumsum(np.max(np.abs(np.diff(q, axis=0)), axis=1))])
    keep = np.concatenate([[True], np.diff(np.floor(cum / step)) > 0])
    keep[-1] = True
    return q[keep]


def retime(
    path: np.ndarray,
    limits: Limits,
    *,
    densify: float = 0.05,
    grid_points: int | None = None,
    grid_tolerance: float | None = 0.01,
    tolerance: float = 0.01,
    deviation_tolerance: float = 0.02,
    max_retries: int = 4,
    time_scaling_max: float = 0.05,
    checker: CollisionChecker | None = None,
    certify: bool = True,
) -> TimingResult:
    """Time-optimal retiming of a joint path with TOPP-RA, verified at 1 kHz.

    Args:
        path: (k, n) geometric path (rad), k >= 2; consecutive duplicates are dropped.
        limits: per-joint velocity/acceleration limits.
        densify: largest joint step (rad, L-inf) between spline knots.
        grid_points: TOPP-RA grid size (uniform in s); default None: the curvature-adaptive grid.
        grid_tolerance: aimed-at relative acceleration bulge between grid points (dimensionless, see the module
            docstring); None gives the former grid of every knot and knot midpoint (at most 3000 points).
        tolerance: allowed limit excess (fraction of the limit) at 1 kHz.
        deviation_tolerance: allowed distance (rad) of the timed path from the polyline.
        max_retries: TOPP-RA re-runs with scaled limits after a violation (velocity and acceleration limits
            are scaled separately, each by the excess measured on it).
        time_scaling_max: an excess up to this fraction is removed by a uniform time scaling instead of a
            re-run (0 re-runs TOPP-RA on every excess beyond ``tolerance``, as before).
        checker: when given, the timed trajectory is also collision-checked (see the module docstring).
        certify: with a checker, prove the timed path free (see the module docstring); False: check it at
            states 0.01 rad apart.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    res = _retime(
        path,
        limits,
        densify,
        grid_points,
        grid_tolerance,
        tolerance,
        deviation_tolerance,
        max_retries,
        time_scaling_max,
    )
    if checker is None or not res.ok:
        return res
    path = _clean(path, limits)
    step = densify
    check_time = check_cpu = 0.0
    phases = dict(res.phases)
    attempts = res.attempts
    retimes = 0
    for _ in range(3):
        tc, cc = time.perf_counter(), time.process_time()
        if certify:
            knots, _ = _densify(path, step)
            check = checker.certify_curve(*curve_pieces(*_spline(knots)))
        else:
            check = checker.check_path(_timed_states(res.trajectory), 0.01)
        check_time += time.perf_counter() - tc
        check_cpu += time.process_time() - cc
        if check.ok:
            phases["check"] = check_time
            return replace(
                res,
                compute_time=time.perf_counter() - t0,
                check_time=check_time,
                cpu_time=time.process_time() - c0,
                check_cpu_time=check_cpu,
                attempts=attempts,
                phases=phases,
                collision_retimes=retimes,
            )
        bad = f"timed path collides ({check.pairs}) near sample {check.first_bad_index} with knots every {step} rad"
        if certify:
            bad = (
                f"timed path not proven free ({check.pairs or 'too close for too long'}) on piece "
                f"{check.first_bad_index} with knots every {step} rad"
            )
        # does the checked polyline itself collide there, between its 0.01 rad checks?
        tc, cc = time.perf_counter(), time.process_time()
        i = _nearest_segment(path, check.first_bad_q)
        lo, hi = max(0, i - 1), min(path.shape[0] - 1, i + 2)
        fine = checker.check_path(path[lo : hi + 1], 0.001)
        check_time += time.perf_counter() - tc
        check_cpu += time.process_time() - cc
        if not fine.ok:
            bad = (
                f"the geometric path itself collides ({fine.pairs}) on segment {lo + fine.first_bad_index} "
                f"when re-checked at 0.001 rad; the timed path follows it within {res.max_deviation:.4f} rad "
                f"and touches the same obstacle: re-plan with a margin (padding)"
            )
            break
        if retimes == 2:
            break
        step /= 2
        retimes += 1
        again = _retime(
            path,
            limits,
            step,
            grid_points,
            grid_tolerance,
            tolerance,
            deviation_tolerance,
            max_retries,
            time_scaling_max,
        )
        attempts += again.attempts
        for key, value in again.phases.items():
            phases[key] = phases.get(key, 0.0) + value
        if not again.ok:
            bad += f"; re-timed with knots every {step} rad: {again.reason}"
            break
        res = again
    phases["check"] = check_time
    return replace(
        res,
        status=TimingStatus.FAILED,
        compute_time=time.perf_counter() - t0,
        reason=bad,
        check_time=check_time,
        cpu_time=time.process_time() - c0,
        check_cpu_time=check_cpu,
        attempts=attempts,
        phases=phases,
        collision_retimes=retimes,
    )


def _clean(path: np.ndarray, limits: Limits) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != limits.n or not np.all(np.isfinite(path)):
        raise PlanningError(f"path must be a finite (k, {limits.n}) array, got shape {path.shape}")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    return path[keep]


def _retime(
    path: np.ndarray,
    limits: Limits,
    densify: float,
    grid_points: int | None,
    grid_tolerance: float | None,
    tolerance: float,
    deviation_tolerance: float,
    max_retries: int,
    time_scaling_max: float,
) -> TimingResult:
    t0, c0 = time.perf_counter(), time.process_time()
    if not densify > 0:
        raise PlanningError(f"densify must be positive (rad), got {densify}")
    if grid_tolerance is not None and not grid_tolerance > 0:
        raise PlanningError(f"grid_tolerance must be positive or None, got {grid_tolerance}")
    path = _clean(path, limits)
    if path.shape[0] < 2:
        return TimingResult(TimingStatus.OK, SampledTrajectory.hold(path[0], 0.0), time.perf_counter() - t0, 0.0, 0.0)
    phases = {"prepare": 0.0, "toppra": 0.0, "verify": 0.0}
    waypoints, seg_of_knot = _densify(path, densify)
    geo, s_knots = _spline(waypoints)
    grid = _grid(geo, s_knots, grid_tolerance, grid_points)
    last_d = _spline_deviation(geo, s_knots, seg_of_knot[1:] if seg_of_knot.shape[0] > 1 else seg_of_knot, path)
    phases["prepare"] = time.perf_counter() - t0

    def result(status: TimingStatus, traj, v: float, reason: str, attempt: int, scale: float, k: float = 1.0):
        return TimingResult(
            status,
            traj,
            time.perf_counter() - t0,
            v,
            last_d,
            reason,
            attempt,
            scale,
            0.0,
            k,
            dict(phases),
            cpu_time=time.process_time() - c0,
        )

    if last_d > deviation_tolerance:
        return result(
            TimingStatus.FAILED,
            None,
            float("nan"),
            f"timed path deviates {last_d:.4f} rad from the geometric path (> {deviation_tolerance}); densify more",
            0,
            1.0,
        )
    vscale, ascale, scale = 1.0, 1.0, 1.0
    last_v = float("nan")
    traj = None
    for attempt in range(1, max_retries + 2):
        tt = time.perf_counter()
        try:
            spline = _toppra(geo, grid, Limits(limits.velocity * vscale, limits.acceleration * ascale))
        except Exception as exc:  # noqa: BLE001 - toppra raises assorted errors
            phases["toppra"] += time.perf_counter() - tt
            return result(TimingStatus.FAILED, None, last_v, f"TOPP-RA: {exc}", attempt, scale)
        phases["toppra"] += time.perf_counter() - tt
        if spline is None:
            return result(TimingStatus.FAILED, None, last_v, "TOPP-RA found no parametrisation", attempt, scale)
        tv = time.perf_counter()
        traj = ToppraTrajectory(spline)
        viol = violations(traj, Limits(limits.velocity, limits.acceleration))
        last_v = max(0.0, viol["velocity"], viol["acceleration"])
        scale = min(vscale, ascale)
        if last_v <= tolerance:
            phases["verify"] += time.perf_counter() - tv
            return result(TimingStatus.OK, traj, last_v, "", attempt, scale)
        if last_v <= time_scaling_max:
            # slow the whole trajectory down: time x k gives velocities / k and accelerations / k^2 exactly
            k = max(1.0 + max(0.0, viol["velocity"]), float(np.sqrt(1.0 + max(0.0, viol["acceleration"]))))
            slow = ToppraTrajectory(spline, time_scale=k)
            sv = violations(slow, Limits(limits.velocity, limits.acceleration))
            v_slow = max(0.0, sv["velocity"], sv["acceleration"])
            phases["verify"] += time.perf_counter() - tv
            if v_slow <= tolerance:
                log.debug("TOPP-RA overshoot %.4f removed by slowing down x%.4f", last_v, k)
                return result(TimingStatus.OK, slow, v_slow, "", attempt, scale, k)
        else:
            phases["verify"] += time.perf_counter() - tv
        if viol["velocity"] > tolerance:
            vscale *= 0.995 / (1.0 + viol["velocity"])
        if viol["acceleration"] > tolerance:
            ascale *= 0.995 / (1.0 + viol["acceleration"])
        log.debug("TOPP-RA overshoot %.3f; retrying with limits x%.4f / x%.4f", last_v, vscale, ascale)
    return result(
        TimingStatus.LIMIT_VIOLATION,
        traj,
        last_v,
        f"limits exceeded by {last_v * 100:.2f} % after {max_retries} rescalings",
        max_retries + 1,
        scale,
    )


def _calculate(otg: Any, inp: Any, n: int, t0: float) -> tuple[Any, TimingResult | None]:
    """Ruckig's trajectory for ``inp``, or (None, the failed result) when it cannot be calculated."""
    from ruckig import Result
    from ruckig import Trajectory as RTrajectory

    rt = RTrajectory(n)
    try:
        result = otg.calculate(inp, rt)
    except RuntimeError as exc:
        return None, TimingResult(
            TimingStatus.FAILED, None, time.perf_counter() - t0, float("nan"), float("nan"), f"Ruckig: {exc}"
        )
    if result not in (Result.Working, Result.Finished):
        return None, TimingResult(
            TimingStatus.FAILED, None, time.perf_counter() - t0, float("nan"), float("nan"), f"Ruckig: {result}"
        )
    return RuckigTrajectory(rt, n), None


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
    from ruckig import InputParameter, Ruckig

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
    traj, failed = _calculate(otg, inp, n, t0)
    if failed is not None:
        return failed
    compute = time.perf_counter() - t0
    v = violations(traj, Limits(limits.velocity, limits.acceleration, jerk))
    worst = max(0.0, v["velocity"], v["acceleration"])
    if worst > 0.01:
        return TimingResult(
            TimingStatus.LIMIT_VIOLATION, traj, compute, worst, 0.0, f"Ruckig exceeded limits by {worst:.3%}"
        )
    return TimingResult(TimingStatus.OK, traj, compute, worst, 0.0)


def stop(q0: np.ndarray, qd0: np.ndarray, limits: Limits, qdd0: np.ndarray | None = None) -> TimingResult:
    """The fastest jerk-limited stop from a moving state (Ruckig's velocity interface, target velocity and
    acceleration zero): where an interrupted motion can come to rest within the limits.

    Args:
        q0, qd0: (n,) current positions (rad) and velocities (rad/s).
        limits: velocity, acceleration and jerk limits; jerk None uses 10 x acceleration (1/s).
        qdd0: (n,) current accelerations (rad/s^2); default zero.

    Raises:
        PlanningError: a state of the wrong shape or not finite.
    """
    from ruckig import ControlInterface, InputParameter, Ruckig

    t0 = time.perf_counter()
    n = limits.n
    state = [np.asarray(x, dtype=float) for x in (q0, qd0, np.zeros(n) if qdd0 is None else qdd0)]
    for name, x in zip(("q0", "qd0", "qdd0"), state, strict=True):
        if x.shape != (n,) or not np.all(np.isfinite(x)):
            raise PlanningError(f"{name} must be a finite array of shape ({n},), got {x!r}")
    jerk = limits.jerk if limits.jerk is not None else 10.0 * limits.acceleration
    otg = Ruckig(n)
    inp = InputParameter(n)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = (x.tolist() for x in state)
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = np.maximum(limits.velocity, np.abs(state[1])).tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = jerk.tolist()
    traj, failed = _calculate(otg, inp, n, t0)
    if failed is not None:
        return failed
    return TimingResult(TimingStatus.OK, traj, time.perf_counter() - t0, 0.0, 0.0)
