"""IK on the CasADi kinematics: round trips, free yaw, branches, singular and unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest

import megapick
from planning.errors import PlanningError
from planning.ik import IKConfig, IKSolver, IKStatus, pose_error, wrapped_distance
from planning.robot import RobotModel

POS_TOL = 1e-4  # m
ROT_TOL = 1e-3  # rad


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(megapick.ROBOT_URDF, megapick.ROBOT_SRDF, tool_frame=megapick.TCP_FRAME)


@pytest.fixture(scope="module")
def ik(robot) -> IKSolver:
    return IKSolver(robot, IKConfig())


def _down(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """Tool pose at (x, y, z) with the tool z axis pointing down (-z world), rotated by yaw."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return T


def test_fk_of_ik_round_trip(robot, ik):
    rng = np.random.default_rng(7)
    for _ in range(20):
        T = robot.fk(robot.random_configuration(rng))
        res = ik.solve(T)
        assert res.q is not None, res.reason
        assert res.status in (IKStatus.CONVERGED, IKStatus.SINGULAR)
        assert robot.within_limits(res.q)
        ep, er = pose_error(robot.fk(res.q), T)
        assert ep < POS_TOL and er < ROT_TOL, (ep, er)
        assert res.pos_error == pytest.approx(ep, abs=1e-12)
        if res.status is IKStatus.CONVERGED:
            assert res.sigma_min >= ik.config.sigma_min_margin


def test_ipopt_backend_round_trip(robot):
    ik = IKSolver(robot, IKConfig(solver="ipopt"))
    T = _down(0.6, 0.5, 1.05, 0.4)
    res = ik.solve(T)
    assert res.ok, res.reason
    ep, er = pose_error(robot.fk(res.q), T)
    assert ep < POS_TOL and er < ROT_TOL


def test_free_yaw_keeps_tool_axis(robot, ik):
    for x, y, yaw in [(0.3, 0.45, 0.0), (0.7, 0.6, 1.0), (0.55, 0.7, -2.5)]:
        T = _down(x, y, 1.0, yaw)
        res = ik.solve(T, q_current=robot.home, free_yaw=True)
        assert res.ok, res.reason
        T_got = robot.fk(res.q)
        assert np.linalg.norm(T_got[:3, 3] - T[:3, 3]) < POS_TOL
        assert np.degrees(np.arccos(np.clip(T_got[:3, 2] @ T[:3, 2], -1, 1))) < np.degrees(ROT_TOL)
    # the yaw really is free: from home, the free-yaw solution keeps a yaw other than the target's
    # and moves the joints no more than the full-pose solution of the same target
    T = _down(0.7, 0.6, 1.0, 2.0)
    free = ik.solve(T, q_current=robot.home, free_yaw=True)
    full = ik.solve(T, q_current=robot.home)
    assert free.ok and full.ok
    assert np.degrees(np.arccos(np.clip(robot.fk(free.q)[:3, 0] @ T[:3, 0], -1, 1))) > 5.0
    assert np.linalg.norm(free.q - robot.home) <= np.linalg.norm(full.q - robot.home) + 1e-6


def test_unreachable_target(robot, ik):
    T = _down(0.5, 0.35, 1.0)
    T[:3, 3] += [2.0, 0.0, 0.0]  # 2 m away: far outside the 0.85 m reach
    res = ik.solve(T)
    assert res.status is IKStatus.UNREACHABLE
    assert not res.ok and res.q is None
    assert res.pos_error > 1.0
    assert "reached" in res.reason
    assert ik.solve_all(T)[0].status is IKStatus.UNREACHABLE


def test_branch_enumeration_and_choice(robot, ik):
    T = _down(0.6, 0.55, 1.0, 0.3)
    results = ik.solve_all(T, q_current=robot.home)
    assert len(results) >= 2
    qs = [r.q for r in results]
    for i in range(len(qs)):
        for j in range(i + 1, len(qs)):
            assert wrapped_distance(qs[i], qs[j], ik.revolute) > ik.config.distinct
    best = results[0]
    assert best.ok and best.sigma_min >= ik.config.sigma_min_margin
    # among the branches above the margin the chosen one is the closest to q_current
    good = [r for r in results if r.sigma_min >= ik.config.sigma_min_margin]
    dists = [np.linalg.norm(r.q - robot.home) for r in good]
    assert np.linalg.norm(best.q - robot.home) == pytest.approx(min(dists))
    for r in results:
        ep, er = pose_error(robot.fk(r.q), T)
        assert ep < POS_TOL and er < ROT_TOL
    # solve() picks a good solution too, and reports the branches it saw
    one = ik.solve(T, q_current=robot.home)
    assert one.ok and one.sigma_min >= ik.config.sigma_min_margin and len(one.branches) >= 1


def test_elbow_singular_target_is_flagged(robot, ik):
    q = robot.home.copy()
    q[2] = 0.0  # arm stretched: elbow singularity at the boundary of the workspace
    assert robot.sigma_min(q) < 1e-6
    res = ik.solve(robot.fk(q))
    # flagged: every solution found is near the singularity, and none is passed off as converged
    assert res.status is IKStatus.SINGULAR, res.reason
    assert not res.ok
    assert res.sigma_min < ik.config.sigma_min_margin
    assert res.q is not None  # the best (largest sigma_min) solution is still given


def test_limits_status(robot):
    narrow = RobotModel(megapick.ROBOT_URDF, megapick.ROBOT_SRDF, tool_frame=megapick.TCP_FRAME)
    narrow.lower = narrow.lower.copy()
    narrow.upper = narrow.upper.copy()
    narrow.lower[0], narrow.upper[0] = -0.3, 0.3  # shoulder pan allowed only +-0.3 rad
    ik = IKSolver(narrow, IKConfig(seeds=4))
    q = narrow.home.copy()
    q[0] = 2.0  # both shoulder branches (2.0 and 2.0 - pi) are outside the allowed range
    res = ik.solve(narrow.fk(q))
    assert res.status is IKStatus.LIMITS, res.reason
    assert "shoulder_pan_joint" in res.reason


def test_misuse_raises(robot, ik):
    with pytest.raises(PlanningError, match="4, 4"):
        ik.solve(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(PlanningError, match="rotation"):
        ik.solve(bad)
    with pytest.raises(PlanningError, match="q_current"):
        ik.solve(np.eye(4), q_current=np.zeros(5))
    with pytest.raises(PlanningError, match="solver"):
        IKConfig(solver="newton")
    with pytest.raises(PlanningError, match="tol_pos"):
        IKConfig(tol_pos=-1.0)
