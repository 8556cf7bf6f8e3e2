"""TOPP-RA retiming verified at 1 kHz, Ruckig point-to-point, limit verification."""

from __future__ import annotations

import numpy as np
import pytest

from planning.errors import PlanningError
from planning.timing import Limits, TimingStatus, deviation, point_to_point, retime, stop, verify, violations
from planning.trajectory import SampledTrajectory

LIMITS = Limits(
    np.array([3.14, 3.14, 3.14, 6.28, 6.28, 6.28]), np.array([5.0, 5.0, 5.0, 8.0, 8.0, 8.0]), np.full(6, 50.0)
)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_retime_respects_limits_and_stays_on_the_path(seed: int) -> None:
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.uniform(-0.8, 0.8, (5, 6)), axis=0)
    res = retime(path, LIMITS, tolerance=0.01, deviation_tolerance=0.02)
    assert res.status is TimingStatus.OK, res.reason
    traj = res.trajectory
    v = violations(traj, LIMITS, rate=1000.0)
    assert v["velocity"] <= 0.01 and v["acceleration"] <= 0.01
    _, q, qd, _ = traj.sample_uniform(1000.0)
    assert deviation(q, path) <= 0.02
    assert res.max_deviation == pytest.approx(deviation(q, path), abs=2e-3)
    np.testing.assert_allclose(q[0], path[0], atol=1e-6)
    np.testing.assert_allclose(q[-1], path[-1], atol=1e-6)
    assert np.max(np.abs(qd[0])) < 1e-6 and np.max(np.abs(qd[-1])) < 1e-6  # starts and ends at rest


def test_verify_detects_a_too_fast_trajectory() -> None:
    traj = SampledTrajectory(np.array([0.0, 0.1]), np.array([np.zeros(6), np.ones(6)]), np.zeros((2, 6)))
    assert verify(traj, LIMITS) > 1.0  # 1 rad in 0.1 s is far beyond 3.14 rad/s
    slow = SampledTrajectory(np.array([0.0, 10.0]), np.array([np.zeros(6), 0.1 * np.ones(6)]), np.zeros((2, 6)))
    assert verify(slow, LIMITS) == 0.0


def test_ruckig_point_to_point_respects_limits() -> None:
    q0 = np.zeros(6)
    q1 = np.array([1.0, -0.5, 2.0, 0.3, -1.0, 3.0])
    res = point_to_point(q0, q1, LIMITS)
    assert res.ok, res.reason
    v = violations(res.trajectory, LIMITS)
    assert v["velocity"] <= 1e-3 and v["acceleration"] <= 1e-3 and v["jerk"] <= 0.05
    q, qd, _ = res.trajectory.sample(np.array([0.0, res.trajectory.duration]))
    np.testing.assert_allclose(q[0], q0, atol=1e-9)
    np.testing.assert_allclose(q[1], q1, atol=1e-6)
    assert np.max(np.abs(qd)) < 1e-6


def test_misuse_raises() -> None:
    with pytest.raises(PlanningError, match="velocity"):
        Limits(np.array([1.0, -1.0]), np.array([1.0, 1.0]))
    with pytest.raises(PlanningError, match="path"):
        retime(np.zeros((3, 5)), LIMITS)
    with pytest.raises(PlanningError, match="q1"):
        point_to_point(np.zeros(6), np.zeros(3), LIMITS)


def test_retime_with_checker_rejects_a_colliding_trajectory() -> None:

    from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
    from planning.collision import CollisionChecker, CollisionWorld
    from planning.robot import RobotModel

    robot = RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)
    q0 = np.array([-0.9, -1.2, -1.8, -1.7, 1.57, 0.0])
    q1 = np.array([0.9, -1.2, -1.8, -1.7, 1.57, 0.0])
    free = CollisionChecker(robot, CollisionWorld())
    assert retime(np.vstack([q0, q1]), LIMITS, checker=free).ok
    w = CollisionWorld()
    T = np.eye(4)
    T[:3, 3] = robot.fk((q0 + q1) / 2)[:3, 3]
    w.add_box("wall", (0.12, 0.12, 0.25), T)
    res = retime(np.vstack([q0, q1]), LIMITS, checker=CollisionChecker(robot, w))
    assert res.status is TimingStatus.FAILED and "wall" in res.reason


def _random_path(seed: int) -> np.ndarray:
    return np.cumsum(np.random.default_rng(seed).uniform(-0.8, 0.8, (5, 6)), axis=0)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_adaptive_grid_verifies_on_the_first_run(seed: int) -> None:
    res = retime(_random_path(seed), LIMITS)
    assert res.ok, res.reason
    assert res.attempts == 1 and res.time_scale == 1.0
    v = violations(res.trajectory, LIMITS, rate=1000.0)
    assert max(v["velocity"], v["acceleration"]) <= 0.01
    assert set(res.phases) >= {"prepare", "toppra", "verify"}
    assert all(t >= 0 for t in res.phases.values())


@pytest.mark.parametrize("length", [1e-4, 0.05, 0.3, 2.0])
def test_straight_lines_of_any_length(length: float) -> None:
    # a straight path has no curvature to refine the grid on: it still needs enough grid points
    q0 = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.4])
    d = np.array([1.0, -0.5, 0.25, 0.8, -1.0, 0.6])
    path = np.vstack([q0, q0 + length * d])
    res = retime(path, LIMITS)
    assert res.ok, res.reason
    assert np.isfinite(res.duration) and res.duration > 0
    assert verify(res.trajectory, LIMITS) <= 0.01
    # not slower than the bang-bang (or trapezoid) profile of the slowest joint by more than 5 %
    x, v, a = np.abs(length * d), LIMITS.velocity, LIMITS.acceleration
    bound = np.max(np.where(x > v * v / a, x / v + v / a, 2 * np.sqrt(x / a)))
    assert res.duration <= 1.05 * bound
    np.testing.assert_allclose(res.trajectory.end, path[-1], atol=1e-9)


def test_former_grid_overshoots_and_needs_a_second_run() -> None:
    # the knot + midpoint grid overshoots the acceleration limit by ~15-35 % between grid points: a second
    # TOPP-RA run with scaled limits is needed, and the result is still verified
    path = _random_path(3)
    res = retime(path, LIMITS, grid_tolerance=None, time_scaling_max=0.0)
    assert res.ok, res.reason
    assert res.attempts >= 2 and res.scale < 0.95
    assert verify(res.trajectory, LIMITS) <= 0.01
    # the same path on the adaptive grid: one run, and not slower
    new = retime(path, LIMITS)
    assert new.attempts == 1
    assert new.duration <= res.duration * 1.01


def test_uniform_time_scaling_removes_a_small_overshoot() -> None:
    # a coarse grid overshoots by a few per cent: removed by slowing down uniformly, no second TOPP-RA run
    path = _random_path(4)
    res = retime(path, LIMITS, grid_tolerance=0.2, time_scaling_max=0.2)
    assert res.ok, res.reason
    assert res.attempts == 1
    assert 1.0 < res.time_scale < 1.1
    assert res.trajectory.duration == pytest.approx(res.time_scale * res.trajectory.spline.duration, rel=1e-12)
    assert verify(res.trajectory, LIMITS) <= 0.01
    # without the scaling the same grid would exceed the tolerance
    from planning.trajectory import ToppraTrajectory

    assert verify(ToppraTrajectory(res.trajectory.spline), LIMITS) > 0.01
    _, q, _, _ = res.trajectory.sample_uniform(1000.0)
    np.testing.assert_allclose(q[-1], path[-1], atol=1e-6)


def test_densify_matches_the_collision_module() -> None:
    from planning.collision import densify
    from planning.timing import _densify

    path = _random_path(6)
    for step in (0.05, 0.3, 5.0):
        a, sa = _densify(path, step)
        b, sb = densify(path, step)
        np.testing.assert_allclose(a, b, atol=1e-12)
        np.testing.assert_array_equal(sa, sb)
        assert np.max(np.abs(np.diff(a, axis=0))) <= step + 1e-12


class _BallChecker:
    """Stand-in checker: states within ``radius`` (rad, L2) of ``centre`` collide (duck-types check_path)."""

    def __init__(self, centre: np.ndarray, radius: float) -> None:
        self.centre, self.radius = centre, radius

    def check_path(self, path: np.ndarray, resolution: float = 0.01):
        from planning.collision import PathCheck, densify

        states, seg = densify(np.asarray(path, dtype=float), resolution)
        bad = np.flatnonzero(np.linalg.norm(states - self.centre, axis=1) < self.radius)
        if bad.size == 0:
            return PathCheck(True, -1, None, len(states))
        k = int(bad[0])
        return PathCheck(False, int(seg[k]), states[k].copy(), k + 1, [("robot", "ball")])

    def certify_curve(self, knots: np.ndarray, deviation: np.ndarray):
        """The library's sweep with the joint-space distance to the ball (a state moves by at most the L1 norm
        of its change, so every joint's bound is 1)."""
        from planning.collision import PathCheck
        from planning.collision.certified_path import certify_sweep

        def dist(q, pairs):
            return np.full(len(pairs), np.linalg.norm(q - self.centre) - self.radius)

        cert = certify_sweep(dist, None, np.ones((1, knots.shape[1])), np.zeros(1), knots, deviation)
        if cert.ok:
            return PathCheck(True, -1, None, cert.queries)
        i = min(int(cert.t), knots.shape[0] - 2)
        q = knots[i] + (cert.t - i) * (knots[i + 1] - knots[i])
        return PathCheck(False, i, q, cert.queries, [("robot", "ball")] if cert.pairs else [])


def _corner() -> tuple[np.ndarray, np.ndarray, float]:
    """An L-shaped path and the timed state that cuts its corner the most (and its distance from the path)."""
    path = np.zeros((3, 6))
    path[1, 0] = 1.0
    path[2, 0], path[2, 1] = 1.0, 1.0
    res = retime(path, LIMITS, densify=0.5, deviation_tolerance=0.3)
    assert res.ok, res.reason
    _, q, _, _ = res.trajectory.sample_uniform(1000.0)
    dist = np.array([deviation(x[None], path) for x in q])
    i = int(np.argmax(dist))
    return path, q[i], float(dist[i])


@pytest.mark.parametrize("certify", [True, False])
def test_a_timed_path_that_cuts_a_corner_into_an_obstacle_is_retimed_closer_to_the_path(certify: bool) -> None:
    path, cut, dev = _corner()
    assert dev > 0.03
    ball = _BallChecker(cut, 0.3 * dev)  # the polyline stays dev from the centre: it is free
    assert ball.check_path(path, 0.001).ok
    res = retime(path, LIMITS, densify=0.5, deviation_tolerance=0.3, checker=ball, certify=certify)
    assert res.ok, res.reason
    assert res.attempts >= 2 and res.collision_retimes >= 1  # re-timed with denser knots
    assert res.check_time > 0 and 0 <= res.check_cpu_time <= res.cpu_time
    assert res.max_deviation < 0.7 * dev
    _, q, _, _ = res.trajectory.sample_uniform(1000.0)
    assert np.min(np.linalg.norm(q - cut, axis=1)) >= 0.3 * dev


@pytest.mark.parametrize("certify", [True, False])
def test_a_path_that_itself_collides_between_its_checks_is_refused(certify: bool) -> None:
    path = np.zeros((3, 6))
    path[1, 0] = 1.0
    path[2, 0], path[2, 1] = 1.0, 1.0
    # a ball on the first leg, small enough to fall between states checked 0.05 rad apart
    ball = _BallChecker(np.array([0.525, 0, 0, 0, 0, 0]), 0.004)
    assert ball.check_path(path, 0.05).ok and not ball.check_path(path, 0.001).ok
    res = retime(path, LIMITS, checker=ball, certify=certify)
    assert res.status is TimingStatus.FAILED
    assert "geometric path itself collides" in res.reason and "segment 0" in res.reason
    assert res.attempts == 1 and res.collision_retimes == 0  # no futile re-timing
    # the same ball moved 0.01 rad off the leg: the path is free at 0.001 rad and so is the timed path
    off = _BallChecker(np.array([0.525, 0, 0.01, 0, 0, 0]), 0.004)
    assert off.check_path(path, 0.001).ok
    assert retime(path, LIMITS, checker=off, certify=certify).ok


def test_states_for_the_collision_recheck_cover_the_timed_path() -> None:
    from planning.timing import _timed_states

    path = _random_path(7)
    res = retime(path, LIMITS)
    states = _timed_states(res.trajectory, 0.01)
    assert np.max(np.abs(np.diff(states, axis=0))) <= 0.01 + 3.14e-3  # one 1 kHz step at 3.14 rad/s
    np.testing.assert_allclose(states[0], path[0], atol=1e-6)
    np.testing.assert_allclose(states[-1], path[-1], atol=1e-6)
    # every state lies on the timed path, and every 1 kHz sample is within 0.01 rad (L-inf) of some state
    _, fine, _, _ = res.trajectory.sample_uniform(5000.0)
    near = np.array([np.min(np.max(np.abs(fine - x), axis=1)) for x in states])
    assert np.max(near) < 2e-3  # 5 kHz samples are at most ~0.7 mrad apart
    _, q, _, _ = res.trajectory.sample_uniform(1000.0)
    cover = np.array([np.min(np.max(np.abs(states - x), axis=1)) for x in q])
    assert np.max(cover) <= (0.01 + 3.14e-3) / 2 + 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_stop_brings_a_moving_arm_to_rest_within_the_limits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-2, 2, 6)
    qd0 = rng.uniform(-1, 1, 6) * LIMITS.velocity
    res = stop(q0, qd0, LIMITS)
    assert res.ok, res.reason
    traj = res.trajectory
    q, qd, qdd = traj.sample(np.array([0.0, traj.duration]))
    np.testing.assert_allclose(q[0], q0, atol=1e-9)
    np.testing.assert_allclose(qd[0], qd0, atol=1e-9)
    assert np.max(np.abs(qd[1])) < 1e-6 and np.max(np.abs(qdd[1])) < 1e-6  # at rest at the end
    v = violations(traj, LIMITS)
    assert v["acceleration"] <= 1e-3 and v["jerk"] <= 0.05
    # no faster than physics allows: from v at most a, the stop takes at least v / a
    assert traj.duration >= float(np.max(np.abs(qd0) / LIMITS.acceleration)) - 1e-6


def test_a_stop_at_rest_is_immediate_and_bad_states_are_refused() -> None:
    res = stop(np.zeros(6), np.zeros(6), LIMITS)
    assert res.ok and res.trajectory.duration < 1e-6
    with pytest.raises(PlanningError, match="qd0"):
        stop(np.zeros(6), np.zeros(5), LIMITS)
    with pytest.raises(PlanningError, match="q0"):
        stop(np.full(6, np.nan), np.zeros(6), LIMITS)


def test_certified_sampled_trajectory_bounds_its_pieces_and_finds_a_contact_between_knots() -> None:
    import pinocchio as pin

    from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
    from planning.collision import CollisionChecker, CollisionWorld
    from planning.robot import RobotModel
    from planning.timing import certify_sampled
    from planning.trajectory import SampledTrajectory

    robot = RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)
    path = robot.home + np.cumsum(np.random.default_rng(2).uniform(-0.3, 0.3, (4, 6)), axis=0)
    assert CollisionChecker(robot, CollisionWorld()).check_path(path, 0.001).ok
    res = retime(path, LIMITS)
    assert res.ok
    t, q, qd, _ = res.trajectory.sample_uniform(10.0)
    traj = SampledTrajectory(t, q, qd)
    recorded = {}

    class Spy(CollisionChecker):
        def certify_curve(self, knots, deviation, max_queries=4000):
            recorded["dev"] = deviation
            return super().certify_curve(knots, deviation, max_queries)

    free = Spy(robot, CollisionWorld())
    assert certify_sampled(traj, free).ok
    # the bound holds: every piece stays within its deviation of the chord (per joint), sampled finely
    dev = recorded["dev"]
    fine_t = np.linspace(0.0, traj.duration, 20001)
    fq, _, _ = traj.sample(fine_t)
    i = np.clip(np.searchsorted(traj.times, fine_t, side="right") - 1, 0, len(traj.times) - 2)
    f = (fine_t - traj.times[i]) / (traj.times[i + 1] - traj.times[i])
    chord = traj.q[i] + f[:, None] * (traj.q[i + 1] - traj.q[i])
    assert np.all(np.abs(fq - chord) <= dev[i] + 1e-12)
    assert np.max(np.abs(fq - chord)) > 0.1 * dev.max()  # and is not hopelessly loose
    # a small ball at the gripper's centre halfway through the piece where the tool moves most: the motion
    # passes through it, the knots on either side are clear of it
    tool = np.array([robot.fk(x)[:3, 3] for x in traj.q])
    k = int(np.argmax(np.linalg.norm(np.diff(tool, axis=0), axis=1)))
    assert np.linalg.norm(tool[k + 1] - tool[k]) > 0.04
    mid, _, _ = traj.sample(np.array([0.5 * (traj.times[k] + traj.times[k + 1])]))
    gm = robot.geom_model
    gd = pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, mid[0])
    pad = gd.oMg[gm.getGeometryId("left_finger_1")].homogeneous  # the fingertip pad, 2 x 0.3 x 3 cm
    ball = CollisionWorld()
    ball.add_sphere("ball", 0.001, pad)
    ck = CollisionChecker(robot, ball)
    assert ck.in_collision(mid[0])
    assert not ck.in_collision(traj.q[k]) and not ck.in_collision(traj.q[k + 1])
    bad = certify_sampled(traj, ck)
    assert not bad.ok and bad.first_bad_index in (k - 1, k) and ("left_finger", "ball") in bad.pairs
