"""TOPP-RA retiming verified at 1 kHz, Ruckig point-to-point, limit verification."""

from __future__ import annotations

import numpy as np
import pytest

from planning.errors import PlanningError
from planning.timing import Limits, TimingStatus, deviation, point_to_point, retime, verify, violations
from planning.trajectory import SampledTrajectory

LIMITS = Limits(
    np.array([3.14, 3.14, 3.14, 6.28, 6.28, 6.28]), np.array([5.0, 5.0, 5.0, 8.0, 8.0, 8.0]), np.full(6, 50.0)
)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_retime_respects_limits_and_stays_on_the_path(seed: int) -> None:
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.uniform(-0.8, 0.8, (5, 6)), axis=0)
    res = retime(path, LIMITS, tolerance=0.01, deviation_tolerance=0.02)
    assert res.status is TimingStatus.OK, res.reason
    traj = res.trajectory
    v = violations(traj, LIMITS, rate=1000.0)
    assert v["velocity"] <= 0.01 and v["acceleration"] <= 0.01
    _, q, qd, _ = traj.sample_uniform(1000.0)
    assert deviation(q, path) <= 0.02
    assert res.max_deviation == pytest.approx(deviation(q, path), abs=2e-3)
    np.testing.assert_allclose(q[0], path[0], atol=1e-6)
    np.testing.assert_allclose(q[-1], path[-1], atol=1e-6)
    assert np.max(np.abs(qd[0])) < 1e-6 and np.max(np.abs(qd[-1])) < 1e-6  # starts and ends at rest


def test_verify_detects_a_too_fast_trajectory() -> None:
    traj = SampledTrajectory(np.array([0.0, 0.1]), np.array([np.zeros(6), np.ones(6)]), np.zeros((2, 6)))
    assert verify(traj, LIMITS) > 1.0  # 1 rad in 0.1 s is far beyond 3.14 rad/s
    slow = SampledTrajectory(np.array([0.0, 10.0]), np.array([np.zeros(6), 0.1 * np.ones(6)]), np.zeros((2, 6)))
    assert verify(slow, LIMITS) == 0.0


def test_ruckig_point_to_point_respects_limits() -> None:
    q0 = np.zeros(6)
    q1 = np.array([1.0, -0.5, 2.0, 0.3, -1.0, 3.0])
    res = point_to_point(q0, q1, LIMITS)
    assert res.ok, res.reason
    v = violations(res.trajectory, LIMITS)
    assert v["velocity"] <= 1e-3 and v["acceleration"] <= 1e-3 and v["jerk"] <= 0.05
    q, qd, _ = res.trajectory.sample(np.array([0.0, res.trajectory.duration]))
    np.testing.assert_allclose(q[0], q0, atol=1e-9)
    np.testing.assert_allclose(q[1], q1, atol=1e-6)
    assert np.max(np.abs(qd)) < 1e-6


def test_misuse_raises() -> None:
    with pytest.raises(PlanningError, match="velocity"):
        Limits(np.array([1.0, -1.0]), np.array([1.0, 1.0]))
    with pytest.raises(PlanningError, match="path"):
        retime(np.zeros((3, 5)), LIMITS)
    with pytest.raises(PlanningError, match="q1"):
        point_to_point(np.zeros(6), np.zeros(3), LIMITS)


def test_retime_with_checker_rejects_a_colliding_trajectory() -> None:
    from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
    from planning.collision import CollisionChecker, CollisionWorld
    from planning.robot import RobotModel

    robot = RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)
    q0 = np.array([-0.9, -1.2, -1.8, -1.7, 1.57, 0.0])
    q1 = np.array([0.9, -1.2, -1.8, -1.7, 1.57, 0.0])
    free = CollisionChecker(robot, CollisionWorld())
    assert retime(np.vstack([q0, q1]), LIMITS, checker=free).ok
    w = CollisionWorld()
    T = np.eye(4)
    T[:3, 3] = robot.fk((q0 + q1) / 2)[:3, 3]
    w.add_box("wall", (0.12, 0.12, 0.25), T)
    res = retime(np.vstack([q0, q1]), LIMITS, checker=CollisionChecker(robot, w))
    assert res.status is TimingStatus.FAILED and "wall" in res.reason
