"""Grasp candidates, tcp heights, yaw symmetry and place poses (megapick.task.grasps)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG
from megapick.model.geometry import yaw_error
from megapick.model.workcell import TABLE_TOP_Z
from megapick.task.grasps import (
    FINGER_LENGTH,
    FINGERTIP_BELOW_TCP,
    MAX_OPENING,
    MIN_TABLE_CLEARANCE,
    PAD_HALF_WIDTH,
    PAD_LENGTH,
    GraspConfig,
    GraspPlanner,
    GraspStatus,
    grasp_candidates,
    grasp_offset,
    place_poses,
    tcp_height,
    yaw_symmetry,
)


@pytest.mark.parametrize("name", list(CATALOG))
def test_candidates_are_top_down_across_the_short_side(name: str) -> None:
    cls = CATALOG[name]
    yaw = 0.7
    pos = np.array([0.3, 0.5, TABLE_TOP_Z])
    cands = grasp_candidates(cls, pos, yaw)
    assert cands, name
    block_x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    for c in cands:
        R = c.T_tcp[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-12)  # tool z points down
        # the fingers (tcp y) close across the width they grip
        if c.name.startswith("x"):
            assert abs(R[:, 1] @ block_x) == pytest.approx(1.0, abs=1e-12)
            assert c.width == pytest.approx(cls.size[0], abs=1e-12)
        else:
            assert abs(R[:, 1] @ block_x) == pytest.approx(0.0, abs=1e-12)
            assert c.width == pytest.approx(cls.size[1], abs=1e-12)
        # opening = width + clearance, within the stroke, at least min_clearance wider than the block
        assert c.opening <= MAX_OPENING + 1e-12
        assert c.opening - c.width >= GraspConfig().min_clearance - 1e-12
        assert c.opening == pytest.approx(min(c.width + GraspConfig().clearance, MAX_OPENING), abs=1e-12)
        # the tcp is above the grasp centre: the block centre, shifted along the block's Y for X grasps
        dy = grasp_offset(cls) if c.name.startswith("x") else 0.0
        block_y = np.array([-math.sin(yaw), math.cos(yaw)])
        np.testing.assert_allclose(c.T_tcp[:2, 3], pos[:2] + dy * block_y, atol=1e-12)
    names = sorted(c.name for c in cands)
    square_plain = cls.nx == cls.ny and cls.shape == "plain"
    assert names == (["x0", "xpi", "y0", "ypi"] if square_plain else ["x0", "xpi"])


@pytest.mark.parametrize("name", list(CATALOG))
def test_tcp_height_keeps_fingertips_clear_and_pads_on_the_body(name: str) -> None:
    cls = CATALOG[name]
    h = tcp_height(cls, GraspConfig())
    tip = h - FINGERTIP_BELOW_TCP
    assert tip >= MIN_TABLE_CLEARANCE  # fingertips above the table by >= 3 mm
    if cls.body_height >= PAD_LENGTH + 0.005:  # Z2: the pads end below the body top (not on the studs)
        assert tip + PAD_LENGTH <= cls.body_height - 0.001
    # the gripper body (FINGER_LENGTH above the tips) stays above the block's studs
    assert tip + FINGER_LENGTH > cls.size[2]


def test_pads_grip_full_height_walls_of_shaped_blocks() -> None:
    from megapick.model import catalog as cat

    assert grasp_offset(CATALOG["X1-Y2-Z2"]) == 0.0
    assert grasp_offset(CATALOG["X1-Y2-Z2-TWINFILLET"]) == 0.0
    # the chamfer's slope reaches the top at y = 0, the long fillet's at FILLET_LONG_END_Y
    assert grasp_offset(CATALOG["X1-Y2-Z2-CHAMFER"]) - PAD_HALF_WIDTH >= 0.0
    assert grasp_offset(CATALOG["X1-Y3-Z2-FILLET"]) - PAD_HALF_WIDTH >= cat.FILLET_LONG_END_Y
    for name in ("X1-Y2-Z2-CHAMFER", "X1-Y3-Z2-FILLET"):
        cls = CATALOG[name]
        assert grasp_offset(cls) + PAD_HALF_WIDTH <= cls.size[1] / 2  # the pads stay on the block


def test_config_rejects_fingertips_too_low() -> None:
    with pytest.raises(MegapickError, match="fingertip_height"):
        GraspConfig(fingertip_height=0.001)


def test_yaw_symmetry_and_error() -> None:
    assert yaw_symmetry(CATALOG["X2-Y2-Z2"]) == pytest.approx(math.pi / 2)
    assert yaw_symmetry(CATALOG["X1-Y1-Z2"]) == pytest.approx(math.pi / 2)
    assert yaw_symmetry(CATALOG["X1-Y3-Z2"]) == pytest.approx(math.pi)
    assert yaw_symmetry(CATALOG["X1-Y3-Z2-FILLET"]) == pytest.approx(2 * math.pi)
    assert yaw_symmetry(CATALOG["X1-Y2-Z2-CHAMFER"]) == pytest.approx(2 * math.pi)
    assert yaw_error(math.pi + 0.01, 0.0, math.pi) == pytest.approx(0.01, abs=1e-12)
    assert yaw_error(math.pi + 0.01, 0.0, 2 * math.pi) == pytest.approx(math.pi - 0.01, abs=1e-12)
    assert yaw_error(-0.02, 0.0, math.pi / 2) == pytest.approx(0.02, abs=1e-12)


@pytest.mark.parametrize("name", ["X1-Y2-Z2", "X2-Y2-Z2", "X1-Y3-Z2-FILLET"])
def test_place_poses_put_the_block_at_the_target_yaw(name: str) -> None:
    cls = CATALOG[name]
    cfg = GraspConfig()
    cand = grasp_candidates(cls, np.array([0.3, 0.5, TABLE_TOP_Z]), 0.3, cfg)[0]
    target = np.array([0.8, 0.7, TABLE_TOP_Z])
    poses = place_poses(cls, cand, target, 0.25, cfg)
    assert len(poses) == round(2 * math.pi / yaw_symmetry(cls))
    for yaw, T in poses:
        T_block = T @ np.linalg.inv(cand.T_block_tcp)  # where the block ends up
        np.testing.assert_allclose(T_block[:3, 3], target + [0, 0, cfg.place_lift], atol=1e-12)
        got = math.atan2(T_block[1, 0], T_block[0, 0])
        assert yaw_error(got, 0.25, yaw_symmetry(cls)) < 1e-9
        assert got == pytest.approx(yaw, abs=1e-9)


@pytest.fixture(scope="module")
def planner() -> GraspPlanner:
    from megapick.task.motion import ArmModels
    from planning.ik import IKConfig, IKSolver

    models = ArmModels()
    return GraspPlanner(models.base, IKSolver(models.base, IKConfig(), frame="tcp"))


def test_choose_reaches_pick_and_place(planner: GraspPlanner) -> None:
    robot = planner.robot
    q0 = robot.home
    target = np.array([0.79, 0.774, TABLE_TOP_Z])
    choice = planner.choose("X1-Y2-Z2", np.array([0.3, 0.5, TABLE_TOP_Z]), 0.4, target, 0.0, q0)
    assert choice.ok, choice.reason
    T = robot.fk(choice.pick.q)
    np.testing.assert_allclose(T[:3, 3], choice.pick.candidate.T_tcp[:3, 3], atol=1e-3)
    assert T[:3, 2] @ np.array([0, 0, -1.0]) > 0.999
    Tp = robot.fk(choice.place.q)
    np.testing.assert_allclose(Tp[:3, 3], choice.place.T_tcp[:3, 3], atol=1e-3)
    assert choice.pick.sigma_min >= planner.config.sigma_min_margin
    # the pose above lies approach_height higher
    Tu = robot.fk(choice.pick.q_above)
    assert Tu[2, 3] - T[2, 3] == pytest.approx(planner.config.approach_height, abs=1e-3)


def test_choose_fails_for_unreachable_target_and_lying_block(planner: GraspPlanner) -> None:
    q0 = planner.robot.home
    far = np.array([2.5, 0.4, TABLE_TOP_Z])  # 2 m from the base: out of reach
    choice = planner.choose("X1-Y2-Z2", np.array([0.3, 0.5, TABLE_TOP_Z]), 0.0, far, 0.0, q0)
    assert not choice.ok
    assert choice.status is GraspStatus.NO_PLACE
    assert "unreachable" in choice.reason
    lying = planner.choose("X1-Y2-Z2", np.array([0.3, 0.5, TABLE_TOP_Z]), 0.0, far, 0.0, q0, resting="side_x_pos")
    assert lying.status is GraspStatus.NOT_UPRIGHT
    with pytest.raises(MegapickError, match="unknown block class"):
        planner.choose("X9-Y9", np.zeros(3), 0.0, far, 0.0, q0)
