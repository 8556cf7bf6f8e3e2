"""Certified paths: the motion bound holds, a contact between samples is found, free segments cost few queries."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from planning.collision import CollisionChecker, CollisionWorld
from planning.collision.certified_path import CERT_CLEARANCE, certify_segment, certify_sweep
from planning.collision.motion_bound import pair_motion_bounds
from planning.errors import PlanningError
from planning.robot import RobotModel
from planning.sampling import PlannerConfig, SamplingPlanner


def _surface_points(geo: coal.CollisionGeometry) -> np.ndarray:
    """Points on the boundary of a box (its corners) or a cylinder (its rims), in the geometry frame."""
    if isinstance(geo, coal.Box):
        h = np.asarray(geo.halfSide)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    assert isinstance(geo, coal.Cylinder), type(geo).__name__
    a = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    rim = np.stack([geo.radius * np.cos(a), geo.radius * np.sin(a)], axis=1)
    return np.vstack([np.column_stack([rim, np.full(len(a), z)]) for z in (-geo.halfLength, geo.halfLength)])


def _points_in_joint_frame(robot, gm, gd, q, k, joint) -> np.ndarray:
    """Surface points of geometry k at q, in the frame of ``joint`` (0: the world)."""
    pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, q)
    M = gd.oMg[k]
    pts = _surface_points(gm.geometryObjects[k].geometry) @ M.rotation.T + M.translation
    J = robot.data.oMi[joint]
    return (pts - J.translation) @ J.rotation


def test_motion_bound_covers_the_displacement_of_every_vertex(robot: RobotModel, world: CollisionWorld) -> None:
    """For random states and steps, the surface points of a pair's geometries move relative to each other
    (in the frame of their deepest common joint, the world for obstacles) by at most ``bound @ |dq|``."""
    ck = CollisionChecker(robot, world)
    model = ck.collision_model()
    bounds = pair_motion_bounds(robot, model)
    gm = model.geometry
    gd = pin.GeometryData(gm)
    rng = np.random.default_rng(3)
    supports = robot.model.supports
    checked = tight = 0
    for row, (i, j) in enumerate(model.pairs):
        if model.kinds[i] != "robot" and model.kinds[j] != "robot":
            continue
        ji, jj = gm.geometryObjects[i].parentJoint, gm.geometryObjects[j].parentJoint
        common = max(set(supports[ji]) & set(supports[jj]))
        for _ in range(3):
            q = robot.random_configuration(rng)
            dq = rng.normal(0.0, 0.3, robot.n)
            moved = 0.0
            for k in (i, j):
                if model.kinds[k] != "robot":
                    continue
                a = _points_in_joint_frame(robot, gm, gd, q, k, common)
                b = _points_in_joint_frame(robot, gm, gd, q + dq, k, common)
                moved += float(np.max(np.linalg.norm(b - a, axis=1)))
            bound = float(bounds[row] @ np.abs(dq))
            assert moved <= bound + 1e-9, (model.owners[i], model.owners[j], moved, bound)
            checked += 1
            tight += moved > 0.3 * bound
    assert checked > 200
    assert tight > 0, "the bound is never within a factor of 3 of the motion: too loose to be useful"


def _one_dimensional(wall: float):
    """A point at x = q[0] and a wall at ``wall``: distance |wall - x|, bound 1 m per unit of q."""

    def distances(q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        return np.full(len(pairs), abs(wall - q[0]))

    return distances, np.array([[1.0]]), np.zeros(1)


def test_segment_through_a_wall_between_samples_is_refused() -> None:
    dist, bounds, margins = _one_dimensional(0.5003)
    # a dense check at 0.01 would look at 0.50 and 0.51 only, both free (0.3 mm and 9.7 mm away)
    cert = certify_segment(dist, None, bounds, margins, np.array([0.0]), np.array([1.0]))
    assert not cert.ok
    assert cert.t <= 0.5003 + 1e-12
    assert cert.pairs == (0,)


def test_free_segment_costs_few_queries_and_ends_at_one() -> None:
    dist, bounds, margins = _one_dimensional(3.0)
    cert = certify_segment(dist, None, bounds, margins, np.array([0.0]), np.array([1.0]))
    assert cert.ok and cert.t == 1.0
    # from 3 m away a 1 m move needs one measurement (a dense check at 0.01 would take 100)
    assert cert.queries == 1


def test_margin_and_clearance_are_kept() -> None:
    dist, bounds, _ = _one_dimensional(1.05)
    ok = certify_segment(dist, None, bounds, np.array([0.04]), np.array([0.0]), np.array([1.0]))
    assert ok.ok  # ends 50 mm from the wall: 40 mm margin kept
    refused = certify_segment(dist, None, bounds, np.array([0.05]), np.array([0.0]), np.array([1.0]))
    assert not refused.ok  # the last state is only 50 mm away, not 50 mm + CERT_CLEARANCE
    assert 0.05 + CERT_CLEARANCE > 0.05


def test_query_budget_gives_up_with_a_reason() -> None:
    dist, _, margins = _one_dimensional(1.0 + 2e-5)  # ends 20 um from the wall
    loose = np.array([[10.0]])  # a bound ten times the true speed: each step closes a tenth of the gap
    fine = certify_segment(dist, None, loose, margins, np.array([0.0]), np.array([1.0]))
    assert fine.ok and 20 < fine.queries < 200
    cert = certify_segment(dist, None, loose, margins, np.array([0.0]), np.array([1.0]), max_queries=20)
    assert not cert.ok and cert.queries == 20 and cert.pairs == ()
    assert "not certified within 20" in cert.reason


def test_exact_distance_rescues_a_loose_lower_bound() -> None:
    """A lower bound that says contact is checked against the exact distance before the segment is refused."""
    wall = 2.0

    def loose(q, pairs):
        return np.zeros(len(pairs))  # says "touching" everywhere

    def exact(q, pairs):
        return np.full(len(pairs), abs(wall - q[0]))

    cert = certify_segment(loose, exact, np.array([[1.0]]), np.zeros(1), np.array([0.0]), np.array([1.0]))
    assert cert.ok


def _ball(radius: float, centre: np.ndarray) -> CollisionWorld:
    world = CollisionWorld()
    pose = np.eye(4)
    pose[:3, 3] = centre
    world.add_sphere("ball", radius, pose)
    return world


@pytest.fixture()
def grazing(robot: RobotModel):
    """A segment (the shoulder pan turning 0.02 rad) and a ball that the arm's outermost corner passes through
    only between the segment's 0.01 rad samples (t = 0, 0.5, 1)."""
    q0 = np.array([0.3, -1.2, 1.4, -1.6, -1.5, 0.2])
    q1 = q0 + np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    ck = CollisionChecker(robot, CollisionWorld())
    gm = ck.collision_model().geometry
    gd = pin.GeometryData(gm)
    q = q0 + 0.25 * (q1 - q0)
    pts = np.vstack([_points_in_joint_frame(robot, gm, gd, q, k, 0) for k in range(len(gm.geometryObjects))])
    J = robot.data.oMi[1]
    axis = J.rotation[:, 2]  # the shoulder pan turns about its joint frame's z
    rel = pts - J.translation
    radial = rel - np.outer(rel @ axis, axis)
    k = int(np.argmax(np.linalg.norm(radial, axis=1)))
    centre = pts[k] + radial[k] / np.linalg.norm(radial[k]) * 1e-3  # 1 mm outside the outermost point
    probe = CollisionChecker(robot, _ball(1e-5, centre))
    ts = np.linspace(0.0, 1.0, 201)
    d = np.array([probe.min_distance(q0 + t * (q1 - q0), world_only=True) for t in ts])
    i = int(np.argmin(d))
    radius = 1e-5 + float(d[i]) + 3e-4  # 0.3 mm into the arm at the closest approach
    return q0, q1, _ball(radius, centre), float(ts[i])


def test_checker_refuses_a_contact_the_dense_check_misses(robot: RobotModel, grazing) -> None:
    q0, q1, world, t_star = grazing
    ck = CollisionChecker(robot, world)
    path = np.vstack([q0, q1])
    assert 0.15 < t_star < 0.35, "the contact must lie between the samples"
    assert ck.check_path(path, 0.01).ok, "the dense check at 0.01 rad is supposed to miss this contact"
    assert not ck.check_path(path, 0.0002).ok, "the contact must be real"
    cert = ck.certify_path(path)
    assert not cert.ok
    assert cert.first_bad_index == 0
    assert ("ball" in {a for pair in cert.pairs for a in pair}) or not cert.pairs


def test_planner_returns_only_certified_paths(robot: RobotModel, grazing) -> None:
    q0, q1, world, _ = grazing
    ck = CollisionChecker(robot, world)
    res = SamplingPlanner(robot, ck, PlannerConfig(seed=1, time_limit=2.0)).plan(q0, q1)
    assert res.ok, res.reason
    assert ck.certify_path(res.path).ok
    assert ck.check_path(res.path, 0.0002).ok
    # without certification the straight line (dense-checked at 0.01 rad) is taken, through the ball
    plain = SamplingPlanner(robot, CollisionChecker(robot, world), PlannerConfig(seed=1, certify=False)).plan(q0, q1)
    assert plain.ok and plain.path.shape[0] == 2
    assert not ck.check_path(plain.path, 0.0002).ok


def test_sweep_carries_proofs_across_pieces_and_adds_the_deviation() -> None:
    dist, bounds, margins = _one_dimensional(1.0005)  # the wall 0.5 mm past the end of the polyline
    knots = np.linspace(0.0, 1.0, 41)[:, None]  # 40 pieces of 25 mm
    straight = certify_sweep(dist, None, bounds, margins, knots, np.zeros((40, 1)))
    assert straight.ok
    assert straight.queries < 40  # far from the wall one measurement covers many pieces
    # a curve that may stray 1 mm from its last piece could touch the wall: not proven
    dev = np.zeros((40, 1))
    dev[-1] = 1e-3
    curved = certify_sweep(dist, None, bounds, margins, knots, dev)
    assert not curved.ok and 39.0 <= curved.t <= 40.0 and curved.pairs == (0,)
    # the same stray on the first piece, far from the wall, is harmless
    dev = np.zeros((40, 1))
    dev[0] = 1e-3
    assert certify_sweep(dist, None, bounds, margins, knots, dev).ok


def test_sweep_finds_the_contact_between_samples(robot: RobotModel, grazing) -> None:
    q0, q1, world, _ = grazing
    ck = CollisionChecker(robot, world)
    knots = q0 + np.linspace(0.0, 1.0, 3)[:, None] * (q1 - q0)  # knots at the dense check's samples
    assert ck.check_path(knots, 0.01).ok
    cert = ck.certify_curve(knots, np.zeros((2, robot.n)))
    assert not cert.ok and cert.first_bad_index == 0
    free = CollisionChecker(robot, CollisionWorld())
    assert free.certify_curve(knots, np.zeros((2, robot.n))).ok
    with pytest.raises(PlanningError, match="deviation must be"):
        free.certify_curve(knots, np.zeros((3, robot.n)))
    # a knot past a joint limit is refused too (the proof covers collisions, not limits)
    over = knots.copy()
    over[1, 0] = robot.upper[0] + 0.01
    refused = free.certify_curve(over, np.zeros((2, robot.n)))
    assert not refused.ok and refused.first_bad_index == 0 and refused.pairs == []
