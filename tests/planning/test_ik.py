"""IK on the CasADi kinematics: round trips, free yaw, branches, singular and unreachable targets, closed-form seeds."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pytest

import megapick
from planning.errors import PlanningError
from planning.ik import IKConfig, IKSolver, IKStatus, pose_error, wrapped_distance
from planning.ik_closed_form import ClosedFormIK, ur_type_mismatch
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


# --- closed-form seeds (UR-type arms) -------------------------------------------------------------------

EXACT = 1e-9  # m and rad: the closed form is exact to round-off on a UR-type arm
ROBOTS = importlib.metadata.distribution("example-robot-data").locate_file(
    "cmeel.prefix/share/example-robot-data/robots"
)


def _assert_closed_form_solves(robot: RobotModel, closed: ClosedFormIK, rng: np.random.Generator, poses: int) -> None:
    for _ in range(poses):
        q = robot.random_configuration(rng)
        T = robot.fk(q)
        Q = closed.solutions(T)
        assert 1 <= len(Q) <= 8
        assert np.all(np.abs(Q) <= np.pi)
        for s in Q:
            ep, er = pose_error(robot.fk(s), T)
            assert ep < EXACT and er < EXACT, (q, s, ep, er)
        # the configuration the pose came from is one of the solutions (modulo 2 pi)
        assert min(wrapped_distance(s, q, np.ones(6, dtype=bool)) for s in Q) < 1e-6


def test_closed_form_solves_fk_of_random_configurations(robot, ik):
    assert ik.closed_form is not None
    _assert_closed_form_solves(robot, ik.closed_form, np.random.default_rng(3), 50)


@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10"])
def test_closed_form_on_other_ur_descriptions(name):
    # other URDF conventions (base at the origin, other zero angles and link frames): found from the geometry
    arm = RobotModel(ROBOTS / "ur_description" / "urdf" / f"{name}_robot.urdf", tool_frame="tool0", load_geometry=False)
    closed = ClosedFormIK.detect(arm)
    assert closed is not None, ur_type_mismatch(arm, "tool0")
    _assert_closed_form_solves(arm, closed, np.random.default_rng(4), 20)


def test_closed_form_has_no_solution_out_of_reach(robot, ik):
    T = _down(0.5, 0.35, 1.0)
    T[:3, 3] += [2.0, 0.0, 0.0]
    assert ik.closed_form.solutions(T).shape == (0, 6)


def _tilted_ur5(tmp_path) -> RobotModel:
    """The project UR5 with the wrist 1 axis tilted by about 11 degrees: six revolute joints, not UR-type."""
    text = Path(megapick.ROBOT_URDF).read_text()
    start = text.index('<joint name="wrist_1_joint"')
    end = text.index("</joint>", start)
    joint = text[start:end]
    assert '<axis xyz="0 0 1"/>' in joint
    urdf = tmp_path / "tilted_ur5.urdf"
    urdf.write_text(text[:start] + joint.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0.2 1"/>') + text[end:])
    return RobotModel(urdf, megapick.ROBOT_SRDF, tool_frame=megapick.TCP_FRAME, load_geometry=False, acceleration=5.0)


def test_arm_of_another_type_gets_no_closed_form_and_still_solves(tmp_path):
    tilted = _tilted_ur5(tmp_path)
    assert tilted.n == 6
    assert "axis 4 ('wrist_1_joint') is not parallel" in ur_type_mismatch(tilted, megapick.TCP_FRAME)
    solver = IKSolver(tilted, IKConfig())
    assert solver.closed_form is None
    rng = np.random.default_rng(5)
    for _ in range(5):  # the general seeds alone
        T = tilted.fk(tilted.random_configuration(rng))
        res = solver.solve(T)
        assert res.q is not None, res.reason
        ep, er = pose_error(tilted.fk(res.q), T)
        assert ep < POS_TOL and er < ROT_TOL


def test_seven_joint_arm_gets_no_closed_form():
    panda = RobotModel(
        ROBOTS / "panda_description" / "urdf" / "panda.urdf",
        arm_joints=[f"panda_joint{i}" for i in range(1, 8)],
        load_geometry=False,
        acceleration=5.0,
    )
    assert ClosedFormIK.detect(panda) is None
    assert "7 coordinates" in ur_type_mismatch(panda, panda.tool_frame)


def test_closed_form_finds_every_branch_the_general_seeds_find(robot, ik):
    general = IKSolver(robot, IKConfig(closed_form=False))
    rng = np.random.default_rng(8)
    for _ in range(10):
        T = robot.fk(robot.random_configuration(rng))
        with_closed = ik.solve_all(T)
        without = general.solve_all(T)
        for r in with_closed:
            ep, er = pose_error(robot.fk(r.q), T)
            assert ep < POS_TOL and er < ROT_TOL
        for r in without:
            assert min(wrapped_distance(r.q, c.q, ik.revolute) for c in with_closed) <= ik.config.distinct
        if without[0].ok:
            assert with_closed[0].ok


def test_cold_solve_returns_the_nearest_branch_above_the_margin(robot, ik):
    T = _down(0.6, 0.55, 1.0, 0.3)
    one = ik.solve(T)
    assert one.ok, one.reason
    good = [r.q for r in ik.solve_all(T) if r.sigma_min >= ik.config.sigma_min_margin]
    assert np.linalg.norm(one.q - robot.home) == pytest.approx(min(np.linalg.norm(q - robot.home) for q in good))


def test_warm_start_comes_first(robot, ik):
    # a q_current next to a solution: the warm start is taken as it was without the closed form
    general = IKSolver(robot, IKConfig(closed_form=False))
    rng = np.random.default_rng(9)
    for _ in range(10):
        q = robot.random_configuration(rng)
        T = robot.fk(q)
        q_current = q + rng.normal(0.0, 0.02, 6)
        a, b = ik.solve(T, q_current=q_current), general.solve(T, q_current=q_current)
        if a.ok and a.seeds_tried == 1:
            assert b.ok and np.array_equal(a.q, b.q)
