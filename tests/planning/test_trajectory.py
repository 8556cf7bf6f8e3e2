"""Trajectory types: Hermite interpolation, concatenation, misuse."""

from __future__ import annotations

import numpy as np
import pytest

from planning.errors import PlanningError
from planning.trajectory import ConcatenatedTrajectory, SampledTrajectory


def test_hermite_hits_knots_and_velocities() -> None:
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(0.1, 0.5, 6))
    q = rng.normal(size=(6, 3))
    qd = rng.normal(size=(6, 3))
    traj = SampledTrajectory(times, q, qd)
    assert traj.duration == pytest.approx(times[-1] - times[0], abs=1e-12)
    qs, qds, _ = traj.sample(times - times[0])
    np.testing.assert_allclose(qs, q, atol=1e-12)
    np.testing.assert_allclose(qds, qd, atol=1e-9)


def test_hermite_derivatives_match_finite_differences() -> None:
    rng = np.random.default_rng(1)
    times = np.linspace(0, 2, 7)
    traj = SampledTrajectory(times, rng.normal(size=(7, 2)))
    t = np.linspace(0.01, 1.99, 200)
    h = 1e-6
    q1, qd, qdd = traj.sample(t)
    q2, qd2, _ = traj.sample(t + h)
    q0, qd0, _ = traj.sample(t - h)
    np.testing.assert_allclose((q2 - q0) / (2 * h), qd, atol=1e-5)
    # away from knots the second derivative is smooth
    inner = np.min(np.abs(t[:, None] - times[None, :]), axis=1) > 1e-3
    np.testing.assert_allclose(((qd2 - qd0) / (2 * h))[inner], qdd[inner], atol=1e-3)


def test_cubic_polynomial_reproduced_exactly() -> None:
    times = np.array([0.0, 0.7, 1.3, 2.0])
    f = lambda t: 1 + 2 * t - t**2 + 0.5 * t**3  # noqa: E731
    fd = lambda t: 2 - 2 * t + 1.5 * t**2  # noqa: E731
    traj = SampledTrajectory(times, f(times)[:, None], fd(times)[:, None])
    t = np.linspace(0, 2, 51)
    q, qd, qdd = traj.sample(t)
    np.testing.assert_allclose(q[:, 0], f(t), atol=1e-12)
    np.testing.assert_allclose(qdd[:, 0], -2 + 3 * t, atol=1e-9)


def test_sample_clips_and_uniform_rate() -> None:
    traj = SampledTrajectory(np.array([0.0, 1.0]), np.array([[0.0], [1.0]]), np.zeros((2, 1)))
    assert traj.sample(-1.0)[0][0] == pytest.approx(0.0)
    assert traj.sample(5.0)[0][0] == pytest.approx(1.0)
    t, q, qd, qdd = traj.sample_uniform(1000.0)
    assert t.shape == (1001,) and q.shape == (1001, 1)
    assert t[-1] == pytest.approx(1.0)


def test_concatenated_plays_parts_in_order() -> None:
    a = SampledTrajectory(np.array([0.0, 1.0]), np.array([[0.0], [1.0]]), np.zeros((2, 1)))
    b = SampledTrajectory(np.array([0.0, 2.0]), np.array([[1.0], [3.0]]), np.zeros((2, 1)))
    c = ConcatenatedTrajectory([a, SampledTrajectory.hold(np.array([1.0]), 0.5), b])
    assert c.duration == pytest.approx(3.5)
    q, _, _ = c.sample(np.array([0.5, 1.2, 1.5, 2.5, 3.5]))
    np.testing.assert_allclose(q[:, 0], [0.5, 1.0, 1.0, 2.0, 3.0], atol=1e-12)


def test_misuse_raises() -> None:
    with pytest.raises(PlanningError, match="strictly increasing"):
        SampledTrajectory(np.array([0.0, 0.0]), np.zeros((2, 1)))
    with pytest.raises(PlanningError, match="shape"):
        SampledTrajectory(np.array([0.0, 1.0]), np.zeros((3, 1)))
    with pytest.raises(PlanningError, match="same number of joints"):
        ConcatenatedTrajectory([SampledTrajectory.hold(np.zeros(1), 1), SampledTrajectory.hold(np.zeros(2), 1)])
    with pytest.raises(PlanningError):
        ConcatenatedTrajectory([])


def test_toppra_time_scale_is_exact() -> None:
    from planning.timing import Limits, retime
    from planning.trajectory import ToppraTrajectory

    path = np.cumsum(np.random.default_rng(2).uniform(-0.8, 0.8, (4, 3)), axis=0)
    res = retime(path, Limits(np.full(3, 2.0), np.full(3, 4.0)))
    assert res.ok, res.reason
    base = ToppraTrajectory(res.trajectory.spline)
    k = 1.37
    slow = ToppraTrajectory(res.trajectory.spline, time_scale=k)
    assert slow.duration == pytest.approx(k * base.duration, rel=1e-12)
    t = np.linspace(0.0, base.duration, 101)
    q0, qd0, qdd0 = base.sample(t)
    q1, qd1, qdd1 = slow.sample(k * t)
    np.testing.assert_allclose(q1, q0, atol=1e-12)
    np.testing.assert_allclose(qd1, qd0 / k, atol=1e-12)
    np.testing.assert_allclose(qdd1, qdd0 / k**2, atol=1e-12)
    np.testing.assert_allclose(slow.end, path[-1], atol=1e-6)
    with pytest.raises(PlanningError, match="time_scale"):
        ToppraTrajectory(res.trajectory.spline, time_scale=0.0)
