"""The pose of one detected block, or why there is none."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np


class PoseStatus(Enum):
    OK = "ok"
    TOO_FEW_POINTS = "too_few_points"
    NOT_CONFIRMED = "not_confirmed"  # a weak detection whose fit did not confirm it (see PoseTask)


@dataclass(frozen=True)
class PoseResult:
    """Pose of one detected block.

    Attributes:
        status: ``OK`` or why there is no pose.
        cls: class name after the dimension check (the detector's if there is no pose).
        detector_cls: the detector's class.
        score: detection score in [0, 1].
        position: (3,) block-frame origin (centre of the block's bottom face), world (m).
        center: (3,) ground point under the centre of the block's box, world (m).
        yaw: yaw (rad) in [-pi, pi), world <- block = Rz(yaw) @ resting rotation.
        resting: resting pose name.
        box: detection box (u0, v0, u1, v1) in pixels.
        height: measured height of the top above the table (m).
        footprint: measured (long, short) footprint extents (m).
        iou: silhouette overlap of the fitted box (0..1).
        n_pixels: block pixels used.
        reason: human-readable note.
    """

    status: PoseStatus
    cls: str
    detector_cls: str
    score: float
    position: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    center: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    yaw: float = float("nan")
    resting: str = "upright"
    box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    height: float = float("nan")
    footprint: tuple[float, float] = (float("nan"), float("nan"))
    iou: float = 0.0
    n_pixels: int = 0
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status is PoseStatus.OK
