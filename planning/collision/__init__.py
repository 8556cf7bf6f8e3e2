"""Collision world and checker: robot self-collision, robot vs obstacles, objects held by the tool.

A :class:`CollisionWorld` is a plain list of named shapes with world poses. A :class:`CollisionChecker`
joins it with a :class:`planning.robot.RobotModel`'s collision geometry and answers, for a joint
configuration ``q`` (rad, shape ``(n,)``): in collision or not, which pairs collide, the minimum distance.

Modules, one concept each:

- ``world``: the obstacle shapes (:class:`WorldObject`, :class:`CollisionWorld`) and held shapes
  (:class:`AttachedShape`);
- ``shapes``: plain shape descriptions, their coal geometry and bounding spheres;
- ``model``: the collision model of one checker: every geometry and the pairs checked;
- ``certificates``: per-robot tables of joint-angle cells in which a robot self pair is proven free;
- ``backend``: the interface of the backends; ``backend_coal`` (default, the faster one measured, see
  ``docs/planning-benchmarks.md``) and ``backend_fcl`` (python-fcl) implement it;
- ``checker``: :class:`CollisionChecker`, the queries the planners call;
- ``path_check``: dense path re-checks (:func:`densify`, :class:`PathCheck`).

Padding (m) is a safety margin on every pair that involves an obstacle: a robot or attached geometry closer
than ``padding`` to an obstacle counts as a collision (coal's ``security_margin``; fcl: a distance query).
``allow(a, b)`` removes any pair by link, obstacle or attached-object name.

Example:
    >>> world = CollisionWorld()
    >>> world.add_box("table", (1.0, 1.0, 0.05), np.eye(4))
    >>> checker = CollisionChecker(robot, world)
    >>> checker.is_valid(robot.home)
"""

from __future__ import annotations

from planning.collision.backend import BACKENDS
from planning.collision.certificates import CERT_EAGER_CELLS, CERT_EPS, CERT_MAX_CELLS, CERT_NEAR, CERT_TARGET
from planning.collision.checker import CollisionChecker
from planning.collision.path_check import PathCheck, densify
from planning.collision.world import KINDS, AttachedShape, CollisionWorld, WorldObject

__all__ = [
    "BACKENDS",
    "CERT_EAGER_CELLS",
    "CERT_EPS",
    "CERT_MAX_CELLS",
    "CERT_NEAR",
    "CERT_TARGET",
    "KINDS",
    "AttachedShape",
    "CollisionChecker",
    "CollisionWorld",
    "PathCheck",
    "WorldObject",
    "densify",
]
