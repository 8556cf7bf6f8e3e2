"""Joint-space trajectories: one ``Trajectory`` type that everything timed in the library returns.

A trajectory maps time ``t`` (s, clipped to ``[0, duration]``) to joint positions (rad), velocities
(rad/s) and accelerations (rad/s^2). Implementations:

- :class:`SampledTrajectory`: cubic Hermite interpolation through timed knots (velocities given or
  estimated by finite differences).
- :class:`ConcatenatedTrajectory`: parts played one after the other.
- :class:`ToppraTrajectory`: wraps the spline TOPP-RA returns (``eval``/``evald``/``evaldd``).
- :class:`RuckigTrajectory`: wraps a calculated ``ruckig.Trajectory`` (``at_time``).
- :class:`PiecewiseAccelerationTrajectory`: a constant acceleration per interval (what the trajectory
  optimiser returns), exact between its knots.

Example:
    >>> traj = SampledTrajectory(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [1.0, 2.0]]), np.zeros((2, 2)))
    >>> q, qd, qdd = traj.sample(0.5)
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np

from planning.errors import PlanningError

log = logging.getLogger(__name__)

__all__ = [
    "ConcatenatedTrajectory",
    "PiecewiseAccelerationTrajectory",
    "RuckigTrajectory",
    "SampledTrajectory",
    "ToppraTrajectory",
    "Trajectory",
]


class Trajectory(ABC):
    """A joint trajectory of ``n`` joints over ``[0, duration]`` seconds."""

    duration: float
    n: int

    @abstractmethod
    def _sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample at times ``t`` (k,), already clipped; returns three (k, n) arrays."""

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations at time(s) ``t``.

        Args:
            t: a time (s) or an array of times of shape (k,); clipped to ``[0, duration]``.

        Returns:
            ``(q, qd, qdd)``, each of shape (n,) for a scalar ``t`` or (k, n) for an array.
        """
        ta = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(ta)):
            raise PlanningError(f"sample times must be finite, got {t}")
        scalar = ta.ndim == 0
        tt = np.clip(np.atleast_1d(ta).ravel(), 0.0, self.duration)
        q, qd, qdd = self._sample(tt)
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def sample_uniform(self, rate: float = 1000.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sample at a fixed rate (Hz) from 0 to ``duration`` inclusive.

        Returns:
            ``(t, q, qd, qdd)`` with ``t`` of shape (k,) and the others (k, n).
        """
        if not rate > 0:
            raise PlanningError(f"sample rate must be positive, got {rate}")
        k = int(np.floor(self.duration * rate + 1e-9)) + 1
        t = np.arange(k) / rate
        if t[-1] < self.duration - 1e-12:
            t = np.append(t, self.duration)
        q, qd, qdd = self.sample(t)
        return t, q, qd, qdd

    @property
    def start(self) -> np.ndarray:
        """Configuration at t = 0, shape (n,)."""
        return self.sample(0.0)[0]

    @property
    def end(self) -> np.ndarray:
        """Configuration at t = duration, shape (n,)."""
        return self.sample(self.duration)[0]


class SampledTrajectory(Trajectory):
    """Cubic Hermite interpolation through timed knots.

    Args:
        times: knot times (s), shape (k,), strictly increasing, k >= 1 (a single knot is a hold of
            duration 0).
        q: knot positions (rad), shape (k, n).
        qd: knot velocities (rad/s), shape (k, n); ``None`` estimates them by finite differences
            (one-sided at the ends, the time-weighted central difference inside).
    """

    def __init__(self, times: np.ndarray, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        times = np.asarray(times, dtype=float).ravel()
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[0] != times.shape[0] or q.shape[0] < 1:
            raise PlanningError(f"q must have shape (k, n) with k = len(times) = {times.shape[0]}, got {q.shape}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(q))):
            raise PlanningError("times and q must be finite")
        if times.shape[0] > 1 and np.any(np.diff(times) <= 0):
            bad = int(np.argmin(np.diff(times)))
            raise PlanningError(f"times must be strictly increasing; times[{bad}:{bad + 2}] = {times[bad : bad + 2]}")
        if qd is None:
            qd = self._finite_difference(times, q)
        else:
            qd = np.asarray(qd, dtype=float)
            if qd.shape != q.shape:
                raise PlanningError(f"qd must have the shape of q {q.shape}, got {qd.shape}")
            if not np.all(np.isfinite(qd)):
                raise PlanningError("qd must be finite")
        self.t0 = float(times[0])
        self.times = times - self.t0
        self.q = q.copy()
        self.qd = qd.copy()
        self.duration = float(self.times[-1])
        self.n = int(q.shape[1])

    @staticmethod
    def _finite_difference(times: np.ndarray, q: np.ndarray) -> np.ndarray:
        k = q.shape[0]
        if k == 1:
            return np.zeros_like(q)
        return np.gradient(q, times, axis=0, edge_order=1)

    def _sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.q.shape[0] == 1:
            z = np.zeros((t.shape[0], self.n))
            return np.repeat(self.q, t.shape[0], axis=0), z, z.copy()
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.shape[0] - 2)
        h = (self.times[i + 1] - self.times[i])[:, None]
        s = ((t - self.times[i])[:, None]) / h
        p0, p1 = self.q[i], self.q[i + 1]
        m0, m1 = self.qd[i] * h, self.qd[i + 1] * h
        s2, s3 = s * s, s * s * s
        h00 = 2 * s3 - 3 * s2 + 1
        h10 = s3 - 2 * s2 + s
        h01 = -2 * s3 + 3 * s2
        h11 = s3 - s2
        q = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
        d00 = 6 * s2 - 6 * s
        d10 = 3 * s2 - 4 * s + 1
        d01 = -6 * s2 + 6 * s
        d11 = 3 * s2 - 2 * s
        qd = (d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1) / h
        e00 = 12 * s - 6
        e10 = 6 * s - 4
        e01 = -12 * s + 6
        e11 = 6 * s - 2
        qdd = (e00 * p0 + e10 * m0 + e01 * p1 + e11 * m1) / (h * h)
        return q, qd, qdd

    @classmethod
    def hold(cls, q: np.ndarray, duration: float) -> SampledTrajectory:
        """Stay at ``q`` (n,) for ``duration`` seconds (at rest)."""
        q = np.asarray(q, dtype=float).ravel()
        if duration <= 0:
            return cls(np.zeros(1), q[None, :], np.zeros((1, q.shape[0])))
        return cls(np.array([0.0, duration]), np.vstack([q, q]), np.zeros((2, q.shape[0])))


class ConcatenatedTrajectory(Trajectory):
    """Parts played one after another (part i+1 starts when part i ends).

    Args:
        parts: trajectories with the same number of joints; at least one. Positions are not forced
            to be continuous: a jump between parts is logged as a warning (> 1e-6 rad).
    """

    def __init__(self, parts: Sequence[Trajectory]) -> None:
        parts = list(parts)
        if not parts:
            raise PlanningError("ConcatenatedTrajectory needs at least one part")
        ns = {p.n for p in parts}
        if len(ns) != 1:
            raise PlanningError(f"all parts must have the same number of joints, got {sorted(ns)}")
        self.parts = parts
        self.n = parts[0].n
        self.offsets = np.concatenate([[0.0], np.cumsum([p.duration for p in parts])])
        self.duration = float(self.offsets[-1])
        for a, b in zip(parts[:-1], parts[1:], strict=True):
            jump = float(np.max(np.abs(a.end - b.start)))
            if jump > 1e-6:
                log.warning("concatenated trajectory jumps by %.3g rad between parts", jump)

    def _sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = np.empty((t.shape[0], self.n))
        qd = np.empty_like(q)
        qdd = np.empty_like(q)
        idx = np.clip(np.searchsorted(self.offsets, t, side="right") - 1, 0, len(self.parts) - 1)
        for j in np.unique(idx):
            m = idx == j
            a, b, c = self.parts[j].sample(t[m] - self.offsets[j])
            q[m], qd[m], qdd[m] = a, b, c
        return q, qd, qdd


class ToppraTrajectory(Trajectory):
    """The spline that TOPP-RA's ``compute_trajectory`` returns (anything with ``duration``, ``eval``,
    ``evald``, ``evaldd`` over ``[0, duration]``), optionally slowed down uniformly.

    Args:
        spline: TOPP-RA's output.
        time_scale: k >= 1 (or any positive value) stretches time: the trajectory lasts k x the spline's
            duration and q(t) = spline(t / k), so velocities are divided by k and accelerations by k^2 exactly.
    """

    def __init__(self, spline: Any, time_scale: float = 1.0) -> None:
        if not (np.isfinite(time_scale) and time_scale > 0):
            raise PlanningError(f"time_scale must be positive and finite, got {time_scale}")
        self.spline = spline
        self.time_scale = float(time_scale)
        self.duration = float(spline.duration) * self.time_scale
        self.n = int(np.atleast_2d(spline.eval(np.array([0.0]))).shape[1])

    def _sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = self.time_scale
        q, qd, qdd = self._sample_spline(np.minimum(t / k, float(self.spline.duration)))
        if k != 1.0:
            qd = qd / k
            qdd = qdd / (k * k)
        return q, qd, qdd

    def _sample_spline(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        sp = self.spline
        if all(hasattr(sp, a) for a in ("_ts", "_us", "_ss", "_velocities", "_path")) and sp._us is not None:
            # ParametrizeConstAccel: evaluate s(t), sd(t), sdd(t) once, vectorised (toppra loops in Python)
            ts, us = sp._ts, sp._us
            i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, us.shape[0] - 1)
            dt = t - ts[i]
            u = us[i]
            v = sp._velocities[i] + dt * u
            s = sp._ss[i] + dt * sp._velocities[i] + 0.5 * dt * dt * u
            path = sp._path
            d1 = np.asarray(path(s, 1)).reshape(t.shape[0], self.n)
            q = np.asarray(path(s)).reshape(t.shape[0], self.n)
            qd = d1 * v[:, None]
            qdd = np.asarray(path(s, 2)).reshape(t.shape[0], self.n) * (v * v)[:, None] + d1 * u[:, None]
            return q, qd, qdd
        q = np.atleast_2d(sp.eval(t)).reshape(t.shape[0], self.n)
        qd = np.atleast_2d(sp.evald(t)).reshape(t.shape[0], self.n)
        qdd = np.atleast_2d(sp.evaldd(t)).reshape(t.shape[0], self.n)
        return q, qd, qdd


class RuckigTrajectory(Trajectory):
    """A calculated ``ruckig.Trajectory`` (state-to-state, jerk-limited)."""

    def __init__(self, trajectory: Any, n: int) -> None:
        self.trajectory = trajectory
        self.duration = float(trajectory.duration)
        self.n = int(n)

    def _sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = np.empty((t.shape[0], self.n))
        qd = np.empty_like(q)
        qdd = np.empty_like(q)
        for i, ti in enumerate(t):
            p, v, a = self.trajectory.at_time(float(ti))
            q[i], qd[i], qdd[i] = p, v, a
        return q, qd, qdd


class PiecewiseAccelerationTrajectory(Trajectory):
    """Constant acceleration on each interval between knots: positions quadratic, velocities linear.

    Args:
        times: knot times (s), shape (k,), strictly increasing, k >= 2.
        q: knot positions (rad), shape (k, n).
        qd: knot velocities (rad/s), shape (k, n).
        qdd: the acceleration of each interval (rad/s^2), shape (k - 1, n). The knots must agree with it
            (``q[i+1] = q[i] + h qd[i] + h^2 qdd[i] / 2`` and ``qd[i+1] = qd[i] + h qdd[i]``) to ``tol``.
        tol: agreement tolerance (rad, rad/s).
    """

    def __init__(self, times: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tol: float = 1e-6) -> None:
        times = np.asarray(times, dtype=float).ravel()
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        k = times.shape[0]
        if k < 2 or q.shape[0] != k or q.ndim != 2 or qd.shape != q.shape or qdd.shape != (k - 1, q.shape[1]):
            raise PlanningError(
                f"need times (k >= 2,), q and qd (k, n), qdd (k - 1, n); got {times.shape}, {q.shape}, "
                f"{qd.shape}, {qdd.shape}"
            )
        if not all(np.all(np.isfinite(x)) for x in (times, q, qd, qdd)):
            raise PlanningError("times, q, qd and qdd must be finite")
        h = np.diff(times)
        if np.any(h <= 0):
            raise PlanningError(f"times must be strictly increasing; smallest step {h.min()}")
        hh = h[:, None]
        gap_q = np.abs(q[:-1] + hh * qd[:-1] + 0.5 * hh * hh * qdd - q[1:]).max()
        gap_v = np.abs(qd[:-1] + hh * qdd - qd[1:]).max()
        if max(gap_q, gap_v) > tol:
            raise PlanningError(f"knots disagree with the accelerations by {gap_q:.3g} rad, {gap_v:.3g} rad/s")
        self.times = times - times[0]
        self.q, self.qd, self.qdd = q.copy(), qd.copy(), qdd.copy()
        self.duration = float(self.times[-1])
        self.n = int(q.shape[1])

    def _sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.shape[0] - 2)
        dt = (t - self.times[i])[:, None]
        a = self.qdd[i]
        return self.q[i] + dt * self.qd[i] + 0.5 * dt * dt * a, self.qd[i] + dt * a, a.copy()
