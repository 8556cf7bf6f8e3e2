"""One detection's fit as plain values, made by the estimator and run in any process."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.pose.detection import Detection

CONFIRM_QUICK_MARGIN = 0.05  # a weak detection's one-hypothesis fit may fall this far short of confirm_iou


@dataclass(frozen=True)
class PoseTask:
    """One detection's fit, made by :meth:`PoseEstimator.tasks` and run by :meth:`PoseEstimator.fit`.

    It holds only numpy arrays and plain values (it may be fitted in another process, see
    :mod:`perception.worker`).

    Attributes:
        index: the detection's position in the list given to :meth:`PoseEstimator.tasks`.
        det: the detection.
        window: its padded box (u0, v0, u1, v1) in pixels; None when the box is outside the image.
        owned: (v1 - v0, u1 - u0) bool: the window's pixels the detection owns (nearest box centre).
        points: (v1 - v0, u1 - u0, 3) world points of the window, or None when ``depth`` is given.
        depth: (v1 - v0, u1 - u0) z-depth of the window (m), back-projected by the fit.
        mask: a segmenter's mask on the window, or None (the pixels come from the depth).
        camera: the ``perception.camera.CameraModel`` of the image.
        table_z: height of the table plane (m).
        names: the order of the detection's ``class_probs``.
        confirm_iou: None for a detection to fit; a number for a weak one, which is kept (status
            ``OK``) only when its fit reaches this silhouette IoU. It is first fitted with its best
            hypothesis only (quick), and fitted in full when that comes within
            :data:`CONFIRM_QUICK_MARGIN` of ``confirm_iou``; otherwise the status is ``NOT_CONFIRMED``.
    """

    index: int
    det: Detection
    window: tuple[int, int, int, int] | None
    owned: np.ndarray | None
    points: np.ndarray | None
    depth: np.ndarray | None
    mask: np.ndarray | None
    camera: object
    table_z: float
    names: tuple[str, ...]
    confirm_iou: float | None = None
