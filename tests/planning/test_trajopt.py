"""Trajectory optimisation: covering spheres enclose their shapes, the smooth clearance bounds the checker's
from below, an optimised trajectory is within every limit at 1 kHz, collision-free when re-checked densely,
clear of the obstacles and the singularity by its margins and never worse than its warm start; a warm start
through a singularity is lifted out of it; bad input is refused."""

from __future__ import annotations

import numpy as np
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from planning.collision import CollisionChecker, CollisionWorld
from planning.collision.clearance import ClearanceModel, covering_spheres
from planning.collision.path_check import densify
from planning.collision.shapes import ShapeDescription
from planning.errors import PlanningError
from planning.registry import make_planner
from planning.robot import RobotModel
from planning.symbolic import SymbolicKinematics
from planning.timing import Limits, retime, violations
from planning.trajectory import PiecewiseAccelerationTrajectory
from planning.trajopt import TrajectoryOptimizer, TrajOptConfig, TrajOptStatus

Q_START = np.array([-0.9, -1.2, -1.8, -1.7, 1.57, 0.0])
Q_GOAL = np.array([0.9, -1.2, -1.8, -1.7, 1.57, 0.0])
LIMITS = Limits.uniform(6, 2.0, 4.0)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


@pytest.fixture(scope="module")
def kinematics(robot: RobotModel) -> SymbolicKinematics:
    return SymbolicKinematics(robot)


@pytest.fixture(scope="module")
def wall(robot: RobotModel) -> CollisionChecker:
    """A post where the tool passes halfway along the straight joint line, and a floor below the arm."""
    mid = (Q_START + Q_GOAL) / 2
    w = CollisionWorld()
    T = np.eye(4)
    T[:3, 3] = robot.fk(mid)[:3, 3]
    w.add_box("post", (0.12, 0.12, 0.25), T)
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, -0.9]
    w.add_box("floor", (3.0, 3.0, 0.05), T)
    ck = CollisionChecker(robot, w)
    assert not ck.check_path(np.vstack([Q_START, Q_GOAL])).ok, "set-up: the straight line must be blocked"
    return ck


@pytest.mark.parametrize(
    "shape",
    [
        ShapeDescription("box", (0.2, 0.05, 0.03), None, None),
        ShapeDescription("cylinder", (0.04, 0.3), None, None),
        ShapeDescription("capsule", (0.03, 0.1), None, None),
        ShapeDescription("sphere", (0.05,), None, None),
    ],
    ids=lambda s: s.kind,
)
def test_covering_spheres_enclose_their_shape(shape: ShapeDescription) -> None:
    rng = np.random.default_rng(0)
    c, r = covering_spheres(shape)
    if shape.kind == "box":
        pts = rng.uniform(-0.5, 0.5, (4000, 3)) * np.asarray(shape.size)
    elif shape.kind == "sphere":
        pts = rng.normal(size=(4000, 3))
        pts *= shape.size[0] * rng.uniform(0, 1, (4000, 1)) ** (1 / 3) / np.linalg.norm(pts, axis=1, keepdims=True)
    else:
        radius, length = shape.size
        a = rng.uniform(0, 2 * np.pi, 4000)
        rho = radius * np.sqrt(rng.uniform(0, 1, 4000))
        half = length / 2 + (radius if shape.kind == "capsule" else 0.0)
        z = rng.uniform(-half, half, 4000)
        pts = np.column_stack([rho * np.cos(a), rho * np.sin(a), z])
        if shape.kind == "capsule":  # keep the points inside the capsule (the rounded ends)
            over = np.maximum(np.abs(z) - length / 2, 0)
            pts = pts[rho**2 + over**2 <= radius**2]
    d = np.linalg.norm(pts[:, None, :] - c[None, :, :], axis=2) - r[None, :]
    assert np.all(d.min(axis=1) <= 1e-12), "every point of the shape lies in a covering sphere"
    assert r.max() <= 1.2 * max(shape.size[:2]) if shape.kind != "box" else r.max() <= min(shape.size), "not loose"


def test_the_smooth_clearance_bounds_the_checkers_distance_from_below(robot, kinematics) -> None:
    w = CollisionWorld()
    T = np.eye(4)
    T[:3, 3] = [0.5, 0.0, -0.3]
    w.add_box("table", (1.0, 1.2, 0.05), T)
    T[:3, 3] = [0.4, 0.3, 0.0]
    w.add_cylinder("post", 0.05, 0.4, T)
    T[:3, 3] = [0.3, -0.3, 0.1]
    w.add_sphere("ball", 0.06, T)
    ck = CollisionChecker(robot, w)
    ck.attach("held", [("box", (0.03, 0.06, 0.05), np.eye(4))])
    model = ClearanceModel(ck, kinematics)
    rng = np.random.default_rng(3)
    gaps = []
    for _ in range(150):
        q = robot.random_configuration(rng)
        true = ck.min_distance(q)
        if true <= 0:
            continue
        lower = float(model.distances(q).min())
        assert lower <= true + 1e-9, "the spheres never report more clearance than there is"
        gaps.append(true - lower)
    assert len(gaps) > 50 and np.median(gaps) < 0.03, f"the bound is useful: median slack {np.median(gaps):.4f} m"
    q = robot.random_configuration(rng)
    idx = np.arange(0, len(model), 7)
    sym = np.asarray(model.function(idx)(q)).ravel()
    assert np.allclose(sym, model.distances(q)[idx], atol=1e-9), "the CasADi distances are the numeric ones"


def test_a_piecewise_acceleration_trajectory_refuses_knots_that_disagree() -> None:
    t = np.array([0.0, 1.0])
    q = np.array([[0.0], [0.5]])
    qd = np.array([[0.0], [1.0]])
    traj = PiecewiseAccelerationTrajectory(t, q, qd, np.array([[1.0]]))
    assert np.allclose(traj.sample(0.5)[0], [0.125])
    with pytest.raises(PlanningError, match="disagree"):
        PiecewiseAccelerationTrajectory(t, q, qd, np.array([[2.0]]))


def _warm(robot: RobotModel, ck: CollisionChecker):
    padded = CollisionChecker(robot, ck.world, padding=0.02)  # planned with room, so that the timed spline is free
    res = make_planner("rrtconnect", robot, padded, time_limit=5.0, simplify_time=0.5, seed=1).plan(Q_START, Q_GOAL)
    assert res.ok, res.reason
    for step in (None, 0.05, 0.02):  # the spline through few waypoints can stray into the post: densify
        path = res.path if step is None else densify(res.path, step)[0]
        timed = retime(path, LIMITS)
        assert timed.ok, timed.reason
        if ck.check_path(timed.trajectory.sample_uniform(250.0)[1], resolution=0.01).ok:
            return timed.trajectory
    raise AssertionError("set-up: no collision-free warm start")


def _check_returned(res, warm, ck: CollisionChecker, cfg: TrajOptConfig) -> None:
    """The properties every returned trajectory has: the warm start, or a better one within every check."""
    assert res.ok, res.reason
    if not res.improved:
        assert res.trajectory is warm, "a trajectory that is not improved is the warm start itself"
        return
    traj = res.trajectory
    assert traj.duration < warm.duration or res.min_sigma >= cfg.sigma_margin - 1e-3
    v = violations(traj, LIMITS, 1000.0)
    assert max(v["velocity"], v["acceleration"]) <= cfg.limit_tolerance, v
    _, q, _, _ = traj.sample_uniform(1000.0)
    assert ck.check_path(q, resolution=0.002).ok, "free when re-checked densely"
    assert np.allclose(q[0], warm.start, atol=1e-6) and np.allclose(q[-1], warm.end, atol=1e-6)
    clear = min(ck.min_distance(x, world_only=True) for x in q[::10])
    warm_clear = min(ck.min_distance(x, world_only=True) for x in warm.sample_uniform(100.0)[1])
    assert clear >= min(cfg.clearance_margin, warm_clear) - 2e-3, (clear, warm_clear)


@pytest.mark.slow
def test_a_needless_detour_is_cut_short_within_limits_free_and_clear(robot, kinematics) -> None:
    w = CollisionWorld()
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, -0.9]
    w.add_box("floor", (3.0, 3.0, 0.05), T)
    ck = CollisionChecker(robot, w)
    via = (Q_START + Q_GOAL) / 2 + np.array([0.0, 0.5, -0.5, 0.4, 0.0, 0.6])
    warm = retime(np.vstack([Q_START, via, Q_GOAL]), LIMITS).trajectory
    cfg = TrajOptConfig()
    res = TrajectoryOptimizer(kinematics, LIMITS, cfg).optimize(warm, ck)
    assert res.status is TrajOptStatus.IMPROVED, res.reason
    assert res.duration <= 0.9 * warm.duration + 1e-9
    _check_returned(res, warm, ck, cfg)


@pytest.mark.slow
def test_around_a_post_the_result_is_never_worse_than_the_warm_start(robot, kinematics, wall) -> None:
    warm = _warm(robot, wall)
    cfg = TrajOptConfig(clearance_margin=0.01, durations=(0.9,), max_iterations=60)
    res = TrajectoryOptimizer(kinematics, LIMITS, cfg).optimize(warm, wall)
    _check_returned(res, warm, wall, cfg)


@pytest.mark.slow
def test_a_warm_start_through_a_singularity_is_lifted_out_of_it(robot, kinematics) -> None:
    # the wrist passes q5 = 0 (sigma_min = 0) on the way; both ends clear the margin
    a = np.array([-0.4, -1.4, 1.5, -1.6, 0.6, 0.0])
    b = np.array([0.4, -1.2, 1.3, -1.7, 0.6, 0.3])
    mid = (a + b) / 2
    mid[4] = 0.0
    ck = CollisionChecker(robot, CollisionWorld())
    path = np.vstack([a, mid, b])
    assert ck.check_path(path).ok
    warm = retime(path, LIMITS).trajectory
    opt = TrajectoryOptimizer(kinematics, LIMITS, TrajOptConfig(sigma_margin=0.02))
    sig_warm, _ = opt.measure(warm, ck)
    assert sig_warm < 0.005, "set-up: the warm start is singular"
    res = opt.optimize(warm, ck)
    assert res.status is TrajOptStatus.IMPROVED, res.reason
    _, q, _, _ = res.trajectory.sample_uniform(1000.0)
    assert min(robot.sigma_min(x) for x in q) >= 0.02 - 1e-3, "the executed motion keeps the margin"
    _check_returned(res, warm, ck, TrajOptConfig(sigma_margin=0.02))


def test_bad_input_is_refused_with_a_reason(robot, kinematics, wall) -> None:
    with pytest.raises(PlanningError, match="clearance_margin"):
        TrajOptConfig(clearance_margin=-0.01)
    with pytest.raises(PlanningError, match="max_slowdown"):
        TrajOptConfig(max_slowdown=0.5)
    with pytest.raises(PlanningError, match="joints"):
        TrajectoryOptimizer(kinematics, Limits.uniform(5, 1.0, 1.0))
    through = retime(np.vstack([Q_START, Q_GOAL]), LIMITS).trajectory  # straight through the post
    res = TrajectoryOptimizer(kinematics, LIMITS).optimize(through, wall)
    assert res.status is TrajOptStatus.INVALID_START and not res.ok
    assert "collides" in res.reason and "post" in res.reason
