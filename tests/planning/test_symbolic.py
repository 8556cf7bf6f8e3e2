"""CasADi forward kinematics and Jacobians against pinocchio, on both UR5 models."""

from __future__ import annotations

import numpy as np
import pytest

import megapick
from planning.errors import PlanningError
from planning.robot import RobotModel
from planning.symbolic import SymbolicKinematics

TOL = 1e-9


@pytest.fixture(scope="module")
def project_robot() -> RobotModel:
    return RobotModel(megapick.ROBOT_URDF, megapick.ROBOT_SRDF, tool_frame=megapick.TCP_FRAME)


@pytest.fixture(scope="module")
def mbm_robot(mbm_suite) -> RobotModel:
    return RobotModel(
        mbm_suite / "ur5.urdf",
        mbm_suite / "ur5.srdf",
        arm_group="manipulator",
        package_dirs=[mbm_suite],
        load_geometry=False,
    )


def _check_all_frames(robot: RobotModel, n_configs: int, seed: int) -> None:
    kin = SymbolicKinematics(robot)
    rng = np.random.default_rng(seed)
    frames = [f.name for f in robot.model.frames]
    worst_fk = worst_jac = 0.0
    for _ in range(n_configs):
        q = robot.random_configuration(rng)
        for name in frames:
            worst_fk = max(worst_fk, np.abs(np.asarray(kin.fk(name)(q)) - robot.fk(q, name)).max())
        for name in (robot.tool_frame, frames[len(frames) // 2]):
            worst_jac = max(worst_jac, np.abs(np.asarray(kin.jacobian(name)(q)) - robot.jacobian(q, name)).max())
    assert worst_fk < TOL, f"FK differs from pinocchio by {worst_fk}"
    assert worst_jac < TOL, f"Jacobian differs from pinocchio by {worst_jac}"


def test_project_ur5_matches_pinocchio(project_robot):
    _check_all_frames(project_robot, 30, seed=1)


def test_mbm_ur5_matches_pinocchio(mbm_robot):
    # this model mixes RZ and RY joints and has a non-trivial base offset
    kinds = {mbm_robot.model.joints[i].shortname() for i in range(1, mbm_robot.model.njoints)}
    assert {"JointModelRZ", "JointModelRY"} <= kinds
    _check_all_frames(mbm_robot, 30, seed=2)


def test_symbolic_expressions_are_consistent(project_robot):
    kin = SymbolicKinematics(project_robot)
    R, p = kin.pose("tcp")
    assert R.shape == (3, 3) and p.shape == (3, 1)
    assert kin.position("tcp").shape == (3, 1) and kin.rotation("tcp").shape == (3, 3)
    assert kin.revolute_mask.tolist() == [True] * 6
    # the same Function object is returned for the same frame (cached), under a name that is not "jac"
    assert kin.jacobian("tcp") is kin.jacobian("tcp")
    assert kin.jacobian("tcp").name() != "jac"


def test_unknown_frame_raises(project_robot):
    kin = SymbolicKinematics(project_robot)
    with pytest.raises(PlanningError, match="no_such_frame"):
        kin.fk("no_such_frame")
    with pytest.raises(PlanningError, match="out of range"):
        kin.fk(10_000)
