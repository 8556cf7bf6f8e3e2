"""A block as perception reports it, and how a resting pose is read back from a rotation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from megapick.model.catalog import CATALOG, RESTING_NAMES, resting_rotation
from megapick.model.geometry import rot_z, yaw_of


@dataclass(frozen=True, eq=False)
class DetectedBlock:
    """One block as perception reports it.

    Attributes:
        id: block id the robot uses (the true id in oracle mode; ``None`` from the detector).
        cls: class name (one of ``CATALOG``).
        position: (3,) centre of the bottom face, world frame (m).
        yaw: rotation about the world z (rad), of the block frame after its resting rotation.
        resting: resting pose name (``"upright"``, ``"upside_down"``, ``"side_x_pos"``, ...).
        confidence: detection score in [0, 1] (1 for the oracle).
        source_id: id of the true block it corresponds to (bookkeeping for KPIs), or ``None``.

    Two detections are equal only when they are the same object (``eq=False``): a detection is an
    observation, not a value, and its position is an array.
    """

    id: str | None
    cls: str
    position: np.ndarray
    yaw: float
    resting: str = "upright"
    confidence: float = 1.0
    source_id: str | None = None

    @property
    def key(self) -> str:
        """A stable name for logs and records: the id, else the source id, else the class and position."""
        if self.id is not None:
            return self.id
        if self.source_id is not None:
            return self.source_id
        x, y, _ = self.position
        return f"{self.cls}@{x:.3f},{y:.3f}"

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) world <- block: the yaw about the world z after the resting rotation; the yaw alone for a
        pose that is none of ``RESTING_NAMES`` (``"tilted"``: perception could not name it)."""
        if self.resting in RESTING_NAMES:
            return rot_z(float(self.yaw)) @ resting_rotation(self.resting)
        return rot_z(float(self.yaw))


def resting_from_rotation(cls_name: str, rotation: np.ndarray) -> tuple[str, float]:
    """Recover the resting pose name and yaw from a world <- block rotation.

    Uses the catalog's resting poses when they are available (world <- block = Rz(yaw) @ pose.rotation);
    otherwise tells upright from upside down by the block's z axis and calls anything else ``"tilted"``.

    Returns:
        (resting pose name, yaw in rad).
    """
    R = np.asarray(rotation, dtype=float)
    up_in_block = R.T @ np.array([0.0, 0.0, 1.0])
    cls = CATALOG.get(cls_name)
    poses = cls.resting_poses if cls is not None else None
    if poses:
        best, best_dot = None, -2.0
        for pose in poses:
            u = np.asarray(pose.rotation, dtype=float).T @ np.array([0.0, 0.0, 1.0])
            d = float(u @ up_in_block)
            if d > best_dot:
                best, best_dot = pose, d
        if best is not None and best_dot > np.cos(np.radians(20)):
            M = R @ np.asarray(best.rotation, dtype=float).T
            return best.name, float(np.arctan2(M[1, 0], M[0, 0]))
        return "tilted", yaw_of(R)
    if up_in_block[2] > np.cos(np.radians(20)):
        return "upright", yaw_of(R)
    if up_in_block[2] < -np.cos(np.radians(20)):
        return "upside_down", yaw_of(R)
    return "tilted", yaw_of(R)
