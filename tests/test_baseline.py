"""seed-linear: straight tool lines by differential IK at 1 kHz, with the seed's checkpoints."""

from __future__ import annotations

import numpy as np
import pytest

import megapick
from planning.baseline import BaselineStatus, SeedLinearConfig, SeedLinearPlanner
from planning.errors import PlanningError
from planning.robot import RobotModel
from planning.trajectory import SampledTrajectory


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(megapick.ROBOT_URDF, megapick.ROBOT_SRDF, tool_frame=megapick.TCP_FRAME)


@pytest.fixture(scope="module")
def planner(robot) -> SeedLinearPlanner:
    return SeedLinearPlanner(robot)


def _down(x: float, y: float, z: float, yaw: float = np.pi / 2) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return T


def _tool_path(robot, res) -> tuple[np.ndarray, np.ndarray]:
    t, q, _, _ = res.trajectory.sample_uniform(1000.0)
    return t, np.array([robot.fk(x)[:3, 3] for x in q])


@pytest.mark.parametrize("speed, goal", [(0.3, (0.3, 0.45, 1.1)), (0.1, (0.68, 0.55, 1.0))])
def test_move_linear_speed_line_and_goal(robot, planner, speed, goal):
    q0 = robot.home
    p0 = robot.fk(q0)[:3, 3]
    T_goal = _down(*goal)
    res = planner.move_linear(q0, T_goal, speed=speed)
    assert res.ok, res.reason
    assert isinstance(res.trajectory, SampledTrajectory)
    assert np.allclose(np.diff(res.trajectory.times), 1e-3)  # 1 kHz knots
    t, P = _tool_path(robot, res)
    # on the line (within 1 mm), and at the goal (within 1 mm)
    d = P[-1] - p0
    u = (T_goal[:3, 3] - p0) / np.linalg.norm(T_goal[:3, 3] - p0)
    off = np.linalg.norm((P - p0) - ((P - p0) @ u)[:, None] * u, axis=1)
    assert off.max() < 1e-3
    assert np.linalg.norm(P[-1] - T_goal[:3, 3]) < 1e-3 and res.pos_error < 1e-3
    assert np.linalg.norm(d) > 0.1
    # the cruise (the middle half of the line) runs at the requested speed within 5 %
    v = np.linalg.norm(np.diff(P, axis=0), axis=1) * 1000.0
    along = (P - p0) @ u / np.linalg.norm(T_goal[:3, 3] - p0)
    cruise = (along[1:] > 0.25) & (along[1:] < 0.75)
    assert cruise.sum() > 100
    assert np.all(np.abs(v[cruise] - speed) < 0.05 * speed), (v[cruise].min(), v[cruise].max())
    # expected duration: length / speed plus the ramp (speed / accel), and a short settle
    L = float(np.linalg.norm(T_goal[:3, 3] - p0))
    assert res.duration == pytest.approx(L / speed + speed / planner.config.accel, abs=0.1)
    # the trajectory starts and ends at rest and stays within the velocity limits
    _, qd, _ = res.trajectory.sample(np.array([0.0, res.duration]))
    assert np.allclose(qd, 0.0)
    assert np.abs(res.trajectory.qd).max() <= robot.velocity.max() * (1 + 1e-9)


def test_transfer_goes_up_and_through_the_goal_side_checkpoint(robot, planner):
    q_block = planner.move_linear(robot.home, _down(0.3, 0.45, 1.1)).q_end
    T_goal = _down(0.79, 0.774, 1.1)
    res = planner.transfer(q_block, T_goal)
    assert res.ok, res.reason
    assert [s[0] for s in res.segments] == ["up", "to checkpoint", "to goal"]
    _, P = _tool_path(robot, res)
    cp = np.array(planner.config.checkpoints[1])  # goal x 0.79 > 0.5: the right checkpoint
    assert np.linalg.norm(planner.checkpoint_for(T_goal) - cp) == 0.0
    assert np.linalg.norm(P - cp, axis=1).min() < 1e-3
    assert np.linalg.norm(P - np.array(planner.config.checkpoints[0]), axis=1).min() > 0.05  # not the other one
    # first up: the first segment rises vertically to the checkpoint height
    t_up = res.segments[0][2]
    k_up = int(round(t_up * 1000))
    assert np.abs(P[:k_up, :2] - P[0, :2]).max() < 1e-3 and P[k_up, 2] == pytest.approx(cp[2], abs=1e-3)
    assert np.linalg.norm(P[-1] - T_goal[:3, 3]) < 1e-3


def test_pick_and_place_phases(robot, planner):
    seq = planner.pick_and_place(robot.home, _down(0.3, 0.45, 0.92), _down(0.79, 0.774, 0.92))
    assert [name for name, _ in seq] == ["approach", "descend", "lift", "transfer", "descend", "retreat"]
    assert all(r.ok for _, r in seq), [r.reason for _, r in seq]
    # the 0.18 m descents at 0.1 m/s take 1.8 s plus the ramp
    assert seq[1][1].duration == pytest.approx(0.18 / 0.1 + 0.1 / planner.config.accel, abs=0.1)


def test_unreachable_line_fails_with_a_reason(robot, planner):
    res = planner.move_linear(robot.home, _down(2.5, 0.45, 1.0), speed=0.3)
    assert not res.ok
    assert res.status in (BaselineStatus.TRACKING, BaselineStatus.SINGULAR, BaselineStatus.JOINT_LIMITS)
    assert "during 'line'" in res.reason or "settle" in res.reason
    assert res.pos_error > 0.5


def test_misuse_raises(robot, planner):
    with pytest.raises(PlanningError, match="speed"):
        planner.move_linear(robot.home, _down(0.3, 0.45, 1.1), speed=0.0)
    with pytest.raises(PlanningError, match="q_start"):
        planner.move_linear(np.zeros(2), _down(0.3, 0.45, 1.1))
    with pytest.raises(PlanningError, match="gains"):
        SeedLinearConfig(kp_pos=900.0)
    with pytest.raises(PlanningError, match="checkpoints"):
        SeedLinearConfig(checkpoints=((0.3, 0.5), (0.7, 0.5)))
