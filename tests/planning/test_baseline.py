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


def test_transfer_goes_up_and_through_both_side_checkpoints(robot, planner):
    q_block = planner.move_linear(robot.home, _down(0.3, 0.45, 1.1)).q_end
    T_goal = _down(0.79, 0.774, 1.1)
    res = planner.transfer(q_block, T_goal)
    assert res.ok, res.reason
    # start on the left (x 0.3), goal on the right (x 0.79): through the left, then the right checkpoint
    assert [s[0] for s in res.segments] == ["up", "to checkpoint", "to other checkpoint", "to goal"]
    _, P = _tool_path(robot, res)
    left, right = (np.array(c) for c in planner.config.checkpoints)
    assert np.linalg.norm(planner.checkpoint_for(T_goal) - right) == 0.0
    k_left = int(np.argmin(np.linalg.norm(P - left, axis=1)))
    k_right = int(np.argmin(np.linalg.norm(P - right, axis=1)))
    assert np.linalg.norm(P[k_left] - left) < 1e-3 and np.linalg.norm(P[k_right] - right) < 1e-3
    assert k_left < k_right
    # first up: the first segment rises vertically to the checkpoint height
    t_up = res.segments[0][2]
    k_up = int(round(t_up * 1000))
    assert np.abs(P[:k_up, :2] - P[0, :2]).max() < 1e-3 and P[k_up, 2] == pytest.approx(left[2], abs=1e-3)
    assert np.linalg.norm(P[-1] - T_goal[:3, 3]) < 1e-3
    # same side: one checkpoint only
    res2 = planner.transfer(res.q_end, _down(0.9, 0.45, 1.1))
    assert res2.ok and [s[0] for s in res2.segments] == ["up", "to checkpoint", "to goal"]


@pytest.fixture(scope="module")
def static_checker(robot):
    from megapick.model import workcell
    from planning.collision import CollisionChecker, CollisionWorld

    w = CollisionWorld()
    for b in workcell.STATIC_BOXES:
        T = np.eye(4)
        T[:3, 3] = b.center
        w.add_box(b.name, tuple(b.size), T)
    return CollisionChecker(robot, w)


def _clearance(checker, res) -> float:
    _, Q, _, _ = res.trajectory.sample_uniform(50.0)
    return min(checker.min_distance(q) for q in Q)


def _nearest_wrist_pose(robot, planner, ik, q, p, yaw) -> np.ndarray:
    """Of the tool poses at p with yaw and yaw + pi (a block of symmetry pi), the one nearest the wrist's angle."""
    best = None
    for y in (yaw, yaw + np.pi):
        T = _down(*p, yaw=y)
        r = ik.solve(T, q_current=q)
        assert r.ok, r.reason
        d = abs(planner.wrist_after(q, T) - q[-1])
        if best is None or d < best[0]:
            best = (d, T)
    return best[1]


@pytest.mark.parametrize("turn", [-np.pi / 2, 0.0, np.pi / 4, np.pi / 2])
def test_checkpoint_lines_keep_the_arm_off_the_wall(robot, planner, static_checker, turn):
    """Home -> right checkpoint -> left checkpoint -> right again, the tool yaw `turn` off home's (within a pi
    symmetry, nearest the wrist's angle, as the pipeline chooses it): within the joint limits and at least
    1 cm from the static cell; the seed's first choice (y 0.55, z 1.2) brings the arm into the wall."""
    from planning.ik import IKSolver

    ik = IKSolver(robot)
    psi0 = np.arctan2(robot.fk(robot.home)[1, 1], robot.fk(robot.home)[0, 1]) + np.pi / 2
    left, right = (np.array(c) for c in planner.config.checkpoints)
    q = robot.home
    for p in (right, left, right):
        res = planner.move_linear(q, _nearest_wrist_pose(robot, planner, ik, q, p, psi0 + turn))
        assert res.ok, res.reason
        assert _clearance(static_checker, res) > 0.01
        q = res.q_end
    old = planner.with_config(checkpoints=((0.3, 0.55, 1.2), (0.7, 0.55, 1.2)))
    # home to the seed's first left checkpoint, turning the tool by 1.8 rad on the way: forearm into the wall
    res = old.move_linear(robot.home, _down(0.3, 0.55, 1.2, yaw=psi0 + 1.8))
    assert _clearance(static_checker, res) < 0.0


def test_checkpoint_to_blocks_is_collision_free(robot, planner, static_checker):
    """From the checkpoint on the block's side to above blocks over the spawn region (corners and middle of
    each side, 0.25 m or more from the base axis), and down to the grasp height: no contact with the cell."""
    from planning.ik import IKSolver

    ik = IKSolver(robot)
    right, left = planner.config.checkpoints[1], planner.config.checkpoints[0]
    q_right = planner.move_linear(robot.home, _nearest_wrist_pose(robot, planner, ik, robot.home, right, 0.3)).q_end
    q_left = planner.move_linear(q_right, _nearest_wrist_pose(robot, planner, ik, q_right, left, 0.3)).q_end
    for x, y in [(0.05, 0.25), (0.05, 0.75), (0.2, 0.5), (0.2, 0.75), (0.95, 0.25), (0.8, 0.25), (0.95, 0.45)]:
        q = q_left if x < 0.5 else q_right
        T_above = _nearest_wrist_pose(robot, planner, ik, q, (x, y, 1.065), 0.3)
        above_res = planner.move_linear(q, T_above)
        assert above_res.ok, (x, y, above_res.reason)
        T_grasp = T_above.copy()
        T_grasp[2, 3] = 0.885
        down_res = planner.move_linear(above_res.q_end, T_grasp, speed=0.1)
        assert down_res.ok, (x, y, down_res.reason)
        for r in (above_res, down_res):
            assert _clearance(static_checker, r) > 0.0, (x, y)


def test_wrist_prediction_and_limits(robot, planner):
    """wrist_after predicts where wrist_3 ends (within 0.02 rad); a yaw that would push it past +2 pi is seen."""
    over = 0
    for goal, yaw in [((0.8, 0.7, 1.1), 0.0), ((0.2, 0.4, 1.1), 1.0), ((0.9, 0.3, 1.1), -2.0), ((0.2, 0.6, 1.1), 0.0)]:
        T = _down(*goal, yaw=yaw)
        pred = planner.wrist_after(robot.home, T)
        path = planner.coarse_transfer(robot.home, T)
        res = planner.transfer(robot.home, T)
        if path[:, -1].max() > robot.upper[-1]:  # this yaw's shortest turn leaves the limit: the motion fails there
            over += 1
            assert res.status is BaselineStatus.JOINT_LIMITS and "wrist_3_joint" in res.reason
        else:
            assert res.ok, res.reason
            assert abs(res.q_end[-1] - pred) < 0.02, (goal, yaw, res.q_end[-1], pred)
            assert np.abs(res.q_end - path[-1]).max() < 0.02
    assert over >= 1  # the yaws above include ones the seed's unchosen yaw would fail on
    # the same goal with the yaw flipped by pi (same block, other gripper flip) keeps the wrist inside
    T = _down(0.2, 0.6, 1.1, yaw=np.pi)
    assert planner.coarse_transfer(robot.home, T)[:, -1].max() < robot.upper[-1] - 0.3
    assert planner.transfer(robot.home, T).ok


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
