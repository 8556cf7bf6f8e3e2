"""The backends behind one interface: on the same collision model they give the same answers."""

from __future__ import annotations

import numpy as np
import pytest

import planning.collision as collision
from planning.collision import BACKENDS, CollisionChecker, CollisionWorld
from planning.collision.backend_coal import CoalBackend
from planning.collision.backend_fcl import FclBackend
from planning.collision.model import build_collision_model
from planning.robot import RobotModel


def _model(robot: RobotModel, world: CollisionWorld):
    owners = [robot.model.frames[g.parentFrame].name for g in robot.geom_model.geometryObjects]
    disabled = {frozenset(p) for p in robot.srdf.disabled_pairs}
    return build_collision_model(robot, world, {}, owners, set(), disabled)


@pytest.mark.parametrize("padding", [0.0, 0.02])
def test_coal_and_fcl_agree_by_pair_index(robot: RobotModel, world: CollisionWorld, padding: float) -> None:
    model = _model(robot, world)
    coal_b = CoalBackend(robot, padding, broadphase=True, certify=True)
    fcl_b = FclBackend(robot, padding)
    for backend in (coal_b, fcl_b):
        backend.build(model)
    rng = np.random.default_rng(4)
    qs = [robot.random_configuration(rng) for _ in range(60)]
    hits = [coal_b.collides(q) for q in qs]
    assert 0 < sum(hits) < len(qs)
    assert hits == [fcl_b.collides(q) for q in qs]
    every = list(range(len(model.pairs)))
    for q, hit in zip(qs, hits, strict=True):
        pairs = sorted(coal_b.colliding_pairs(q))
        assert pairs == sorted(fcl_b.colliding_pairs(q))
        assert (len(pairs) > 0) == hit
        if not hit:
            assert coal_b.min_distance(q, every) == pytest.approx(fcl_b.min_distance(q, every), abs=1e-4)


def test_the_project_robot_has_no_certificates(robot: RobotModel, world: CollisionWorld) -> None:
    """Primitive geometry only: no pair is worth a table (and fcl never has any)."""
    model = _model(robot, world)
    for backend in (CoalBackend(robot, 0.0, broadphase=True, certify=True), FclBackend(robot, 0.0)):
        backend.build(model)
        assert backend.certificates == []


def test_a_rebuild_follows_the_world(robot: RobotModel, world: CollisionWorld) -> None:
    for name in BACKENDS:
        ck = CollisionChecker(robot, world, backend=name)
        q = robot.home.copy()
        assert ck.is_valid(q)
        n = ck.num_pairs
        at_tcp = np.eye(4)
        at_tcp[:3, 3] = robot.fk(q)[:3, 3]
        world.add_sphere("on_tcp", 0.02, at_tcp)
        assert not ck.is_valid(q) and ck.num_pairs > n
        assert any("on_tcp" in p for p in ck.colliding_pairs(q))
        world.remove("on_tcp")
        assert ck.is_valid(q) and ck.num_pairs == n


@pytest.mark.parametrize("name", collision.__all__)
def test_package_exports_resolve(name: str) -> None:
    assert getattr(collision, name) is not None
