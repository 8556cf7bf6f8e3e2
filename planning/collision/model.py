"""The collision model a checker queries: every geometry (robot, obstacles, held objects) and the pairs to check.

Built from a robot, a :class:`~planning.collision.world.CollisionWorld` and the attached objects, on a copy
of the robot's pinocchio ``GeometryModel`` (obstacles on the universe joint, held objects on the joint of
their frame), whatever the backend: the fcl backend poses its own objects from this model's placements.

Pairs checked: every robot geometry against every obstacle; robot self-pairs between geometries on
different joints minus the SRDF's disabled link pairs (geometries on the same joint never move relative to
each other, so pairs among them are constant and skipped: note ``addAllCollisionPairs`` is not used
because it silently drops every pair of geometries on one joint, including obstacles on the universe joint
vs the robot base); attached objects against obstacles, against robot links they are not allowed to touch,
and against each other when on different joints; minus every pair allowed by owner name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planning.collision.shapes import ShapeDescription, coal_geometry
from planning.collision.world import AttachedShape, CollisionWorld
from planning.robot import RobotModel

__all__ = ["Attachment", "CollisionModel", "build_collision_model"]


@dataclass(frozen=True)
class Attachment:
    """An object held by the robot.

    Attributes:
        shapes: its shapes, posed in the frame ``frame_id``.
        frame_id: the pinocchio frame the object moves with.
        allowed_links: robot link names it may touch (never checked against it).
    """

    shapes: list[AttachedShape]
    frame_id: int
    allowed_links: set[str]


@dataclass(frozen=True)
class CollisionModel:
    """Geometries and checked pairs, indexed as in ``geometry.geometryObjects``.

    Attributes:
        geometry: the robot's geometry model plus obstacles and held objects, with ``pairs`` added as its
            collision pairs (in that order).
        owners: (g,) owner name of each geometry: robot link, obstacle or attached-object name.
        kinds: (g,) "robot" | "world" | "attached".
        shapes: (g,) plain description of each obstacle and held shape; None for robot geometry.
        pairs: the checked pairs as (i, j) geometry indices, i < j.
        world_pair: (len(pairs),) bool, True where the pair involves an obstacle (padding applies).
    """

    geometry: pin.GeometryModel
    owners: list[str]
    kinds: list[str]
    shapes: list[ShapeDescription | None]
    pairs: list[tuple[int, int]]
    world_pair: np.ndarray


def build_collision_model(
    robot: RobotModel,
    world: CollisionWorld,
    attachments: dict[str, Attachment],
    robot_owners: list[str],
    allowed: set[frozenset[str]],
    disabled: set[frozenset[str]],
) -> CollisionModel:
    """Add the obstacles and held objects to a copy of the robot's geometry model and choose the pairs.

    Args:
        robot: the arm; its ``geom_model`` must be loaded.
        world: the obstacles.
        attachments: held objects by name.
        robot_owners: link name of each robot geometry, in ``robot.geom_model`` order.
        allowed: pairs of owner names never checked.
        disabled: robot link pairs the SRDF disables.
    """
    gm = robot.geom_model.copy()
    owners = list(robot_owners)
    kinds = ["robot"] * len(owners)
    shapes: list[ShapeDescription | None] = [None] * len(owners)
    for obj in world.objects():
        shape = ShapeDescription(kind=obj.kind, size=obj.size, vertices=obj.vertices, faces=obj.faces)
        gm.addGeometryObject(pin.GeometryObject(f"world/{obj.name}", 0, 0, pin.SE3(obj.pose), coal_geometry(shape)))
        owners.append(obj.name)
        kinds.append("world")
        shapes.append(shape)
    for name, held in attachments.items():
        frame = robot.model.frames[held.frame_id]
        for i, s in enumerate(held.shapes):
            shape = ShapeDescription(kind=s.kind, size=s.size, vertices=s.vertices, faces=None)
            placement = frame.placement * pin.SE3(s.pose)
            go = pin.GeometryObject(
                f"attached/{name}/{i}", frame.parentJoint, held.frame_id, placement, coal_geometry(shape)
            )
            gm.addGeometryObject(go)
            owners.append(name)
            kinds.append("attached")
            shapes.append(shape)
    joints = [g.parentJoint for g in gm.geometryObjects]
    pairs: list[tuple[int, int]] = []
    for i in range(len(owners)):
        for j in range(i + 1, len(owners)):
            if _pair_checked(i, j, owners, kinds, joints, attachments, allowed, disabled):
                pairs.append((i, j))
    for i, j in pairs:
        gm.addCollisionPair(pin.CollisionPair(i, j))
    world_pair = np.array([kinds[i] == "world" or kinds[j] == "world" for i, j in pairs], dtype=bool)
    return CollisionModel(geometry=gm, owners=owners, kinds=kinds, shapes=shapes, pairs=pairs, world_pair=world_pair)


def _pair_checked(
    i: int,
    j: int,
    owners: list[str],
    kinds: list[str],
    joints: list[int],
    attachments: dict[str, Attachment],
    allowed: set[frozenset[str]],
    disabled: set[frozenset[str]],
) -> bool:
    """Whether geometries i and j form a checked pair (the rules of the module docstring)."""
    a, b = owners[i], owners[j]
    ka, kb = kinds[i], kinds[j]
    if ka == "world" and kb == "world":
        return False
    if a == b:
        return False
    if frozenset((a, b)) in allowed:
        return False
    if ka == "robot" and kb == "robot":
        return joints[i] != joints[j] and frozenset((a, b)) not in disabled
    if "attached" in (ka, kb) and "robot" in (ka, kb):
        att, link = (a, b) if ka == "attached" else (b, a)
        return link not in attachments[att].allowed_links
    if ka == "attached" and kb == "attached":
        return joints[i] != joints[j]
    return True
