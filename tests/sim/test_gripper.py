"""Physical grasping in the pybullet cell: close on a block, lift it 10 cm, hold it 2 s without slipping."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from megapick.errors import MegapickError
from megapick.model import workcell
from megapick.model.catalog import CATALOG
from megapick.sim.cell import Cell
from planning import RobotModel

TABLE_Z = workcell.TABLE_TOP_Z
# tcp 14 mm above the table: fingertips (10 mm below the tcp) 4 mm above it, pads over z 0.874..0.904
GRASP_Z = TABLE_Z + 0.014
BLOCK_XY = (0.65, 0.50)
# tool pointing down, fingers (tcp y) along world x, so they close across the block's X side
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


def dls_ik(robot: RobotModel, q0: np.ndarray, T: np.ndarray, iters: int = 200, damping: float = 1e-3) -> np.ndarray:
    """Damped least squares on the tcp pose (position + rotation log), from ``q0``."""
    q = np.array(q0, dtype=float)
    for _ in range(iters):
        Tq = robot.fk(q)
        err = np.concatenate([T[:3, 3] - Tq[:3, 3], pin.log3(T[:3, :3] @ Tq[:3, :3].T)])
        if np.linalg.norm(err) < 1e-10:
            break
        J = robot.jacobian(q)
        q = q + J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), err)
    return q


def pose(xyz, R=R_DOWN) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, xyz
    return T


def lift_path(robot: RobotModel, q_start: np.ndarray, height: float, duration: float, dt: float):
    """A straight vertical tcp line (min-jerk timing) as joint samples (k, 6) and velocities (k, 6)."""
    T0 = robot.fk(q_start)
    n = round(duration / dt)
    s = np.arange(1, n + 1) / n
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    qs, q = [], q_start
    for hk in h:
        T = T0.copy()
        T[2, 3] += height * hk
        q = dls_ik(robot, q, T, iters=20)
        qs.append(q)
    qs = np.array(qs)
    qd = np.gradient(qs, dt, axis=0)
    qd[-1] = 0.0
    return qs, qd


def relative(cell: Cell, block_id: str) -> np.ndarray:
    """Block position (3,) in the tcp frame."""
    T = cell.tcp_pose()
    pos, _ = cell.block_pose(block_id)
    return T[:3, :3].T @ (pos - T[:3, 3])


def grasp_and_lift(robot: RobotModel, cls_name: str, close: bool = True) -> dict[str, float]:
    """Block resting between the open fingers -> close (20 N) -> lift 10 cm in 1 s -> hold 2 s."""
    cell = Cell()
    try:
        dt = cell.time_step
        q_grasp = dls_ik(robot, np.asarray(workcell.HOME_Q), pose([*BLOCK_XY, GRASP_Z]))
        assert np.linalg.norm(robot.fk(q_grasp)[:3, 3] - [*BLOCK_XY, GRASP_Z]) < 1e-6
        cell.reset_arm(q_grasp)
        cell.gripper.reset(0.075)
        placement = SimpleNamespace(
            id="b", cls=cls_name, position=np.array([*BLOCK_XY, TABLE_Z]), rotation=np.eye(3), color=(0.9, 0.2, 0.2, 1)
        )
        cell.add_block(placement)
        cell.settle(240)
        z_start = cell.block_pose("b")[0][2]
        if close:
            cell.gripper.close(20.0)
            wait = cell.wait_gripper(1.5)
            assert wait.ok, wait.reason
        rel0 = relative(cell, "b")
        width = cell.gripper.width()
        qs, qd = lift_path(robot, q_grasp, 0.10, 1.0, dt)
        slip = 0.0
        err = 0.0
        for qk, qdk in zip(qs, qd, strict=True):
            cell.command_arm(qk, qdk)
            cell.step()
            err = max(err, float(np.abs(cell.arm_state()[0] - qk).max()))
            slip = max(slip, float(np.linalg.norm(relative(cell, "b") - rel0)))
        for _ in range(round(2.0 / dt)):
            cell.command_arm(qs[-1], np.zeros(6))
            cell.step()
            slip = max(slip, float(np.linalg.norm(relative(cell, "b") - rel0)))
        rise = cell.block_pose("b")[0][2] - z_start
        return {"width": width, "rise": rise, "slip": slip, "tracking": err}
    finally:
        cell.close()


@pytest.mark.parametrize(
    "cls_name, width",
    [("X1-Y2-Z2", CATALOG["X1-Y2-Z2"].size[0]), ("X2-Y2-Z2", CATALOG["X2-Y2-Z2"].size[0])],
    ids=["narrowest-31mm", "widest-63mm"],
)
def test_block_is_lifted_10cm_and_held_2s_without_slip(robot, cls_name, width):
    r = grasp_and_lift(robot, cls_name)
    assert r["width"] == pytest.approx(width, abs=0.002), f"fingers stopped at {r['width']:.4f} m on a {width} m block"
    assert r["rise"] == pytest.approx(0.10, abs=0.003)
    assert r["slip"] < 0.002, f"block slipped {r['slip'] * 1000:.2f} mm relative to the tcp"
    assert r["tracking"] < 0.01


def test_open_gripper_does_not_lift_the_block(robot):
    r = grasp_and_lift(robot, "X1-Y2-Z2", close=False)
    assert abs(r["rise"]) < 0.005
    assert r["slip"] > 0.09  # the tcp went up, the block stayed


def test_fingers_are_coupled_and_open_to_the_command():
    cell = Cell()
    try:
        cell.gripper.open(0.02)
        assert cell.wait_gripper(2.0).ok
        ql, qr = cell.gripper.finger_positions()
        assert cell.gripper.width() == pytest.approx(0.02, abs=5e-4)
        assert ql == pytest.approx(qr, abs=5e-4)
        cell.gripper.open(0.07)
        assert cell.wait_gripper(2.0).ok
        assert cell.gripper.width() == pytest.approx(0.07, abs=5e-4)
        assert not cell.gripper.is_moving()
    finally:
        cell.close()


def test_bad_gripper_commands_are_errors():
    cell = Cell()
    try:
        with pytest.raises(MegapickError, match="opening"):
            cell.gripper.open(0.2)
        with pytest.raises(MegapickError, match="force"):
            cell.gripper.close(-1.0)
    finally:
        cell.close()


def pad_normal_error(cell: Cell, block_id: str) -> float:
    """Worst angle (rad) between a pad contact's normal and the block's x axis (the pads press the +-x walls)."""
    body = cell.blocks[block_id].body
    _, R = cell.block_pose(block_id)
    worst = 0.0
    for j in cell.finger_joints:
        for cp in cell.contacts(cell.robot, body):
            if cp[3] == j:
                n = R.T @ np.asarray(cp[7])
                worst = max(worst, float(np.arccos(np.clip(abs(n[0]), 0.0, 1.0))))
    return worst


def turn_and_release(robot: RobotModel, cls_name: str, yaw: float, refresh: bool = True) -> dict[str, float]:
    """Grasp (20 N) -> lift 2 cm -> turn the tool by ``yaw`` about its axis -> lower -> open -> retreat 5 cm.

    Returns the worst pad-normal error before and after (``refresh``) ``Cell.refresh_pad_contacts`` (rad),
    the block's horizontal drag while opening and its height above the table after the retreat (m).
    """
    cell = Cell()
    try:
        dt = cell.time_step
        cls = CATALOG[cls_name]
        q_grasp = dls_ik(robot, np.asarray(workcell.HOME_Q), pose([*BLOCK_XY, GRASP_Z]))
        cell.reset_arm(q_grasp)
        cell.gripper.reset(cls.size[0] + 0.012)
        placement = SimpleNamespace(
            id="b", cls=cls_name, position=np.array([*BLOCK_XY, TABLE_Z]), rotation=np.eye(3), color=(0.9, 0.2, 0.2, 1)
        )
        cell.add_block(placement)
        cell.settle(240)
        cell.gripper.close(20.0)
        assert cell.wait_gripper(1.5).ok

        def follow(qs: np.ndarray, qd: np.ndarray) -> None:
            for qk, qdk in zip(qs, qd, strict=True):
                cell.command_arm(qk, qdk)
                cell.step()

        qs, qd = lift_path(robot, q_grasp, 0.02, 0.4, dt)
        follow(qs, qd)
        n = round(1.0 / dt)  # the last joint turns the tool about its axis (min-jerk, 1 s)
        s = np.arange(1, n + 1) / n
        h = 10 * s**3 - 15 * s**4 + 6 * s**5
        turn = np.tile(qs[-1], (n, 1))
        turn[:, 5] += yaw * h
        follow(turn, np.gradient(turn, dt, axis=0))
        down, down_d = lift_path(robot, turn[-1], -0.019, 0.4, dt)  # back to 1 mm above the table
        follow(down, down_d)
        out = {"normal_before": pad_normal_error(cell, "b")}
        if refresh:
            assert cell.refresh_pad_contacts() == [cell.blocks["b"].body]
        out["normal_after"] = pad_normal_error(cell, "b")
        xy0 = cell.block_pose("b")[0][:2].copy()
        cell.gripper.open(cls.size[0] + 0.012)
        for _ in range(round(0.3 / dt)):
            cell.command_arm(down[-1], np.zeros(6))
            cell.step()
        out["drag"] = float(np.linalg.norm(cell.block_pose("b")[0][:2] - xy0))
        up, up_d = lift_path(robot, down[-1], 0.05, 0.5, dt)
        follow(up, up_d)
        cell.settle(120)
        out["height"] = float(cell.block_pose("b")[0][2] - TABLE_Z)
        return out
    finally:
        cell.close()


@pytest.mark.parametrize("cls_name", ["X2-Y2-Z2-FILLET", "X1-Y2-Z2"])
def test_block_turned_in_the_hand_is_released_where_it_is(robot, cls_name):
    r = turn_and_release(robot, cls_name, 2.5)
    assert r["normal_after"] < np.radians(5), f"pad normals {np.degrees(r['normal_after']):.1f} deg off the wall"
    assert r["drag"] < 0.0005, f"opening dragged the block {r['drag'] * 1000:.2f} mm"
    assert abs(r["height"]) < 0.002, f"the block is {r['height'] * 1000:.1f} mm above the table after the retreat"


def test_without_the_refresh_turned_contacts_are_stale_and_drag_the_block(robot):
    """The case ``Cell.refresh_pad_contacts`` exists for: after a turn in the hand the cached pad normals are
    40-90 deg off, and opening drags the block on some turns. Whether one given turn drags is chaotic (a
    1e-17 change of the block's centre of mass moved the drag at 2.5 rad from 2.1 mm to none), so five turns are
    tried and two must drag."""
    runs = [turn_and_release(robot, "X1-Y2-Z2", yaw, refresh=False) for yaw in (2.3, 2.4, 2.5, 2.6, 2.7)]
    assert all(r["normal_before"] > np.radians(20) for r in runs)
    drags = [r["drag"] for r in runs]
    assert sum(d > 0.0005 for d in drags) >= 2, f"drags {np.round(np.array(drags) * 1000, 2)} mm"
