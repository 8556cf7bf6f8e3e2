"""Boxes around the perception step's blocks in its camera frame, for the run video's inset.

Every block perception reported (the oracle's true blocks, or the detector's estimates) is a
pose: its class's bounding box, turned by its resting pose and yaw and placed at its position,
is projected into the frame, and the image rectangle around the projection is the block's box.
With the detector this shows where the estimated pose puts the block, the quantity the robot
acts on; the label is the class perception gave it, with the detector's score.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from megapick.model.catalog import CATALOG, bounding_box
from megapick.model.detected_block import DetectedBlock
from megapick.model.geometry import rot_z
from megapick.sim.video import InsetBox
from perception.camera import CameraModel


def block_corners(block: DetectedBlock) -> np.ndarray:
    """World corners (8, 3) of a reported block's bounding box (m).

    The rotation is ``Rz(yaw) @ resting rotation`` (:func:`megapick.model.detected_block.resting_from_rotation`);
    a resting pose the class does not have (``"tilted"``) is taken as upright.
    """
    cls = CATALOG[block.cls]
    rotations = {pose.name: pose.rotation for pose in cls.resting_poses}
    R = rot_z(block.yaw) @ np.asarray(rotations.get(block.resting, np.eye(3)), dtype=float)
    lo, hi = bounding_box(cls)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return corners @ R.T + np.asarray(block.position, dtype=float)


def detection_boxes(
    blocks: Sequence[DetectedBlock], camera: CameraModel, *, scores: bool, handled: DetectedBlock | None = None
) -> list[InsetBox]:
    """Image boxes of reported blocks in a camera frame.

    Args:
        blocks: the blocks of one perception step.
        camera: the model of the frame they were seen in.
        scores: add each block's confidence to its label (the detector's).
        handled: the block the run handles next (its box is flagged), if any.

    Returns:
        One box per block that lies in front of the camera and overlaps the image, clipped to the
        image, in pixel edges as the detector's boxes (``u0, v0, u1, v1``; pixel ``i`` spans ``[i, i + 1)``).
    """
    out = []
    for block in blocks:
        uv, z = camera.project(block_corners(block))
        if np.any(z <= 0):
            continue
        u0, v0 = np.clip(uv.min(axis=0) + 0.5, 0.0, [camera.width, camera.height])  # centres -> pixel edges
        u1, v1 = np.clip(uv.max(axis=0) + 0.5, 0.0, [camera.width, camera.height])
        if u1 <= u0 or v1 <= v0:
            continue
        label = f"{block.cls} {block.confidence:.2f}" if scores else block.cls
        out.append(InsetBox(box=(float(u0), float(v0), float(u1), float(v1)), label=label, handled=block is handled))
    return out
