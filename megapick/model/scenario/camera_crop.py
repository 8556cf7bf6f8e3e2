"""The crop of the camera's full image that sees the table top (a scenario camera's ``region: table``)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from megapick.model import workcell
from megapick.model.scenario.table import TABLE_X, TABLE_Y

# Height band (m above the table top) that the "table" camera region must see: blocks and short towers.
_TABLE_REGION_HEIGHT = 0.12
_TABLE_REGION_MARGIN = 8  # px


def table_region(
    width: int = workcell.CAMERA_WIDTH,
    height: int = workcell.CAMERA_HEIGHT,
    hfov: float = workcell.CAMERA_HFOV,
    position: Sequence[float] = workcell.CAMERA_POSITION,
    rotation: np.ndarray | None = None,
) -> tuple[int, int, int, int]:
    """The crop ``(u0, v0, u1, v1)`` (``u1``, ``v1`` exclusive) of a full sensor image that sees the table.

    The table top's corners at z = 0.87 and 0.12 m above are projected with a centred pinhole
    (``fx = fy = (width / 2) / tan(hfov / 2)``, principal point ``((W - 1) / 2, (H - 1) / 2)``, as
    ``perception.camera.CameraModel.from_fov``), their bounding box gets a margin of 8 px and is
    clipped to the image.

    Args:
        width, height: full sensor resolution (px).
        hfov: horizontal field of view of the full image (rad).
        position: (3,) optical centre in the world (m).
        rotation: (3, 3) world <- optical frame (z forward, x right, y down); None: the work cell's camera.

    Returns:
        The crop in pixels of the full image; the whole image when part of the table is behind the camera.
    """
    R = workcell.camera_rotation() if rotation is None else np.asarray(rotation, dtype=float)
    t = np.asarray(position, dtype=float)
    fx = (width / 2.0) / math.tan(hfov / 2.0)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    z0 = workcell.TABLE_TOP_Z
    pts = np.array([(x, y, z) for x in TABLE_X for y in TABLE_Y for z in (z0, z0 + _TABLE_REGION_HEIGHT)], dtype=float)
    pc = (pts - t) @ R  # optical-frame coordinates, rows
    front = pc[:, 2] > 1e-6
    if not np.all(front):
        return (0, 0, int(width), int(height))  # the table is partly behind the camera: use everything
    u = fx * pc[:, 0] / pc[:, 2] + cx
    v = fx * pc[:, 1] / pc[:, 2] + cy
    m = _TABLE_REGION_MARGIN
    u0 = int(np.clip(math.floor(u.min() - m), 0, width - 1))
    v0 = int(np.clip(math.floor(v.min() - m), 0, height - 1))
    u1 = int(np.clip(math.ceil(u.max() + m) + 1, u0 + 1, width))
    v1 = int(np.clip(math.ceil(v.max() + m) + 1, v0 + 1, height))
    return (u0, v0, u1, v1)
