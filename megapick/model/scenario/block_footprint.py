"""A block of the catalog resting on the table: its pose and the footprint of its bounding box.

The polygon work itself (convex hull) is :mod:`megapick.model.geometry`'s; this module only turns a
block class and a pose into the points it covers.
"""

from __future__ import annotations

import numpy as np

from megapick.model import catalog
from megapick.model.geometry import convex_hull


def resting_names(cls: catalog.BlockClass) -> tuple[str, ...]:
    """The names of the class's stable resting poses, in the catalog's order."""
    return tuple(p.name for p in cls.resting_poses)


def block_pose(cls: catalog.BlockClass, x: float, y: float, yaw: float, resting: str) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) and rotation (3, 3) world <- block resting on the table top, footprint centred on (x, y)."""
    p, R = catalog.block_pose(cls, x, y, yaw, resting)
    return np.asarray(p, dtype=float), np.asarray(R, dtype=float)


def box_corners(cls: catalog.BlockClass) -> np.ndarray:
    """(8, 3) corners of the class's bounding box in the block frame (m; the origin at the bottom-face centre)."""
    sx, sy, sz = cls.size
    return np.array([(ax * sx / 2, ay * sy / 2, z) for ax in (-1, 1) for ay in (-1, 1) for z in (0.0, sz)])


def bounding_box_footprint(cls: catalog.BlockClass, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(k, 2) convex polygon (counter-clockwise) of the bounding box seen from above (m, world).

    Args:
        cls: the block class.
        position: (3,) world position of the block-frame origin (m).
        rotation: (3, 3) world <- block.
    """
    pts = (np.asarray(position)[None, :] + box_corners(cls) @ np.asarray(rotation).T)[:, :2]
    return convex_hull(pts)
