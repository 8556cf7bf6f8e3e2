"""The project's robot files load in pinocchio; the mount and the home pose match the reference."""

import numpy as np
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from planning import PlanningError, RobotModel


@pytest.fixture(scope="module")
def robot():
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


def test_arm_has_six_joints_and_ur5_velocity_limits(robot):
    assert robot.n == 6
    np.testing.assert_allclose(robot.velocity, 3.14)
    assert robot.upper[2] == pytest.approx(np.pi) and robot.upper[0] == pytest.approx(2 * np.pi)


def test_home_tool_points_down_near_reference(robot):
    T = robot.fk(robot.home)
    # reference: tool roughly down near (0.68, 0.55, 1.18) with the course's UR5e + gripper
    assert np.linalg.norm(T[:2, 3] - [0.68, 0.55]) < 0.05
    assert T[2, 2] < -0.95


def test_base_frame_is_mounted_upside_down(robot):
    T = robot.fk(np.zeros(6), "base_link")
    np.testing.assert_allclose(T[:3, 3], [0.5, 0.35, 1.75], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-9)


def test_bad_configuration_shape_is_an_error(robot):
    with pytest.raises(PlanningError, match="shape"):
        robot.fk(np.zeros(5))


def test_missing_urdf_is_an_error(tmp_path):
    with pytest.raises(PlanningError, match="not found"):
        RobotModel(tmp_path / "nope.urdf")
