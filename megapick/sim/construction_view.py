"""Pictures of a construction: its design beside what was built, rendered from the same viewpoint.

The design is rendered in a cell of its own, its bricks spawned at their design poses; the built structure is
the run's cell as it stands. Both views look at the construction's centre from the front of the table
(``EYE_OFFSET``), noise-free, with the arm at its homing configuration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from megapick.model.catalog import CATALOG
from megapick.model.design import Design
from megapick.model.geometry import rot_z
from megapick.model.scenario import BlockPlacement, CameraSpec
from megapick.model.workcell import HOME_Q, TABLE_TOP_Z
from megapick.sim.camera import CameraModel, SimCamera, look_at
from megapick.sim.cell import Cell

#: The views' eye, from the construction's centre (m): in front of the table, above it.
EYE_OFFSET = (0.14, 0.55, 0.40)
HFOV = math.radians(40.0)


def _view(cell: Cell, centre: np.ndarray, width: int, height: int) -> np.ndarray:
    target = centre + np.array([0.0, 0.0, 0.04])
    model = CameraModel.from_fov(width, height, HFOV, look_at(centre + np.asarray(EYE_OFFSET), target))
    cam = SimCamera(cell.client, cell.camera.spec, np.random.default_rng(0), model=model)
    cell.reset_arm(np.asarray(HOME_Q, dtype=float))
    return cam.render(tiled=False)[0]


def design_centre(design: Design) -> np.ndarray:
    """(3,) world centre of the construction's footprint on the table (m)."""
    pts = np.vstack([design.footprint(b) for b in design.bricks])
    c = (pts.min(axis=0) + pts.max(axis=0)) / 2
    return np.array([c[0], c[1], TABLE_TOP_Z])


def render_design(design: Design, camera: CameraSpec, width: int = 640, height: int = 480) -> np.ndarray:
    """The design's bricks at their design poses, rendered in a cell of their own: (H, W, 3) uint8."""
    cell = Cell(camera=camera, seed=0)
    try:
        for b in design.bricks:
            pos, yaw = design.pose(b)
            cls = CATALOG[b.cls]
            color = b.color if b.color is not None else tuple(float(v) for v in cls.color)
            cell.add_block(
                BlockPlacement(
                    id=b.id, cls=b.cls, position=pos, rotation=rot_z(yaw), yaw=yaw, resting="upright", color=color
                )
            )
        return _view(cell, design_centre(design), width, height)
    finally:
        cell.close()


def render_built(cell: Cell, design: Design, width: int = 640, height: int = 480) -> np.ndarray:
    """The run's cell as it stands, seen like :func:`render_design` (the arm moved to its homing configuration,
    so call this when the run is over): (H, W, 3) uint8."""
    return _view(cell, design_centre(design), width, height)


def side_by_side(panels: Sequence[tuple[np.ndarray, str]], footer: str = "") -> np.ndarray:
    """The panels in a row, each titled, with a footer line (RGB uint8)."""
    bar = 34
    out = []
    for img, title in panels:
        h, w = img.shape[:2]
        canvas = np.full((h + bar, w, 3), 255, dtype=np.uint8)
        canvas[bar:] = img
        cv2.putText(canvas, title, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.65, (20, 20, 20), 2, cv2.LINE_AA)
        out.append(canvas)
    row = np.hstack(out)
    if footer:
        strip = np.full((26, row.shape[1], 3), 255, dtype=np.uint8)
        cv2.putText(strip, footer, (10, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (60, 60, 60), 1, cv2.LINE_AA)
        row = np.vstack([row, strip])
    return row
