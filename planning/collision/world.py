"""The collision world: named obstacle shapes with world poses, and the shapes of objects held by the tool.

Plain data (numpy only): the application describes its obstacles here and the checker turns them into
backend geometry. Shape kinds and their sizes (m):

- ``"box"``: (x, y, z) full sizes, centred at the pose;
- ``"cylinder"``: (radius, length) along the pose's z, centred at its origin;
- ``"sphere"``: (radius,);
- ``"mesh"``: () with vertices (k, 3) and triangle faces (m, 3);
- ``"convex"``: () with vertices (k >= 4, 3), of which the convex hull is the shape.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planning.errors import PlanningError

__all__ = ["KINDS", "AttachedShape", "CollisionWorld", "WorldObject", "validated_pose", "validated_size"]

KINDS = ("box", "cylinder", "sphere", "mesh", "convex")
_SIZE_COUNT = {"box": 3, "cylinder": 2, "sphere": 1, "mesh": 0, "convex": 0}


def validated_pose(pose: np.ndarray | None, what: str) -> np.ndarray:
    """A shape pose checked to be a finite rigid transform.

    Args:
        pose: (4, 4) homogeneous transform (world or frame <- shape), or None for the identity.
        what: the shape's name, for error messages.

    Returns:
        The (4, 4) float pose.

    Raises:
        PlanningError: the pose is not a finite (4, 4) matrix or its rotation is not a rotation.
    """
    T = np.eye(4) if pose is None else np.asarray(pose, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise PlanningError(f"{what}: pose must be a finite (4, 4) matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise PlanningError(f"{what}: pose rotation is not a rotation matrix: {R.tolist()}")
    return T


def validated_size(kind: str, size: Sequence[float], what: str) -> tuple[float, ...]:
    """The sizes (m) of a shape of ``kind``, checked for their count and sign.

    Args:
        kind: one of :data:`KINDS`.
        size: the sizes listed in the module docstring for that kind.
        what: the shape's name, for error messages.

    Returns:
        The sizes as a tuple of floats.

    Raises:
        PlanningError: unknown kind, wrong number of sizes, or a size that is not finite and positive.
    """
    s = tuple(float(x) for x in size)
    if kind not in _SIZE_COUNT:
        raise PlanningError(f"{what}: unknown shape kind '{kind}'; known: {KINDS}")
    if len(s) != _SIZE_COUNT[kind] or not all(np.isfinite(x) and x > 0 for x in s):
        raise PlanningError(f"{what}: {kind} needs {_SIZE_COUNT[kind]} positive sizes, got {size}")
    return s


@dataclass(frozen=True)
class WorldObject:
    """One obstacle shape.

    Attributes:
        name: unique name (reported in colliding pairs).
        kind: "box" | "cylinder" | "sphere" | "mesh" | "convex".
        size: box (x, y, z) full sizes; cylinder (radius, length) along its z; sphere (radius,); () otherwise (m).
        pose: (4, 4) world <- shape (shape centre).
        vertices: (k, 3) for mesh / convex, in the shape frame.
        faces: (m, 3) triangle indices for mesh.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    pose: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


@dataclass(frozen=True)
class AttachedShape:
    """One shape of an object held by the tool: kind, size (as in WorldObject), pose in the tool frame."""

    kind: str
    size: tuple[float, ...]
    pose: np.ndarray
    vertices: np.ndarray | None = None


class CollisionWorld:
    """Named obstacle shapes with world poses (metres)."""

    def __init__(self) -> None:
        self._objects: dict[str, WorldObject] = {}
        self.version = 0  # bumped on every change; checkers rebuild when it moves

    def _add(self, obj: WorldObject) -> None:
        if not obj.name:
            raise PlanningError("obstacle name must not be empty")
        if obj.name in self._objects:
            raise PlanningError(f"obstacle '{obj.name}' already exists")
        self._objects[obj.name] = obj
        self.version += 1

    def add_box(self, name: str, size: Sequence[float], pose: np.ndarray | None = None) -> None:
        """A box of full sizes ``size`` (3,) (m) centred at ``pose`` (4, 4)."""
        self._add(
            WorldObject(name=name, kind="box", size=validated_size("box", size, name), pose=validated_pose(pose, name))
        )

    def add_cylinder(self, name: str, radius: float, length: float, pose: np.ndarray | None = None) -> None:
        """A cylinder of ``radius`` and ``length`` (m) along the z of ``pose``, centred at its origin."""
        size = validated_size("cylinder", (radius, length), name)
        self._add(WorldObject(name=name, kind="cylinder", size=size, pose=validated_pose(pose, name)))

    def add_sphere(self, name: str, radius: float, pose: np.ndarray | None = None) -> None:
        """A sphere of ``radius`` (m) centred at ``pose``."""
        size = validated_size("sphere", (radius,), name)
        self._add(WorldObject(name=name, kind="sphere", size=size, pose=validated_pose(pose, name)))

    def add_mesh(self, name: str, vertices: np.ndarray, faces: np.ndarray, pose: np.ndarray | None = None) -> None:
        """A triangle mesh: ``vertices`` (k, 3) in the mesh frame, ``faces`` (m, 3) indices."""
        v = np.asarray(vertices, dtype=float)
        f = np.asarray(faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise PlanningError(f"{name}: vertices must be a finite (k >= 3, 3) array, got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1 or f.min() < 0 or f.max() >= v.shape[0]:
            raise PlanningError(f"{name}: faces must be (m, 3) indices into {v.shape[0]} vertices, got {f.shape}")
        self._add(
            WorldObject(
                name=name, kind="mesh", size=(), pose=validated_pose(pose, name), vertices=v.copy(), faces=f.copy()
            )
        )

    def add_convex(self, name: str, vertices: np.ndarray, pose: np.ndarray | None = None) -> None:
        """The convex hull of ``vertices`` (k >= 4, 3) given in the shape frame."""
        v = np.asarray(vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
            raise PlanningError(f"{name}: convex vertices must be a finite (k >= 4, 3) array, got {v.shape}")
        self._add(WorldObject(name=name, kind="convex", size=(), pose=validated_pose(pose, name), vertices=v.copy()))

    def remove(self, name: str) -> None:
        """Remove obstacle ``name``; raises PlanningError when there is none of that name."""
        if name not in self._objects:
            raise PlanningError(f"no obstacle '{name}'; known: {sorted(self._objects)}")
        del self._objects[name]
        self.version += 1

    def names(self) -> list[str]:
        """Obstacle names in the order they were added."""
        return list(self._objects)

    def objects(self) -> list[WorldObject]:
        """Obstacles in the order they were added."""
        return list(self._objects.values())

    def __len__(self) -> int:
        return len(self._objects)

    def __contains__(self, name: object) -> bool:
        return name in self._objects
