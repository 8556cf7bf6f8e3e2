"""The resting shapes of the block classes as the pose fit sees them.

A block resting in a pose occupies an axis-aligned box (before yaw) of footprint ``(fx, fy)`` and
height ``h``; its frame origin (the centre of its bottom face) sits at ``origin_offset`` from the box's
ground-centre, before yaw. The silhouette model of a shape is a union of convex pieces in the same
frame (the box itself when none are given).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from perception.errors import PerceptionError

FACE_GROUPS = ("upright", "upside_down", "side")
RESTING_NAMES = ("upright", "upside_down", "side_x_pos", "side_x_neg", "side_y_pos", "side_y_neg")


def face_group(resting: str) -> str:
    """``"upright"``, ``"upside_down"`` or ``"side"`` for a resting pose name."""
    if resting in ("upright", "upside_down"):
        return resting
    if resting.startswith("side"):
        return "side"
    raise PerceptionError(f"unknown resting pose {resting!r}; known: {', '.join(RESTING_NAMES)}")


@dataclass(frozen=True, eq=False)
class RestShape:
    """The box a block occupies in one resting pose, before yaw about the world z.

    Attributes:
        name: resting pose name (``"upright"``, ``"side_x_pos"``, ...).
        footprint: (fx, fy) extents along the world x and y before yaw (m).
        height: top of the box above the supporting surface (m).
        origin_offset: (3,) block-frame origin minus the box's ground-centre, before yaw (m).
        pieces: convex pieces of the block's silhouette model, each (k, 3) vertices relative to the
            box's ground-centre before yaw (m); empty: the box itself.
    """

    name: str
    footprint: tuple[float, float]
    height: float
    origin_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pieces: tuple[np.ndarray, ...] = ()

    def model_pieces(self) -> tuple[np.ndarray, ...]:
        """The silhouette model's convex pieces ((k, 3) each; the box when none were given)."""
        if self.pieces:
            return self.pieces
        fx, fy = self.footprint
        box = np.array([[sx * fx / 2, sy * fy / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, self.height)])
        return (box,)

    @property
    def group(self) -> str:
        return face_group(self.name)

    @property
    def off_centre(self) -> bool:
        """The origin (bottom-face centre) is off the footprint's centre: a block lying on a side, whose
        half turn is another pose."""
        return float(np.linalg.norm(self.origin_offset[:2])) > 1e-4

    def yaw_for_long_axis(self, long_yaw: float) -> float:
        """The yaw (rad) that lays the footprint's long side along the direction ``long_yaw`` (rad)."""
        return long_yaw - (math.pi / 2 if self.footprint[0] < self.footprint[1] else 0.0)

    def long_axis_of_yaw(self, yaw: float) -> float:
        """The direction (rad) of the footprint's long side at ``yaw`` (rad); the inverse of
        :meth:`yaw_for_long_axis`."""
        return yaw + (math.pi / 2 if self.footprint[0] < self.footprint[1] else 0.0)


# the default resting rotations, exact: quarter and half turns about the block's x and y axes
_DEFAULT_REST = {
    "upright": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    "upside_down": ((1, 0, 0), (0, -1, 0), (0, 0, -1)),  # half turn about x
    "side_x_pos": ((0, 0, 1), (0, 1, 0), (-1, 0, 0)),  # quarter turn about y: block +x -> world -z
    "side_x_neg": ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
    "side_y_pos": ((1, 0, 0), (0, 0, 1), (0, -1, 0)),  # quarter turn about -x: block +y -> world -z
    "side_y_neg": ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
}


def default_rest_rotation(name: str) -> np.ndarray:
    """Surface <- block rotation (3, 3) of a resting pose, in this module's default convention.

    ``side_x_pos`` lies on its +x face (block +x points down), ``side_y_neg`` on its -y face, and so on;
    ``upside_down`` is a half turn about the block x axis. The catalog may use other rotations: pass
    its shapes through :func:`rest_shape_from_rotation` then.
    """
    if name not in _DEFAULT_REST:
        raise PerceptionError(f"unknown resting pose {name!r}; known: {', '.join(_DEFAULT_REST)}")
    return np.array(_DEFAULT_REST[name], dtype=float)


def rest_shape_from_rotation(
    name: str, dims: Sequence[float], rotation: np.ndarray, pieces: Sequence[np.ndarray] = ()
) -> RestShape:
    """The resting box of a block of bounding box ``dims`` (x, y, z) (m; origin at the centre of the
    bottom face) turned by ``rotation`` (3, 3) surface <- block and set down on the surface.

    ``pieces``: optional convex pieces of the block's shape, (k, 3) vertices in the block frame each;
    they are turned and moved into the shape's frame (relative to the ground-centre)."""
    X, Y, Z = (float(d) for d in dims)
    R = np.asarray(rotation, dtype=float)
    corners = np.array([[sx * X / 2, sy * Y / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, Z)])
    w = corners @ R.T
    lo, hi = w.min(axis=0), w.max(axis=0)
    ground_centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return RestShape(
        name=name,
        footprint=(float(hi[0] - lo[0]), float(hi[1] - lo[1])),
        height=float(hi[2] - lo[2]),
        origin_offset=tuple(float(v) for v in (-ground_centre)),
        pieces=tuple(np.asarray(pc, dtype=float) @ R.T - ground_centre for pc in pieces),
    )


def default_rest_shapes(
    class_dims: Mapping[str, Sequence[float]], rests: Sequence[str] = ("upright", "upside_down", "side_x_pos")
) -> dict[str, tuple[RestShape, ...]]:
    """Resting shapes of every class from its bounding box alone (default rotations, see
    :func:`default_rest_rotation`)."""
    out = {}
    for name, dims in class_dims.items():
        if len(dims) != 3 or not all(float(d) > 0 for d in dims):
            raise PerceptionError(f"class {name!r}: dims must be three positive sizes (m), got {dims}")
        out[name] = tuple(rest_shape_from_rotation(r, dims, default_rest_rotation(r)) for r in rests)
    return out
