"""Where a block knocked over comes to rest: the ``knock_over`` fault of a run.

A neighbour of the block the arm approaches tips a quarter turn about one of its bottom edges, onto a face
next to the one it stood on, and comes to rest there if that pose is stable: at about the spot where it stood
(its footprint keeps its centre, its yaw is drawn), clear of the other blocks and on the table. A block with no
stable pose a quarter turn away (a low 1xN plate, whose sides do not hold it) rocks back onto the face it stood
on: nothing changes. The pose is chosen here; the cell puts the block there and physics lets it settle.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from megapick.model.catalog import CATALOG, block_pose
from megapick.model.detected_block import resting_from_rotation
from megapick.model.scenario.block_footprint import bounding_box_footprint

GAP = 0.005  # m: the fallen block's footprint keeps at least this far from every other block's
EDGE = 0.01  # m: ... and this far inside the table's area
LIFT = 0.001  # m: put down this far above the table, so that it settles onto it

_SIDES = ("side_x_pos", "side_x_neg", "side_y_pos", "side_y_neg")
#: the resting poses a quarter turn away from each: the faces next to the one on the table
QUARTER_TURN = {
    "upright": _SIDES,
    "upside_down": _SIDES,
    "side_x_pos": ("upright", "upside_down", "side_y_pos", "side_y_neg"),
    "side_x_neg": ("upright", "upside_down", "side_y_pos", "side_y_neg"),
    "side_y_pos": ("upright", "upside_down", "side_x_pos", "side_x_neg"),
    "side_y_neg": ("upright", "upside_down", "side_x_pos", "side_x_neg"),
}


def footprint(cls_name: str, position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The world x, y bounds (lo (2,), hi (2,)) of a block's footprint at a pose (m): those of its bounding box
    seen from above (``bounding_box_footprint``)."""
    poly = bounding_box_footprint(CATALOG[cls_name], np.asarray(position, dtype=float), np.asarray(rotation))
    return poly.min(axis=0), poly.max(axis=0)


def _apart(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], gap: float) -> bool:
    return bool(np.any(a[0] > b[1] + gap) or np.any(b[0] > a[1] + gap))


def knocked_over_pose(
    cls_name: str,
    position: np.ndarray,
    rotation: np.ndarray,
    others: Sequence[tuple[np.ndarray, np.ndarray]],
    area: tuple[tuple[float, float], tuple[float, float]],
    surface_z: float,
    draw: Callable[[float, float], float],
) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The pose a block at ``position`` (3,), ``rotation`` (3, 3) falls into when knocked over: a stable pose a
    quarter turn from the one it rests in (:data:`QUARTER_TURN`).

    Args:
        cls_name: its class.
        position, rotation: where it stands now (block frame, world).
        others: footprints (:func:`footprint`) of every other block, to keep clear of.
        area: the table's (x range, y range) where a block may lie (m).
        surface_z: the table top (m).
        draw: a uniform draw in [lo, hi) from the faults' random stream.

    Returns:
        (position (3,), rotation (3, 3), resting pose name), or None when no stable pose is a quarter turn away
        (or it rests in none of its stable poses) or none of them fits there.
    """
    now, _ = resting_from_rotation(cls_name, rotation)
    cls = CATALOG[cls_name]
    poses = [p.name for p in cls.resting_poses if p.name in QUARTER_TURN.get(now, ())]
    if not poses:
        return None
    lo, hi = footprint(cls_name, position, rotation)
    cx, cy = (lo + hi) / 2
    first = int(draw(0.0, float(len(poses)))) % len(poses)
    yaw = draw(0.0, 2.0 * np.pi)
    (x0, x1), (y0, y1) = area
    for k in range(len(poses)):
        name = poses[(first + k) % len(poses)]
        p, R = block_pose(cls, float(cx), float(cy), yaw, name, surface_z)
        box = footprint(cls_name, p, R)
        inside = box[0][0] >= x0 + EDGE and box[1][0] <= x1 - EDGE and box[0][1] >= y0 + EDGE and box[1][1] <= y1 - EDGE
        if inside and all(_apart(box, o, GAP) for o in others):
            return p + np.array([0.0, 0.0, LIFT]), R, name
    return None
