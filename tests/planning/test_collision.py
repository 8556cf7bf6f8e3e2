"""Collision world and checker: backends agree, attached objects, allowed pairs, padding, dense path checks."""

from __future__ import annotations

import numpy as np
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from planning.collision import CollisionChecker, CollisionWorld, densify
from planning.errors import PlanningError
from planning.robot import RobotModel


def _pose(xyz, R=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    if R is not None:
        T[:3, :3] = R
    return T


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


@pytest.fixture()
def world() -> CollisionWorld:
    w = CollisionWorld()
    w.add_box("table", (1.2, 0.8, 0.05), _pose([0.5, 0.35, 0.75]))
    w.add_box("block", (0.1, 0.3, 0.2), _pose([0.2, 0.6, 1.2]))
    c, s = np.cos(0.4), np.sin(0.4)
    w.add_cylinder("post", 0.05, 0.6, _pose([0.9, 0.35, 1.0], np.array([[1, 0, 0], [0, c, -s], [0, s, c]])))
    w.add_sphere("ball", 0.08, _pose([0.3, 0.1, 1.1]))
    return w


def test_backends_agree_on_random_configurations(robot: RobotModel, world: CollisionWorld) -> None:
    coal_c = CollisionChecker(robot, world, backend="coal")
    fcl_c = CollisionChecker(robot, world, backend="fcl")
    loop_c = CollisionChecker(robot, world, backend="coal", broadphase=False)
    rng = np.random.default_rng(7)
    qs = [robot.random_configuration(rng) for _ in range(200)]
    a = np.array([coal_c.in_collision(q) for q in qs])
    b = np.array([fcl_c.in_collision(q) for q in qs])
    c = np.array([loop_c.in_collision(q) for q in qs])
    # the sample must contain both outcomes, else the comparison proves nothing
    assert 0.1 < a.mean() < 0.9
    assert np.array_equal(a, b), f"coal and fcl disagree on {np.flatnonzero(a != b).tolist()}"
    assert np.array_equal(a, c), "broad phase and the plain loop disagree"
    for q in [q for q, hit in zip(qs, a, strict=True) if hit][:10]:
        assert coal_c.colliding_pairs(q) == fcl_c.colliding_pairs(q)
    for q in [q for q, hit in zip(qs, a, strict=True) if not hit][:10]:
        assert coal_c.min_distance(q) == pytest.approx(fcl_c.min_distance(q), abs=1e-4)
        assert coal_c.min_distance(q) > 0


def test_attached_object_moves_with_the_tool(robot: RobotModel, world: CollisionWorld) -> None:
    q = robot.home.copy()
    T_tcp = robot.fk(q)
    z = T_tcp[:3, 2]
    # an obstacle 6 cm beyond the tcp along the approach axis: below the fingertips (1 cm beyond the tcp)
    world.add_box("obstacle", (0.02, 0.02, 0.02), _pose(T_tcp[:3, 3] + 0.07 * z))
    for backend in ("coal", "fcl"):
        ck = CollisionChecker(robot, world, backend=backend)
        assert ck.is_valid(q), ck.colliding_pairs(q)
        # a held block 10 cm long from the tcp along z: reaches the obstacle, overlaps the fingers (allowed)
        ck.attach("held", [("box", (0.03, 0.03, 0.10), _pose([0.0, 0.0, 0.05]))])
        assert not ck.is_valid(q)
        assert ck.colliding_pairs(q) == [("held", "obstacle")] or ck.colliding_pairs(q) == [("obstacle", "held")]
        ck.allow("held", "obstacle")
        assert ck.is_valid(q)
        ck.detach("held")
        assert ck.is_valid(q)


def test_attached_object_collides_with_fingers_unless_allowed(robot: RobotModel) -> None:
    ck = CollisionChecker(robot, CollisionWorld())
    q = robot.home.copy()
    ck.attach("held", [("box", (0.2, 0.2, 0.02), _pose([0.0, 0.0, 0.0]))], allowed=[])
    assert not ck.is_valid(q)
    assert any("finger" in a or "finger" in b for a, b in ck.colliding_pairs(q))


def test_padding_turns_near_misses_into_collisions(robot: RobotModel) -> None:
    q = robot.home.copy()
    p = robot.fk(q)[:3, 3]
    w = CollisionWorld()
    w.add_sphere("near", 0.01, _pose(p + np.array([0.0, 0.0, 0.0])))
    far = CollisionWorld()
    base = CollisionChecker(robot, w)
    assert not base.is_valid(q)
    d_world = CollisionWorld()
    offset = p + 0.2 * robot.fk(q)[:3, 2]  # 20 cm past the tcp along the approach axis
    d_world.add_sphere("s", 0.01, _pose(offset))
    ck = CollisionChecker(robot, d_world)
    d = ck.min_distance(q, world_only=True)
    assert 0.02 < d < 0.3
    assert CollisionChecker(robot, d_world, backend="fcl").min_distance(q, world_only=True) == pytest.approx(
        d, abs=1e-4
    )
    for backend in ("coal", "fcl"):
        assert CollisionChecker(robot, d_world, backend=backend, padding=d * 0.8).is_valid(q)
        assert not CollisionChecker(robot, d_world, backend=backend, padding=d * 1.2).is_valid(q)
    assert CollisionChecker(robot, far).is_valid(q)


def test_check_path_finds_the_obstacle(robot: RobotModel, world: CollisionWorld) -> None:
    ck = CollisionChecker(robot, world)
    rng = np.random.default_rng(3)
    free = [q for q in (robot.random_configuration(rng) for _ in range(300)) if ck.is_valid(q)]
    # find a pair whose straight segment is blocked
    for a, b in zip(free[:-1], free[1:], strict=True):
        res = ck.check_path(np.vstack([a, b]))
        if not res.ok:
            assert res.first_bad_index == 0 and res.first_bad_q is not None
            assert not ck.is_valid(res.first_bad_q)
            break
    else:
        pytest.fail("no blocked segment among random pairs")
    ok = ck.check_path(np.vstack([free[0], free[0] + 1e-3]))
    assert ok.ok and ok.first_bad_index == -1


def test_densify_step_bound() -> None:
    path = np.array([[0.0, 0.0], [0.1, -0.05], [0.1, 0.3]])
    states, seg = densify(path, 0.01)
    assert np.max(np.abs(np.diff(states, axis=0))) <= 0.01 + 1e-12
    assert np.allclose(states[0], path[0]) and np.allclose(states[-1], path[-1])
    assert seg.shape[0] == states.shape[0] and seg.max() == 1


def test_misuse_raises(robot: RobotModel) -> None:
    w = CollisionWorld()
    with pytest.raises(PlanningError, match="unknown collision backend"):
        CollisionChecker(robot, w, backend="bullet")
    with pytest.raises(PlanningError, match="positive sizes"):
        w.add_box("b", (1.0, -1.0, 1.0))
    with pytest.raises(PlanningError, match="rotation"):
        w.add_box("b", (1.0, 1.0, 1.0), np.diag([2.0, 1.0, 1.0, 1.0]))
    w.add_sphere("s", 0.1)
    with pytest.raises(PlanningError, match="already exists"):
        w.add_sphere("s", 0.1)
    ck = CollisionChecker(robot, w)
    with pytest.raises(PlanningError, match="shape"):
        ck.in_collision(np.zeros(5))
    with pytest.raises(PlanningError, match="unknown name"):
        ck.allow("nope", "s")


@pytest.fixture(scope="module")
def mbm_cage(mbm_suite):
    from planning.mbm import MBMSuite

    suite = MBMSuite(mbm_suite)
    return suite.robot(), suite.problems(scenes=["cage"], per_scene=1)[0]


def _near_contact_states(ck: CollisionChecker, robot: RobotModel, rng: np.random.Generator, n: int) -> list:
    """States within 1e-3 rad (L-inf) of a collision boundary: bisect random free -> colliding segments."""
    out = []
    while len(out) < n:
        a, b = robot.random_configuration(rng), robot.random_configuration(rng)
        if ck.in_collision(a) == ck.in_collision(b):
            continue
        if ck.in_collision(a):
            a, b = b, a
        while np.max(np.abs(b - a)) > 1e-3:
            m = (a + b) / 2
            if ck.in_collision(m):
                b = m
            else:
                a = m
        out += [a, b]
    return out


@pytest.mark.parametrize("padding", [0.0, 0.01])
def test_certified_self_pairs_give_the_plain_answers(mbm_cage, padding: float) -> None:
    robot, prob = mbm_cage
    # the reference: every pair checked one by one (no broad phase, no certificates)
    plain = CollisionChecker(robot, prob.world, padding=padding, certify=False, broadphase=False)
    fast = CollisionChecker(robot, prob.world, padding=padding)
    assert ("base_link", "upper_arm_link") in fast.certified_pairs() and plain.certified_pairs() == []
    rng = np.random.default_rng(11)
    qs = [robot.random_configuration(rng) for _ in range(300)] + _near_contact_states(plain, robot, rng, 60)
    a = np.array([plain.in_collision(q) for q in qs])
    b = np.array([fast.in_collision(q) for q in qs])
    assert 0.1 < a.mean() < 0.9
    assert np.array_equal(a, b), f"certified and plain checks disagree on {np.flatnonzero(a != b).tolist()}"
    assert fast.colliding_pairs(qs[int(np.argmax(a))]) == plain.colliding_pairs(qs[int(np.argmax(a))])


def test_certificate_cells_are_sound(mbm_cage) -> None:
    """In every cell proven free, the pair's exact mesh distance is positive at random angles of the cell."""
    import pinocchio as pin

    robot, prob = mbm_cage
    ck = CollisionChecker(robot, prob.world)
    rng = np.random.default_rng(5)
    for _ in range(400):  # visit cells
        ck.in_collision(robot.random_configuration(rng))
    tested = 0
    for _, cert in ck._certs:
        free = np.flatnonzero(cert.table == 1)
        assert free.size > 0
        data = robot.model.createData()
        gd = pin.GeometryData(cert._gm)
        for c in rng.choice(free, size=min(25, free.size), replace=False):
            idx = np.unravel_index(int(c), cert.n)
            q = pin.neutral(robot.model)
            for col, i, h in zip(cert.cols, idx, cert.h, strict=True):
                q[col] = (i + rng.uniform(0.0, 1.0)) * h + 2 * np.pi * rng.integers(-1, 1)
            pin.updateGeometryPlacements(robot.model, data, cert._gm, gd, q)
            assert pin.computeDistance(cert._gm, gd, 0).min_distance > 0.0, (cert.cols, idx)
            tested += 1
    assert tested >= 50


def test_certified_pair_collision_is_still_found(mbm_cage) -> None:
    """States where a certified pair collides (upper arm folded into the base, wrist 2 into the forearm) must be
    reported: the certificate only skips cells proven free."""
    robot, prob = mbm_cage
    plain = CollisionChecker(robot, CollisionWorld(), certify=False)
    fast = CollisionChecker(robot, CollisionWorld())
    for cols, pair in (((0, 1), ("base_link", "upper_arm_link")), ((3, 4), ("forearm_link", "wrist_2_link"))):
        assert pair in fast.certified_pairs()
        found = 0
        for a in np.linspace(-np.pi, np.pi, 25):
            for b in np.linspace(-np.pi, np.pi, 25):
                q = np.zeros(6)
                q[list(cols)] = a, b
                if pair in plain.colliding_pairs(q):
                    found += 1
                    assert fast.in_collision(q) and not fast.is_valid(q), (q, pair)
        assert found > 0, f"test set-up: no grid state makes {pair} collide"
