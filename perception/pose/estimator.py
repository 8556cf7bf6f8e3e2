"""The pose estimator: detections + depth -> one pose fit per detection -> merged block poses.

The fit of one detection goes in steps: its block pixels (:mod:`perception.pose.block_pixels`), their
measurement (:mod:`perception.pose.measurement`), the ranked hypotheses of class and resting shape
(:mod:`perception.pose.hypotheses`), the silhouette fit of those that look alike to the depth
(:mod:`perception.pose.silhouette_fit`), and the pose of the best fit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from perception.camera import CameraModel
from perception.errors import PerceptionError
from perception.pose.angles import wrap_angle
from perception.pose.block_pixels import BlockPixels, find_block_pixels, runs_into_occluder
from perception.pose.config import PoseConfig
from perception.pose.detection import Detection, DetectionLike
from perception.pose.hypotheses import (
    Hypothesis,
    HypothesisTable,
    ScoredFit,
    alike_hypotheses,
    choose_fit,
    larger_rival,
)
from perception.pose.mask_patch import MaskPatch
from perception.pose.measurement import Measurement, measure_footprint, top_height
from perception.pose.rest_shape import RestShape
from perception.pose.result import PoseResult, PoseStatus
from perception.pose.silhouette_fit import FitPixels, ShapeFit, camera_terms, fit_shapes, sample_pixels
from perception.pose.symmetry import _asymmetric, footprint_period
from perception.pose.task import CONFIRM_QUICK_MARGIN, PoseTask


def _window_points(task: PoseTask) -> np.ndarray:
    """(h, w, 3) world points of a task's window (m): its points, or its depth back-projected."""
    if task.points is not None:
        return np.asarray(task.points, dtype=float)
    u0, v0, u1, v1 = task.window
    uu, vv = np.meshgrid(np.arange(u0, u1, dtype=float), np.arange(v0, v1, dtype=float))
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    return task.camera.backproject(uv, task.depth.astype(float).ravel()).reshape(v1 - v0, u1 - u0, 3)


class PoseEstimator:
    """Detections + point cloud -> block poses (see :mod:`perception.pose`).

    Args:
        class_shapes: class name -> its stable resting shapes.
        config: settings.

    Raises:
        PerceptionError: empty or malformed ``class_shapes``.
    """

    def __init__(self, class_shapes: Mapping[str, Sequence[RestShape]], config: PoseConfig | None = None) -> None:
        if not class_shapes:
            raise PerceptionError("class_shapes is empty: pose estimation needs the block classes' geometry")
        for name, shapes in class_shapes.items():
            if not shapes:
                raise PerceptionError(f"class {name!r} has no resting shapes")
        self.class_shapes = {k: tuple(v) for k, v in class_shapes.items()}
        self.config = config or PoseConfig()
        self._quick_estimator: PoseEstimator | None = None
        self.max_top = max(s.height for v in self.class_shapes.values() for s in v)
        self._hypotheses = HypothesisTable(self.class_shapes)

    # --- public -------------------------------------------------------------------------------
    def estimate(
        self,
        detections: Sequence[DetectionLike],
        cloud: np.ndarray | None,
        camera: CameraModel,
        table_z: float,
        class_names: Sequence[str] | None = None,
        *,
        depth: np.ndarray | None = None,
        masks: Sequence[MaskPatch | None] | None = None,
    ) -> list[PoseResult]:
        """Poses of all detections of one frame.

        Args:
            detections: detections (box in the image of ``cloud``; ``class_probs`` aligned with
                ``class_names``, ``face_probs`` with :data:`FACE_GROUPS`).
            cloud: (H, W, 3) world points (m), NaN where there is no depth; or None with ``depth``.
            camera: the ``perception.camera.CameraModel`` of the image.
            table_z: height of the table plane (m).
            class_names: order of ``class_probs``; default the keys of ``class_shapes``.
            depth: (H, W) z-depth (m) instead of ``cloud``: only the boxes are back-projected.
            masks: per detection, its pixels as predicted by a segmenter (a :class:`MaskPatch`), or None
                to take them from the depth (above the table, inside the box).

        Returns:
            One :class:`PoseResult` per block after merging duplicates (failures included, status set).
        """
        tasks = self.tasks(detections, cloud, camera, table_z, class_names, depth=depth, masks=masks)
        return self.merge([self.fit(t) for t in tasks])

    def tasks(
        self,
        detections: Sequence[DetectionLike],
        cloud: np.ndarray | None,
        camera: CameraModel,
        table_z: float,
        class_names: Sequence[str] | None = None,
        *,
        depth: np.ndarray | None = None,
        masks: Sequence[MaskPatch | None] | None = None,
        confirm_iou: float | None = None,
    ) -> list[PoseTask]:
        """The fits of :meth:`estimate` (same arguments), one :class:`PoseTask` per detection, to be run
        by :meth:`fit` (in any order, in any process) and merged by :meth:`merge`. ``confirm_iou``:
        the detections are weak ones to confirm (see :class:`PoseTask`)."""
        if cloud is not None:
            cloud = np.asarray(cloud, dtype=float)
            if cloud.ndim != 3 or cloud.shape[2] != 3:
                raise PerceptionError(f"cloud must have shape (H, W, 3), got {cloud.shape}")
            H, W = cloud.shape[:2]
        elif depth is not None:
            depth = np.asarray(depth)  # converted to float box by box
            if depth.shape != (camera.height, camera.width):
                raise PerceptionError(f"depth must have shape ({camera.height}, {camera.width}), got {depth.shape}")
            H, W = depth.shape
        else:
            raise PerceptionError("estimate needs a cloud (H, W, 3) or a depth image (H, W)")
        if not math.isfinite(table_z):
            raise PerceptionError(f"table_z must be finite, got {table_z}")
        if confirm_iou is not None and not 0.0 <= confirm_iou <= 1.0:
            raise PerceptionError(f"confirm_iou must be in [0, 1], got {confirm_iou}")
        names = tuple(class_names) if class_names is not None else tuple(self.class_shapes)
        if masks is not None and len(masks) != len(detections):
            raise PerceptionError(f"{len(masks)} masks for {len(detections)} detections")
        regions = self._regions(detections, H, W)
        out = []
        for i, det in enumerate(detections):
            u0, v0, u1, v1 = self._padded(det.box, H, W)
            fd = Detection.of(det)
            if u0 >= u1 or v0 >= v1:
                out.append(
                    PoseTask(
                        index=i,
                        det=fd,
                        window=None,
                        owned=None,
                        points=None,
                        depth=None,
                        mask=None,
                        camera=camera,
                        table_z=float(table_z),
                        names=names,
                        confirm_iou=confirm_iou,
                    )
                )
                continue
            points = cloud[v0:v1, u0:u1] if cloud is not None else None
            dwin = np.array(depth[v0:v1, u0:u1]) if cloud is None else None  # a copy, not a view of the frame
            given = None if masks is None or masks[i] is None else masks[i].window(u0, v0, u1, v1)
            mine = self._owned(i, regions)
            out.append(
                PoseTask(
                    index=i,
                    det=fd,
                    window=(u0, v0, u1, v1),
                    owned=mine,
                    points=points,
                    depth=dwin,
                    mask=given,
                    camera=camera,
                    table_z=float(table_z),
                    names=names,
                    confirm_iou=confirm_iou,
                )
            )
        return out

    def fit(self, task: PoseTask) -> PoseResult:
        """The pose of one prepared detection (see :meth:`tasks`)."""
        det = task.det
        if task.window is None:
            return PoseResult(
                status=PoseStatus.TOO_FEW_POINTS,
                cls=det.cls,
                detector_cls=det.cls,
                score=det.score,
                box=det.box,
                reason="box outside the image",
            )
        roi = _window_points(task)
        if task.confirm_iou is None:
            return self._fit_detection(task, roi)
        # the full fit begins with the hypothesis the quick one fitted: it is not fitted twice
        fits: dict[tuple[str, str], ShapeFit] = {}
        quick = self._quick()._fit_detection(task, roi, fits)
        if quick.ok and quick.iou >= task.confirm_iou - CONFIRM_QUICK_MARGIN:
            full = quick if self.config.max_hypotheses == 1 else self._fit_detection(task, roi, fits)
            if full.ok and full.iou >= task.confirm_iou:
                return full
            quick = full
        return dataclasses.replace(
            quick,
            status=PoseStatus.NOT_CONFIRMED,
            reason=f"weak detection: silhouette IoU {quick.iou:.3f} < {task.confirm_iou:.3f}",
        )

    def merge(self, results: list[PoseResult]) -> list[PoseResult]:
        """Estimates of the same block (centres closer than ``merge_fraction`` of the smaller footprint
        side) reduced to the highest-scoring one; failed results are kept at the end."""
        ok = sorted((r for r in results if r.ok), key=lambda r: -r.score)
        kept: list[PoseResult] = []
        for r in ok:
            dup = False
            for k in kept:
                side = min(min(r.footprint), min(k.footprint))
                if np.linalg.norm(r.center[:2] - k.center[:2]) < self.config.merge_fraction * side:
                    dup = True
                    break
            if not dup:
                kept.append(r)
        return kept + [r for r in results if not r.ok]

    def footprint_polygon(self, r: PoseResult) -> np.ndarray:
        """(4, 2) corners (world xy, m) of the footprint of a result's fitted model on the table."""
        shape = next(s for s in self.class_shapes[r.cls] if s.name == r.resting)
        fx, fy = shape.footprint
        c, s = math.cos(r.yaw), math.sin(r.yaw)
        local = np.array([[-fx, -fy], [fx, -fy], [fx, fy], [-fx, fy]]) / 2
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(r.center[:2], dtype=float)

    def overlapped(self, r: PoseResult, others: Sequence[PoseResult], fraction: float) -> bool:
        """Whether at least ``fraction`` of the footprint of ``r`` lies under the footprint of one of
        ``others`` (two blocks on the table cannot share it; touching ones overlap by the fits' errors)."""
        mine = (1000.0 * self.footprint_polygon(r)).astype(np.float32)  # mm
        area = float(cv2.contourArea(mine))
        for o in others:
            if o is r or not o.ok:
                continue
            inter, _ = cv2.intersectConvexConvex(mine, (1000.0 * self.footprint_polygon(o)).astype(np.float32))
            if inter >= fraction * area:
                return True
        return False

    def _quick(self) -> PoseEstimator:
        """This estimator with one hypothesis per detection (the check of a weak detection)."""
        if self._quick_estimator is None:
            self._quick_estimator = PoseEstimator(self.class_shapes, dataclasses.replace(self.config, max_hypotheses=1))
        return self._quick_estimator

    # --- windows and pixel ownership --------------------------------------------------------------------------------
    def _pad(self, box: Sequence[float]) -> float:
        """Padding (px) of a detection box: ``box_pad`` plus ``box_pad_fraction`` of its larger side."""
        return self.config.box_pad + self.config.box_pad_fraction * max(box[2] - box[0], box[3] - box[1])

    def _padded(self, box: Sequence[float], H: int, W: int) -> tuple[int, int, int, int]:
        p = self._pad(box)
        u0 = max(0, int(math.floor(box[0] - p)))
        v0 = max(0, int(math.floor(box[1] - p)))
        u1 = min(W, int(math.ceil(box[2] + p)) + 1)
        v1 = min(H, int(math.ceil(box[3] + p)) + 1)
        return u0, v0, u1, v1

    def _regions(
        self, detections: Sequence[DetectionLike], H: int, W: int
    ) -> list[tuple[int, int, int, int, float, float, float, float] | None]:
        """Per detection, its padded box (u0, v0, u1, v1) and its box centre and padded half sizes
        (cu, cv, hu, hv) (px), for :meth:`_owned`; None for a box outside the image."""
        out = []
        for det in detections:
            u0, v0, u1, v1 = self._padded(det.box, H, W)
            if u0 >= u1 or v0 >= v1:
                out.append(None)
                continue
            cu, cv = (det.box[0] + det.box[2]) / 2, (det.box[1] + det.box[3]) / 2
            hu = max((det.box[2] - det.box[0]) / 2, 1.0) + self._pad(det.box)
            hv = max((det.box[3] - det.box[1]) / 2, 1.0) + self._pad(det.box)
            out.append((u0, v0, u1, v1, cu, cv, hu, hv))
        return out

    @staticmethod
    def _box_distance(region: tuple, u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
        """(v1 - v0, u1 - u0): the normalised distance max(|u - cu| / hu, |v - cv| / hv) of a region's
        box centre to the pixels of the window."""
        _, _, _, _, cu, cv, hu, hv = region
        uu = (np.arange(u0, u1) - cu) / hu
        vv = (np.arange(v0, v1) - cv) / hv
        return np.maximum(np.abs(uu)[None, :], np.abs(vv)[:, None])

    def _owned(self, i: int, regions: Sequence[tuple | None]) -> np.ndarray:
        """(v1 - v0, u1 - u0) bool on detection i's padded box: the pixels it owns, those whose nearest
        box centre (normalised by box size, among the padded boxes holding the pixel) is its own; a
        tie goes to the earlier detection."""
        u0, v0, u1, v1 = regions[i][:4]
        d_i = self._box_distance(regions[i], u0, v0, u1, v1)
        mine = np.ones(d_i.shape, bool)
        for j, r in enumerate(regions):
            if j == i or r is None:
                continue
            a0, b0, a1, b1 = max(u0, r[0]), max(v0, r[1]), min(u1, r[2]), min(v1, r[3])
            if a0 >= a1 or b0 >= b1:
                continue
            d_j = self._box_distance(r, a0, b0, a1, b1)
            d_ii = d_i[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0]
            lost = d_j <= d_ii if j < i else d_j < d_ii
            mine[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0] &= ~lost
        return mine

    # --- the fit of one detection -------------------------------------------------------------
    def _fit_detection(
        self, task: PoseTask, roi: np.ndarray, fits: dict[tuple[str, str], ShapeFit] | None = None
    ) -> PoseResult:
        """The pose of one detection (see :meth:`fit`) from the world points ``roi`` (h, w, 3) of its
        window. ``fits``: see :func:`~perception.pose.hypotheses.choose_fit`."""
        cfg = self.config
        det = task.det
        pixels = find_block_pixels(roi, task.table_z, task.owned, task.mask, cfg)
        if pixels is None:
            return PoseResult(
                status=PoseStatus.TOO_FEW_POINTS,
                cls=det.cls,
                detector_cls=det.cls,
                score=float(det.score),
                box=tuple(det.box),
            )
        if pixels.count < cfg.min_pixels:
            return PoseResult(
                status=PoseStatus.TOO_FEW_POINTS,
                cls=det.cls,
                detector_cls=det.cls,
                score=float(det.score),
                box=tuple(det.box),
                n_pixels=pixels.count,
                reason=f"{pixels.count} block pixels < {cfg.min_pixels}",
            )
        measured = self._measure(pixels, task.camera)
        noise = measured.depth_noise(cfg.depth_sigma)
        ranked = self._hypotheses.rank(det, task.names, measured.top, measured.extents, noise, cfg)
        if cfg.refine:
            choice = self._fit_silhouettes(task, pixels, measured, ranked, fits)
        else:
            choice = self._unfitted(ranked[0], measured)
        return self._result(det, choice, measured, pixels.count, task.table_z)

    def _measure(self, pixels: BlockPixels, camera: CameraModel) -> Measurement:
        """Top height and footprint of the block's pixels."""
        top = top_height(pixels.block_heights, self.config.height_percentile)
        centre, axes, extents, depth = self._footprint(pixels.points, camera)
        return Measurement(top=top, centre=centre, axes=axes, extents=extents, depth=depth)

    def _footprint(self, pts: np.ndarray, camera: CameraModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Top-view centre (2,), principal axes (2, 2) (columns; long first), extents (long, short) (m)
        and the points' median depth along the optical axis (m) of a block's points (n, 3)."""
        return measure_footprint(pts, camera, self.config.depth_sigma)

    def _unfitted(self, hypothesis: Hypothesis, measured: Measurement) -> ScoredFit:
        """A hypothesis at its measured place and long axis, without a silhouette (IoU 0)."""
        return ScoredFit(
            score=hypothesis.prior,
            cls=hypothesis.cls,
            shape=hypothesis.shape,
            xy=measured.centre,
            yaw=hypothesis.shape.yaw_for_long_axis(measured.long_yaw),
            iou=0.0,
            dim_score=hypothesis.dim_score,
        )

    def _fit_silhouettes(
        self,
        task: PoseTask,
        pixels: BlockPixels,
        measured: Measurement,
        ranked: Sequence[Hypothesis],
        fits: dict[tuple[str, str], ShapeFit] | None,
    ) -> ScoredFit:
        """The best silhouette fit among the hypotheses that look like the best ranked one to the depth
        and, when the block's pixels run into an occluder, the best larger one."""
        cfg = self.config
        rival = None
        if cfg.size_nats > 0 and cfg.max_hypotheses != 1:
            larger = larger_rival(ranked, cfg.size_nats)
            if larger is not None and runs_into_occluder(pixels, task.camera, cfg):
                rival = larger
        offset = task.window[:2]
        dontcare = pixels.dont_care
        samples = sample_pixels(pixels.mask, dontcare, offset, cfg.refine_pixels)
        floor = 0.0 if task.mask is not None else None  # a segmenter's mask reaches the table

        def fit_shape(shape: RestShape, xy0: np.ndarray, long_yaw: float, warm: bool) -> ShapeFit:
            return self._refine(
                pixels.mask, dontcare, offset, xy0, long_yaw, [shape], task.camera, task.table_z,
                warm=warm, up_dir=task.det.up_dir, floor=floor, samples=samples,
            )  # fmt: skip

        alike = alike_hypotheses(ranked, cfg)
        return choose_fit(alike, rival, fit_shape, (measured.centre, measured.long_yaw), cfg.iou_scale, fits)

    def _refine(
        self,
        mask: np.ndarray,
        dontcare: np.ndarray,
        offset: tuple[int, int],
        xy0: np.ndarray,
        long_yaw: float,
        shapes: Sequence[RestShape],
        camera: CameraModel,
        table_z: float,
        warm: bool = False,
        up_dir: np.ndarray | None = None,
        floor: float | None = None,
        samples: FitPixels | None = None,
    ) -> ShapeFit:
        """Fit (x, y, yaw) of the candidate shapes to the observed mask (h, w) of a window whose top-left
        pixel is ``offset``, its ``dontcare`` pixels left out (see
        :func:`~perception.pose.silhouette_fit.fit_shapes` for the other arguments).

        ``samples``: :func:`~perception.pose.silhouette_fit.sample_pixels` of ``mask``, ``dontcare``
        and ``offset`` when already known.
        """
        if samples is None:
            samples = sample_pixels(mask, dontcare, offset, self.config.refine_pixels)
        return fit_shapes(
            samples, xy0, long_yaw, shapes, camera_terms(camera), table_z, self.config,
            warm=warm, up_dir=up_dir, floor=floor,
        )  # fmt: skip

    def _result(
        self, det: Detection, choice: ScoredFit, measured: Measurement, n_pixels: int, table_z: float
    ) -> PoseResult:
        """The pose of the chosen fit; its yaw modulo the model's symmetry."""
        shape, xy = choice.shape, choice.xy
        asym = shape.off_centre or _asymmetric(list(shape.model_pieces()))
        period = 2 * math.pi if asym else footprint_period(shape.footprint)
        yaw = wrap_angle(choice.yaw % period)
        c, s = math.cos(yaw), math.sin(yaw)
        off = np.asarray(shape.origin_offset)
        origin = np.array(
            [xy[0] + c * off[0] - s * off[1], xy[1] + s * off[0] + c * off[1], table_z + off[2]], dtype=float
        )
        return PoseResult(
            status=PoseStatus.OK,
            cls=choice.cls,
            detector_cls=det.cls,
            score=float(det.score),
            position=origin,
            center=np.array([xy[0], xy[1], table_z]),
            yaw=yaw,
            resting=shape.name,
            box=tuple(float(b) for b in det.box),
            height=measured.top,
            footprint=(float(measured.extents[0]), float(measured.extents[1])),
            iou=float(choice.iou),
            n_pixels=n_pixels,
            reason="" if choice.cls == det.cls else f"class corrected from {det.cls} by the measured dimensions",
        )
