"""Straight tool-space lines: on the line, continuous, and failing through the shoulder singularity."""

from __future__ import annotations

import numpy as np
import pytest

import megapick
from planning.cartesian import CartesianStatus, interpolate_poses, straight_line
from planning.errors import PlanningError
from planning.ik import IKSolver, pose_error
from planning.robot import RobotModel


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(megapick.ROBOT_URDF, megapick.ROBOT_SRDF, tool_frame=megapick.TCP_FRAME)


@pytest.fixture(scope="module")
def ik(robot) -> IKSolver:
    return IKSolver(robot)


def _pose(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return T


def _distance_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    s = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + s * d)))


@pytest.mark.parametrize(
    "start, goal",
    [
        ((0.6, 0.55, 1.10, 0.0), (0.6, 0.55, 0.92, 0.0)),  # a descent onto a block
        ((0.7, 0.45, 1.00, 0.2), (0.75, 0.62, 1.15, 0.9)),  # a diagonal move with a turn of the tool
    ],
)
def test_line_is_followed_continuously(robot, ik, start, goal):
    T0, T1 = _pose(*start), _pose(*goal)
    q0 = ik.solve(T0, q_current=robot.home).q
    res = straight_line(robot, ik, q0, T1, step=0.005, max_joint_step=0.1)
    assert res.ok, res.reason
    assert res.path.shape[1] == robot.n and res.path.shape[0] >= int(np.linalg.norm(T1[:3, 3] - T0[:3, 3]) / 0.005)
    np.testing.assert_allclose(res.path[0], q0)
    for q, T_want in zip(res.path, res.poses, strict=True):
        T = robot.fk(q)
        assert _distance_to_segment(T[:3, 3], T0[:3, 3], T1[:3, 3]) < 1e-3
        ep, er = pose_error(T, T_want)
        assert ep < 1e-4 and er < 1e-3  # on the slerped orientation too
    steps = np.abs(np.diff(res.path, axis=0)).max(axis=1)
    assert steps.max() <= 0.1 and res.max_joint_step == pytest.approx(steps.max())
    ep, er = pose_error(robot.fk(res.path[-1]), T1)
    assert ep < 1e-4 and er < 1e-3
    sig = [robot.sigma_min(q) for q in res.path]
    assert min(sig) >= 0.02 and res.min_sigma == pytest.approx(min(sig))


def test_line_through_the_base_axis_fails_with_a_reason(robot, ik):
    # tool pointing down, passing right under the base (x 0.5, y 0.35): the wrist crosses the
    # shoulder singularity, where the pan joint would have to turn by half a turn
    T0, T1 = _pose(0.25, 0.35, 1.1), _pose(0.75, 0.35, 1.1)
    q0 = ik.solve(T0, q_current=robot.home).q
    res = straight_line(robot, ik, q0, T1)
    assert not res.ok
    assert res.status in (CartesianStatus.DISCONTINUITY, CartesianStatus.SINGULAR, CartesianStatus.IK_FAILED)
    assert "waypoint" in res.reason and len(res.reason) > 20
    assert len(res.path) < len(res.poses)  # it stopped before the end
    if len(res.path) > 1:
        assert np.abs(np.diff(res.path, axis=0)).max() <= 0.1  # what it returns is still continuous


def test_a_tight_sigma_margin_turns_the_line_down(robot, ik):
    T0, T1 = _pose(0.6, 0.55, 1.10), _pose(0.6, 0.55, 0.92)
    q0 = ik.solve(T0, q_current=robot.home).q
    res = straight_line(robot, ik, q0, T1, sigma_min_margin=10.0)
    assert res.status is CartesianStatus.SINGULAR and "sigma_min" in res.reason


def test_interpolation_and_misuse(robot, ik):
    poses = interpolate_poses(_pose(0.5, 0.5, 1.0, 0.0), _pose(0.6, 0.5, 1.0, 1.0), step=0.01, rot_step=0.02)
    assert len(poses) == 51  # 1 rad at 0.02 rad per step beats 0.1 m at 0.01 m
    assert np.allclose(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1), 0.1 / 50)
    with pytest.raises(PlanningError, match="step"):
        straight_line(robot, ik, robot.home, _pose(0.6, 0.5, 1.0), step=0.0)
    with pytest.raises(PlanningError, match="q_start"):
        straight_line(robot, ik, np.zeros(3), _pose(0.6, 0.5, 1.0))
