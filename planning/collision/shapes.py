"""Plain shape descriptions (kind, sizes, vertices, faces), their geometry in coal or fcl, their bounding spheres.

A :class:`ShapeDescription` is what both checker backends build their geometry from: obstacles and held
objects are described by the caller (see :mod:`planning.collision.world`), robot geometry is read back from
the coal objects of the robot's pinocchio ``GeometryModel`` with :func:`describe_coal_geometry`. Kinds are
those of :data:`planning.collision.world.KINDS` plus ``"capsule"`` (radius, length), which only robot
geometry uses.
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType
from typing import NamedTuple

import coal
import numpy as np
from scipy.spatial import ConvexHull

from planning.errors import PlanningError

__all__ = [
    "PRIMITIVE_KINDS",
    "ShapeDescription",
    "bounding_sphere",
    "build_geometry",
    "coal_geometry",
    "describe_coal_geometry",
]

PRIMITIVE_KINDS = ("box", "cylinder", "sphere", "capsule")


class ShapeDescription(NamedTuple):
    """One shape in its own frame.

    Attributes:
        kind: "box" | "cylinder" | "sphere" | "capsule" | "mesh" | "convex".
        size: box (x, y, z) full sizes; cylinder and capsule (radius, length) along z; sphere (radius,);
            () for mesh and convex (m).
        vertices: (k, 3) for mesh and convex, else None (m).
        faces: (m, 3) triangle indices for mesh, else None.
    """

    kind: str
    size: tuple[float, ...]
    vertices: np.ndarray | None
    faces: np.ndarray | None


def build_geometry(
    shape: ShapeDescription,
    library: ModuleType,
    convex: Callable[[np.ndarray], object],
    mesh: Callable[[np.ndarray, np.ndarray], object],
) -> object:
    """The geometry of ``shape`` in a collision library (``coal`` or ``fcl``).

    Both libraries name their primitives ``Box(x, y, z)``, ``Cylinder(radius, length)``, ``Sphere(radius)``
    and ``Capsule(radius, length)``, with the sizes of a :class:`ShapeDescription` in that order (m); convex
    shapes and meshes are built by the library's own functions.

    Args:
        shape: the shape.
        library: the module holding the primitives.
        convex: builds the convex hull of vertices (k, 3).
        mesh: builds a triangle mesh from vertices (k, 3) and faces (m, 3).
    """
    if shape.kind in PRIMITIVE_KINDS:
        constructors = {
            "box": library.Box,
            "cylinder": library.Cylinder,
            "sphere": library.Sphere,
            "capsule": library.Capsule,
        }
        return constructors[shape.kind](*shape.size)
    if shape.kind == "convex":
        return convex(shape.vertices)
    return mesh(shape.vertices, shape.faces)


def _coal_mesh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(0, 0)
    bvh.addVertices(np.asarray(vertices, dtype=float))
    bvh.addTriangles(np.asarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def _coal_convex(vertices: np.ndarray) -> coal.ConvexBase:
    bvh = _coal_mesh(vertices, ConvexHull(vertices).simplices)
    bvh.buildConvexHull(True, "Qt")
    return bvh.convex


def convex_hull_geometry(vertices: np.ndarray) -> coal.ConvexBase:
    """coal's convex hull of the points (k, 3) (m)."""
    return _coal_convex(vertices)


def coal_geometry(shape: ShapeDescription) -> coal.CollisionGeometry:
    """The coal geometry of ``shape`` (a convex shape becomes coal's convex hull of its vertices)."""
    return build_geometry(shape, coal, _coal_convex, _coal_mesh)


def describe_coal_geometry(geo: coal.CollisionGeometry, what: str) -> ShapeDescription:
    """The plain description of a coal geometry (a mesh's faces are read one triangle at a time: slow for
    large meshes).

    Args:
        geo: a coal box, cylinder, capsule, sphere, BVH model or convex shape.
        what: the geometry's name, for error messages.

    Raises:
        PlanningError: another kind of coal geometry.
    """
    if isinstance(geo, coal.Box):
        return ShapeDescription(kind="box", size=tuple(2 * np.asarray(geo.halfSide)), vertices=None, faces=None)
    if isinstance(geo, coal.Cylinder):
        return ShapeDescription(kind="cylinder", size=(geo.radius, 2 * geo.halfLength), vertices=None, faces=None)
    if isinstance(geo, coal.Capsule):
        return ShapeDescription(kind="capsule", size=(geo.radius, 2 * geo.halfLength), vertices=None, faces=None)
    if isinstance(geo, coal.Sphere):
        return ShapeDescription(kind="sphere", size=(geo.radius,), vertices=None, faces=None)
    if isinstance(geo, coal.BVHModelBase):
        v = np.array(geo.vertices(), dtype=float)
        tris = np.array([[t[0], t[1], t[2]] for t in (geo.tri_indices(k) for k in range(geo.num_tris))])
        return ShapeDescription(kind="mesh", size=(), vertices=v, faces=tris)
    if isinstance(geo, coal.ConvexBase):
        return ShapeDescription(kind="convex", size=(), vertices=np.array(geo.points(), dtype=float), faces=None)
    raise PlanningError(f"unsupported robot geometry {type(geo).__name__} in {what}")


def bounding_sphere(shape: ShapeDescription) -> tuple[np.ndarray, float]:
    """Centre (3,) in the shape frame and radius (m) of a sphere enclosing ``shape``."""
    kind, size, vertices = shape.kind, shape.size, shape.vertices
    if kind == "box":
        return np.zeros(3), float(np.linalg.norm(np.asarray(size) / 2))
    if kind in ("cylinder", "capsule"):
        extra = size[0] if kind == "capsule" else 0.0
        return np.zeros(3), float(np.hypot(size[0], size[1] / 2) + extra)
    if kind == "sphere":
        return np.zeros(3), float(size[0])
    v = np.asarray(vertices, dtype=float)
    c = (v.min(axis=0) + v.max(axis=0)) / 2
    return c, float(np.max(np.linalg.norm(v - c, axis=1)))
