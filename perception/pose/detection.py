"""A detection as the pose fit reads it: any detection-like object, and its plain-values copy."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class DetectionLike(Protocol):
    """What pose estimation reads from a detection (a :class:`Detection` is one)."""

    box: tuple[float, float, float, float]
    cls: str
    score: float
    class_probs: np.ndarray
    face_probs: np.ndarray
    # optional: ``up_dir`` (2,), the image direction of a lying block's studs (see perception.classifier)


@dataclass(frozen=True)
class Detection:
    """One detected block (what :mod:`perception.detector` returns and pose estimation reads; plain
    values, so that a :class:`PoseTask` holding one can be fitted in a process without torch).

    Attributes:
        box: (u0, v0, u1, v1) pixels of the input image.
        cls: most likely class.
        score: detection score in [0, 1] (the detector's heatmap peak value).
        class_probs: (C,) class probabilities, in the detector's class order.
        face_probs: (3,) probabilities of ``FACE_GROUPS``.
        up_dir: (2,) image direction of a lying block's studs, or None (the detector does not
            predict it; the crop classifier of ``perception.classifier`` fills it in).
    """

    box: tuple[float, float, float, float]
    cls: str
    score: float
    class_probs: np.ndarray
    face_probs: np.ndarray
    up_dir: np.ndarray | None = None

    @classmethod
    def of(cls, det: DetectionLike) -> Detection:
        """A :class:`Detection` with the fields of any detection-like object."""
        if isinstance(det, Detection):
            return det
        up = getattr(det, "up_dir", None)  # optional in DetectionLike: a caller's own type may lack it
        return cls(
            box=tuple(float(b) for b in det.box),
            cls=str(det.cls),
            score=float(det.score),
            class_probs=np.asarray(det.class_probs, dtype=float),
            face_probs=np.asarray(det.face_probs, dtype=float),
            up_dir=None if up is None else np.asarray(up, dtype=float),
        )
