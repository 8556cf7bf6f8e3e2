"""The one entry point of RGB-D block perception: ``BlockPerception.perceive(rgb, depth, camera, table_z)``.

It runs the detector (:mod:`perception.detector`) on the frame, looks at every detected box again at
full resolution with the crop classifier (:mod:`perception.classifier`: class and resting face) and the
crop segmenter (:mod:`perception.segmenter`: the block's pixels), and turns every detection into a block
pose with :mod:`perception.pose` (class confirmed by the measured dimensions, position, yaw, resting
face; duplicates merged, touching blocks separated).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from perception.errors import PerceptionError
from perception.pose import PoseConfig, PoseEstimator, RestShape, default_rest_shapes
from perception.worker import SplitRunner

log = logging.getLogger(__name__)

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "detector.pt"
DEFAULT_CLASSIFIER = WEIGHTS_DIR / "classifier.pt"
DEFAULT_SEGMENTER = WEIGHTS_DIR / "segmenter.pt"
# the classifier's weight against the detector in the class and face probabilities, chosen with the
# stage-5 detector on seeds 5555 and 6001 (docs/perception.md)
DEFAULT_BLEND = 0.7


@dataclass(frozen=True)
class BlockEstimate:
    """One block seen by perception.

    Attributes:
        cls: class name.
        score: detection score in [0, 1].
        position: (3,) block-frame origin (centre of the block's bottom face), world (m).
        yaw: rad, world <- block = Rz(yaw) @ resting rotation; modulo the footprint's symmetry.
        resting: resting pose name (``"upright"``, ``"upside_down"``, ``"side_x_pos"``, ...).
        box: (u0, v0, u1, v1) detection box in image pixels.
        center: (3,) ground point under the centre of the block's box, world (m) (equals
            ``position`` for upright blocks; independent of which way a lying block's studs point).
        detector_cls: the detector's class before the dimension check.
        fit_iou: overlap (soft IoU, 0-1) of the fitted model's silhouette with the block's pixels.
    """

    cls: str
    score: float
    position: np.ndarray
    yaw: float
    resting: str
    box: tuple[float, float, float, float]
    center: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    detector_cls: str = ""
    fit_iou: float = float("nan")


def load_record(weights: Path) -> dict:
    """The JSON record beside the weights (``detector.json``), or {} if there is none."""
    rec = Path(weights).with_suffix(".json")
    if not rec.is_file():
        return {}
    try:
        return json.loads(rec.read_text())
    except (OSError, ValueError) as exc:
        raise PerceptionError(f"weights record {rec} is unreadable: {exc}") from exc


def shapes_from_record(record: Mapping) -> dict[str, tuple[RestShape, ...]] | None:
    raw = record.get("class_shapes")
    if not raw:
        return None
    return {
        name: tuple(
            RestShape(
                s["name"],
                tuple(s["footprint"]),
                float(s["height"]),
                tuple(s["origin_offset"]),
                tuple(np.asarray(pc, dtype=float) for pc in s.get("pieces", ())),
            )
            for s in shapes
        )
        for name, shapes in raw.items()
    }


class BlockPerception:
    """Detector + pose estimation.

    Args:
        class_dims: class name -> bounding box (x, y, z) in metres (block frame, studs included).
        weights: detector weights (default: the shipped ``perception/weights/detector.pt``).
        class_shapes: resting shapes per class; default: those recorded with the weights for the
            classes in ``class_dims``, else derived from ``class_dims`` (upright, upside down, on a side).
        pose_config: settings of the pose estimation.
        threads: torch threads for the detector (default 2).
        threshold: minimum detection score of a block reported on the detector's word alone.
        weak_threshold: detections scoring from here up to ``threshold`` are reported only when the fitted
            model's silhouette overlaps the block's pixels by at least ``weak_fit_iou`` (large blocks near
            the camera often score 0.2-0.3); set it to ``threshold`` to turn this off.
        weak_fit_iou: see ``weak_threshold``.
        classifier: crop-classifier weights (default: the shipped ``perception/weights/classifier.pt``);
            ``False`` runs without it (the detector's own class and face probabilities are used).
        blend: weight of the classifier in the combined class/face probabilities (geometric blend
            ``p_classifier**blend * p_detector**(1 - blend)``, renormalised); 1 uses the classifier alone.
            Default :data:`DEFAULT_BLEND`.
        segmenter: crop-segmenter weights (default: the shipped ``perception/weights/segmenter.pt``);
            ``False`` takes each block's pixels from the depth instead (above the table, inside the box).
        mask_boxes: replace each detection's box by the bounding box of its segmented pixels (when it has
            at least ``PoseConfig.min_pixels`` of them); the detector's boxes are often a few pixels off.
        workspace: ``((x_min, x_max), (y_min, y_max))`` (m, world): blocks whose footprint centre falls
            outside are dropped (the robot's links and the wall seen at the image's edge are not blocks);
            None keeps all.
        two_cores: fit the detections' poses in the calling process and one worker process side by side
            (:mod:`perception.worker`; a frame that arrives before the worker is ready is not shared);
            False fits them all in the calling process. The results are the same.
        min_fit_iou: a block whose fitted model's silhouette overlaps its pixels by less is not reported
            (a gripper finger hovering over the table was fitted as a lying 1x4 at 0.38-0.59; on 400 tuning
            frames no block that was there fitted below 0.74).
        overlap_fraction: a weak detection confirmed by its fit is dropped when this much of its model's
            footprint lies on the footprint of a block reported on the detector's word (part of that
            block, fitted again as a smaller one: two blocks on the table cannot share it).

    Raises:
        PerceptionError: missing/corrupt weights (names the path), ``class_dims`` that do not cover
            the detector's classes, or a classifier trained on other classes than the detector.
    """

    def __init__(
        self,
        class_dims: Mapping[str, Sequence[float]],
        weights: Path | None = None,
        *,
        class_shapes: Mapping[str, Sequence[RestShape]] | None = None,
        pose_config: PoseConfig | None = None,
        threads: int | None = 2,
        threshold: float = 0.3,
        weak_threshold: float = 0.2,
        weak_fit_iou: float = 0.9,
        classifier: Path | bool | None = None,
        blend: float = DEFAULT_BLEND,
        segmenter: Path | bool | None = None,
        mask_boxes: bool = True,
        workspace: tuple[tuple[float, float], tuple[float, float]] | None = None,
        two_cores: bool = True,
        min_fit_iou: float = 0.6,
        overlap_fraction: float = 0.25,
    ) -> None:
        from perception.classifier import CROP_FIELDS, BlockClassifier
        from perception.detector import Detector
        from perception.segmenter import BlockSegmenter

        if not class_dims:
            raise PerceptionError("class_dims is empty")
        path = Path(weights) if weights is not None else DEFAULT_WEIGHTS
        if not 0.0 < weak_threshold <= threshold <= 1.0:
            raise PerceptionError(f"need 0 < weak_threshold <= threshold <= 1, got {weak_threshold} and {threshold}")
        self.threshold = float(threshold)
        self.weak_fit_iou = float(weak_fit_iou)
        self.detector = Detector.load(path, threads=threads, threshold=weak_threshold)
        missing = [c for c in self.detector.config.classes if c not in class_dims]
        if missing:
            raise PerceptionError(f"class_dims lacks the detector's classes {missing} (weights {path})")
        if class_shapes is None:
            recorded = shapes_from_record(load_record(path)) or {}
            derived = default_rest_shapes(class_dims)
            class_shapes = {c: recorded.get(c, derived[c]) for c in class_dims}
        if not 0.0 <= blend <= 1.0:
            raise PerceptionError(f"blend must be in [0, 1], got {blend}")
        self.blend = float(blend)
        self.mask_boxes = bool(mask_boxes)
        if not 0.0 <= min_fit_iou <= 1.0 or not 0.0 < overlap_fraction <= 1.0:
            raise PerceptionError(
                f"need 0 <= min_fit_iou <= 1 and 0 < overlap_fraction <= 1, got {min_fit_iou} and {overlap_fraction}"
            )
        self.min_fit_iou = float(min_fit_iou)
        self.overlap_fraction = float(overlap_fraction)
        self.workspace = None
        if workspace is not None:
            try:
                (x0, x1), (y0, y1) = workspace
                ok = x0 < x1 and y0 < y1
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise PerceptionError(f"workspace must be ((x_min, x_max), (y_min, y_max)), got {workspace!r}")
            self.workspace = ((float(x0), float(x1)), (float(y0), float(y1)))
        self.classifier = None
        if classifier is not False:
            cpath = DEFAULT_CLASSIFIER if classifier in (None, True) else Path(classifier)
            self.classifier = BlockClassifier.load(cpath)
            if tuple(self.classifier.config.classes) != tuple(self.detector.config.classes):
                raise PerceptionError(
                    f"classifier {cpath} knows classes {list(self.classifier.config.classes)}, "
                    f"the detector {list(self.detector.config.classes)}"
                )
        self.segmenter = None
        if segmenter is not False:
            spath = DEFAULT_SEGMENTER if segmenter in (None, True) else Path(segmenter)
            self.segmenter = BlockSegmenter.load(spath)
        # the two crop networks read the same crops of a box when their input settings agree
        self._same_crops = (
            self.classifier is not None
            and self.segmenter is not None
            and all(getattr(self.classifier.config, f) == getattr(self.segmenter.config, f) for f in CROP_FIELDS)
        )
        self.class_dims = {k: tuple(float(v) for v in d) for k, d in class_dims.items()}
        self.pose = PoseEstimator(class_shapes, pose_config)
        self.fits = SplitRunner(self.pose.fit, enabled=two_cores)
        self.fits.start()  # in the background: it is ready long before the first frame, as a rule
        self.last_timing: dict[str, float] = {}

    def close(self) -> None:
        """Stop the pose worker process (perception goes on in the calling process)."""
        self.fits.close()

    def perceive(self, rgb: np.ndarray, depth: np.ndarray, camera, table_z: float) -> list[BlockEstimate]:
        """The blocks in one RGB-D frame.

        Args:
            rgb: (H, W, 3) uint8 colour image.
            depth: (H, W) float z-depth (m), NaN = no data.
            camera: ``perception.camera.CameraModel`` of the image (crop intrinsics, world pose).
            table_z: height of the table plane (m).

        Returns:
            Block estimates, highest score first (detections without enough depth points dropped).
        """
        from perception.classifier import crop_inputs
        from perception.detector import height_map

        rgb = np.asarray(rgb)
        depth = np.asarray(depth)
        if rgb.shape[:2] != depth.shape or rgb.shape[:2] != (camera.height, camera.width):
            raise PerceptionError(
                f"rgb {rgb.shape}, depth {depth.shape} and camera {camera.width}x{camera.height} do not match"
            )
        t0 = time.perf_counter()
        height = height_map(depth, camera, table_z)
        dets = self.detector.detect(rgb, height if self.detector.config.use_depth else None)
        t_det = time.perf_counter()
        masks = None
        det_boxes = np.array([d.box for d in dets], dtype=float).reshape(-1, 4)
        det_crops = None  # the detector boxes' crop inputs, cut once when both networks read the same
        if self._same_crops and dets:
            det_crops = crop_inputs(rgb, height, det_boxes, self.classifier.config)
        if self.segmenter is not None and dets:
            masks = self.segmenter.predict(rgb, height, det_boxes, None if det_crops is None else det_crops[0])
            if self.mask_boxes:
                dets = [_mask_box(d, m, self.pose.config.min_pixels) for d, m in zip(dets, masks, strict=True)]
        t_seg = time.perf_counter()
        if self.classifier is not None and dets:  # on the segmented boxes and the detector's (see _reclassify)
            dets = self._reclassify(rgb, height, dets, det_boxes, det_crops)
        t1 = time.perf_counter()
        names = self.detector.config.classes
        strong = [i for i, d in enumerate(dets) if d.score >= self.threshold]
        tasks = self.pose.tasks(
            [dets[i] for i in strong],
            None,  # the pose step back-projects only the boxes' pixels
            camera,
            table_z,
            names,
            depth=depth,
            masks=None if masks is None else [masks[i] for i in strong],
        )
        # a weak detection is fitted alone and kept when its fit confirms it (most weak detections are
        # not blocks): first with its best hypothesis only, in full when that comes close enough
        for i in (i for i, d in enumerate(dets) if d.score < self.threshold):
            m = None if masks is None else [masks[i]]
            (task,) = self.pose.tasks(
                [dets[i]], None, camera, table_z, names, depth=depth, masks=m, confirm_iou=self.weak_fit_iou
            )
            tasks.append(task)
        fitted = self.fits.map(tasks)
        # a fit too poor to be a block is dropped before the merge (it must not hide a better duplicate)
        refine = self.pose.config.refine
        fitted = [r if not (refine and r.ok and r.iou < self.min_fit_iou) else None for r in fitted]
        results = self.pose.merge([r for r in fitted[: len(strong)] if r is not None])
        confirmed = [r for r in fitted[len(strong) :] if r is not None and r.ok]
        confirmed = [r for r in confirmed if not self.pose.overlapped(r, results, self.overlap_fraction)]
        if confirmed:
            results = self.pose.merge(results + confirmed)
        t2 = time.perf_counter()
        self.last_timing = {
            "detect_s": t_det - t0,
            "segment_s": t_seg - t_det,
            "classify_s": t1 - t_seg,
            "pose_s": t2 - t1,
            "pose_worker_cpu_s": self.fits.last_stats["worker_cpu_s"],
            "pose_worker_fits": self.fits.last_stats["worker_jobs"],
            "detections": float(len(dets)),
        }
        out = [
            BlockEstimate(
                cls=r.cls,
                score=r.score,
                position=r.position,
                yaw=r.yaw,
                resting=r.resting,
                box=r.box,
                center=r.center,
                detector_cls=r.detector_cls,
                fit_iou=r.iou,
            )
            for r in results
            if r.ok and self._inside(r.center)
        ]
        out.sort(key=lambda e: -e.score)
        return out

    def _inside(self, center: np.ndarray) -> bool:
        if self.workspace is None:
            return True
        (x0, x1), (y0, y1) = self.workspace
        return bool(x0 <= center[0] <= x1 and y0 <= center[1] <= y1)

    def _reclassify(
        self,
        rgb: np.ndarray,
        height: np.ndarray,
        dets: list,
        det_boxes: np.ndarray,
        det_crops: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> list:
        """Detections with class and face probabilities from the crop classifier (blended with the
        detector's). Where the boxes were replaced by the segmented ones, the classifier looks at both
        crops in one batch and their probabilities are averaged (geometric mean): the detector's box gave
        the better class, the segmented box the better face; together they kept most of both
        (docs/perception.md has the figures)."""
        boxes = np.array([d.box for d in dets], dtype=float).reshape(-1, 4)
        two = det_boxes.shape == boxes.shape and not np.array_equal(det_boxes, boxes)
        from perception.classifier import crop_inputs

        if det_crops is None:
            det_crops = crop_inputs(rgb, height, det_boxes, self.classifier.config)
        x, sc = det_crops
        if two:
            xb, sb = crop_inputs(rgb, height, boxes, self.classifier.config)
            x, sc = np.concatenate([xb, x]), np.concatenate([sb, sc])
        preds = self.classifier.predict_crops(x, sc)
        a = self.blend
        out = []
        n = len(dets)
        for i, d in enumerate(dets):
            p = preds[i]
            if two:
                q = preds[n + i]
                p = dataclasses.replace(
                    p,
                    class_probs=_blend(p.class_probs, q.class_probs, 0.5),
                    face_probs=_blend(p.face_probs, q.face_probs, 0.5),
                )
            pc = _blend(p.class_probs, d.class_probs, a)
            pf = _blend(p.face_probs, d.face_probs, a)
            cls = self.classifier.config.classes[int(np.argmax(pc))]
            out.append(dataclasses.replace(d, cls=cls, class_probs=pc, face_probs=pf, up_dir=p.up_dir))
        return out


def _mask_box(det, patch, min_pixels: int):
    """The detection with its box replaced by its mask's bounding box (pixel edges), if the mask has
    at least ``min_pixels`` pixels."""
    vv, uu = np.nonzero(patch.mask)
    if len(uu) < min_pixels:
        return det
    box = (patch.u0 + uu.min(), patch.v0 + vv.min(), patch.u0 + uu.max() + 1.0, patch.v0 + vv.max() + 1.0)
    return dataclasses.replace(det, box=tuple(float(b) for b in box))


def _blend(p: np.ndarray, q: np.ndarray, a: float) -> np.ndarray:
    """``p**a * q**(1 - a)``, renormalised (a = 1: p)."""
    if a >= 1.0:
        return np.asarray(p, dtype=float)
    r = np.exp(a * np.log(np.asarray(p, dtype=float) + 1e-6) + (1 - a) * np.log(np.asarray(q, dtype=float) + 1e-6))
    return r / r.sum()
