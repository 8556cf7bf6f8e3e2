"""The pose estimator: detections + depth -> one pose fit per detection -> merged block poses."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from perception.errors import PerceptionError
from perception.pose.angles import wrap_angle
from perception.pose.block_pixels import _smooth_heights
from perception.pose.config import PoseConfig
from perception.pose.detection import Detection, DetectionLike
from perception.pose.mask_patch import MaskPatch
from perception.pose.order_statistics import _median, _percentile
from perception.pose.pattern_search import _pattern_search
from perception.pose.rest_shape import FACE_GROUPS, RestShape
from perception.pose.result import PoseResult, PoseStatus
from perception.pose.silhouette import _Silhouette
from perception.pose.symmetry import _asymmetric, footprint_period
from perception.pose.task import CONFIRM_QUICK_MARGIN, PoseTask


class PoseEstimator:
    """Detections + point cloud -> block poses (see the module docstring).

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
        # per class: (shape, long and short footprint side, index of its face group in FACE_GROUPS)
        self._shape_info = {
            k: [(s, max(s.footprint), min(s.footprint), FACE_GROUPS.index(s.group)) for s in v]
            for k, v in self.class_shapes.items()
        }

    # --- public -------------------------------------------------------------------------------
    def estimate(
        self,
        detections: Sequence[DetectionLike],
        cloud: np.ndarray | None,
        camera,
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
        return self._merge([self.fit(t) for t in tasks])

    def tasks(
        self,
        detections: Sequence[DetectionLike],
        cloud: np.ndarray | None,
        camera,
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
                out.append(PoseTask(i, fd, None, None, None, None, None, camera, float(table_z), names, confirm_iou))
                continue
            points = cloud[v0:v1, u0:u1] if cloud is not None else None
            dwin = np.array(depth[v0:v1, u0:u1]) if cloud is None else None  # a copy, not a view of the frame
            given = None if masks is None or masks[i] is None else masks[i].window(u0, v0, u1, v1)
            mine = self._owned(i, regions)
            out.append(
                PoseTask(i, fd, (u0, v0, u1, v1), mine, points, dwin, given, camera, float(table_z), names, confirm_iou)
            )
        return out

    def fit(self, task: PoseTask) -> PoseResult:
        """The pose of one prepared detection (see :meth:`tasks`)."""
        det = task.det
        if task.window is None:
            return PoseResult(
                PoseStatus.TOO_FEW_POINTS, det.cls, det.cls, det.score, box=det.box, reason="box outside the image"
            )
        u0, v0, u1, v1 = task.window
        if task.points is not None:
            roi = np.asarray(task.points, dtype=float)
        else:
            uu, vv = np.meshgrid(np.arange(u0, u1, dtype=float), np.arange(v0, v1, dtype=float))
            uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
            roi = task.camera.backproject(uv, task.depth.astype(float).ravel()).reshape(v1 - v0, u1 - u0, 3)
        args = (task.index, det, task.owned, task.window, roi, task.camera, task.table_z, task.names, task.mask)
        if task.confirm_iou is None:
            return self._one(*args)
        # the full fit begins with the hypothesis the quick one fitted: it is not fitted twice
        fits: dict[tuple[str, str], tuple] = {}
        quick = self._quick()._one(*args, fits=fits)
        if quick.ok and quick.iou >= task.confirm_iou - CONFIRM_QUICK_MARGIN:
            full = quick if self.config.max_hypotheses == 1 else self._one(*args, fits=fits)
            if full.ok and full.iou >= task.confirm_iou:
                return full
            quick = full
        return dataclasses.replace(
            quick,
            status=PoseStatus.NOT_CONFIRMED,
            reason=f"weak detection: silhouette IoU {quick.iou:.3f} < {task.confirm_iou:.3f}",
        )

    def _quick(self) -> PoseEstimator:
        """This estimator with one hypothesis per detection (the check of a weak detection)."""
        if self._quick_estimator is None:
            self._quick_estimator = PoseEstimator(self.class_shapes, dataclasses.replace(self.config, max_hypotheses=1))
        return self._quick_estimator

    # --- steps --------------------------------------------------------------------------------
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

    def _one(
        self,
        i: int,
        det: DetectionLike,
        mine: np.ndarray,
        roi_box: tuple[int, int, int, int],
        roi: np.ndarray,
        camera,
        table_z: float,
        names: Sequence[str],
        given: np.ndarray | None = None,
        fits: dict[tuple[str, str], tuple] | None = None,
    ) -> PoseResult:
        """The pose of detection ``i`` (see :meth:`fit`). ``fits``: the fits of hypotheses (class, shape
        name) from the measured start, shared by calls on the same detection with the same settings but
        ``max_hypotheses`` (a fit found there is not done again; new ones are added)."""
        cfg = self.config
        u0, v0, u1, v1 = roi_box
        fail = PoseResult(PoseStatus.TOO_FEW_POINTS, det.cls, det.cls, float(det.score), box=tuple(det.box))
        hroi = roi[..., 2] - table_z
        hm = _smooth_heights(hroi, cfg.smooth_sigma) if cfg.smooth_sigma > 0 else hroi  # for the mask only
        with np.errstate(invalid="ignore"):
            block = (hm > cfg.table_margin) & (hm < cfg.max_height)
            occluder = ~np.isfinite(hm) | (hm >= cfg.max_height)
        if given is not None:
            # a segmenter's mask: its pixels with depth, whatever their measured height; the box
            # ownership does not cut it
            with np.errstate(invalid="ignore"):
                valid = np.isfinite(hroi) & (hroi < cfg.max_height)
            m = (given & valid).astype(np.uint8)
            mine = mine | given
            block = block | given
        else:
            m = (mine & block).astype(np.uint8)
            m = cv2.medianBlur(m, 3) & block.astype(np.uint8)  # the median may switch on a pixel without depth
        # regions: found on the mask with one-pixel gaps closed (a row of pixels without depth or a
        # noisy low reading can cut a block in two); kept: the largest and those at least
        # ``keep_fraction`` of its size (speckle and a neighbour's corner are smaller)
        closed = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        n, lab, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
        if n <= 1:
            return fail
        areas = stats[1:, cv2.CC_STAT_AREA]
        keep = 1 + np.nonzero(areas >= cfg.keep_fraction * areas.max())[0]
        kept = np.zeros(n, bool)
        kept[keep] = True
        m = kept[lab] & (m > 0)
        npx = int(m.sum())
        if npx < cfg.min_pixels:
            return PoseResult(
                PoseStatus.TOO_FEW_POINTS,
                det.cls,
                det.cls,
                float(det.score),
                box=tuple(det.box),
                n_pixels=npx,
                reason=f"{npx} block pixels < {cfg.min_pixels}",
            )
        pts = roi[m]
        h = hroi[m]
        top = float(_percentile(h, cfg.height_percentile))
        centre0, axes, extents, zc = self._footprint(pts, camera)
        ranked = self._rank(det, names, top, extents, cfg.depth_sigma * zc**2)
        _, prior, cls, shape = ranked[0]
        shape_name = shape.name
        long_yaw = math.atan2(axes[1, 0], axes[0, 0])
        xy = centre0
        yaw = long_yaw - (math.pi / 2 if shape.footprint[0] < shape.footprint[1] else 0.0)
        iou = 0.0
        if cfg.refine:
            up_dir = getattr(det, "up_dir", None)
            floor = 0.0 if given is not None else None  # a segmenter's mask reaches the table
            dontcare = (~mine | occluder) & ~m
            # shapes of the same size and face group look alike to the depth (X1-Y2-Z2, its chamfer
            # and twin-fillet variants; a chamfer on its +x or -x side): let the silhouette decide
            # among them, with the detector's probabilities as a prior
            fp, hb = sorted(shape.footprint), shape.height

            def close(a: float, b: float) -> bool:  # as np.isclose(a, b, atol=3e-3)
                return abs(a - b) <= 3e-3 + 1e-5 * abs(b)

            def same_size(q: RestShape) -> bool:
                return (
                    q.group == shape.group
                    and abs(q.height - hb) <= 3e-3
                    and all(close(a, b) for a, b in zip(sorted(q.footprint), fp, strict=True))
                )

            alike = [(pr, c_name, q, total - pr) for total, pr, c_name, q in ranked if same_size(q)]
            # a block whose outline runs into an occluder (no depth, something high, or a block in front)
            # may go on behind it: its measured extents are those of the visible part. The best larger
            # hypothesis of the same face group, when its score (prior and dimensions) comes within
            # ``size_nats`` of the chosen one's, is fitted too (the silhouette does not count hidden
            # pixels against a model)
            rival = None
            if cfg.size_nats > 0 and cfg.max_hypotheses != 1:
                larger = next(
                    (
                        (pr, c_name, q, total - pr)
                        for total, pr, c_name, q in ranked
                        if q.group == shape.group
                        and not same_size(q)
                        and sorted(q.footprint)[0] >= fp[0] - 3e-3
                        and sorted(q.footprint)[1] >= fp[1] - 3e-3
                        and total >= ranked[0][0] - cfg.size_nats
                    ),
                    None,
                )
                if larger is not None and self._runs_into_occluder(m, block, mine, occluder, roi, pts, camera):
                    rival = larger
            samples = self._samples(m, dontcare, (u0, v0))
            # a hypothesis far less likely a priori could only win by a silhouette much better than
            # the chosen one's; it is not fitted
            top_prior = max(a[0] for a in alike)
            alike = [a for a in alike if a[0] >= top_prior - cfg.prune_nats]
            if cfg.max_hypotheses > 0:
                alike = alike[: cfg.max_hypotheses]

            def fit_shape(q: RestShape, xy0: np.ndarray, long0: float, warm: bool) -> tuple:
                return self._refine(
                    m, dontcare, (u0, v0), xy0, long0, [q], camera, table_z,
                    warm=warm, up_dir=up_dir, floor=floor, samples=samples,
                )  # fmt: skip

            best = None
            for pr, c_name, q, dim_score in alike:
                if best is None:
                    key = (c_name, q.name)
                    if fits is not None and key in fits:
                        q_fit, q_xy, q_yaw, q_iou, q_adj = fits[key]
                    else:
                        q_fit, q_xy, q_yaw, q_iou, q_adj = fit_shape(q, centre0, long_yaw, False)
                        if fits is not None:
                            fits[key] = (q_fit, q_xy, q_yaw, q_iou, q_adj)
                else:  # start from the first fit: same footprint, so the same place and long axis
                    f0 = best[2].footprint
                    fitted_long = best[4] + (math.pi / 2 if f0[0] < f0[1] else 0.0)
                    q_fit, q_xy, q_yaw, q_iou, q_adj = fit_shape(q, best[3], fitted_long, True)
                total = q_adj / cfg.iou_scale + pr
                if best is None or total > best[0]:
                    best = (total, c_name, q_fit, q_xy, q_yaw, q_iou, dim_score)
            if rival is not None:
                pr, c_name, q, dim_score = rival
                q_fit, q_xy, q_yaw, q_iou, q_adj = fit_shape(q, centre0, long_yaw, False)
                # compared with the dimensions' part of the score, which differs between the sizes
                total = q_adj / cfg.iou_scale + pr
                if total + dim_score > best[0] + best[6]:
                    best = (total, c_name, q_fit, q_xy, q_yaw, q_iou, dim_score)
            _, cls, shape, xy, yaw, iou, _ = best
            shape_name = shape.name
        asym = shape.off_centre or _asymmetric(list(shape.model_pieces()))
        period = 2 * math.pi if asym else footprint_period(shape.footprint)
        yaw = wrap_angle(yaw % period)
        c, s = math.cos(yaw), math.sin(yaw)
        off = np.asarray(shape.origin_offset)
        origin = np.array(
            [xy[0] + c * off[0] - s * off[1], xy[1] + s * off[0] + c * off[1], table_z + off[2]], dtype=float
        )
        return PoseResult(
            status=PoseStatus.OK,
            cls=cls,
            detector_cls=det.cls,
            score=float(det.score),
            position=origin,
            center=np.array([xy[0], xy[1], table_z]),
            yaw=yaw,
            resting=shape_name,
            box=tuple(float(b) for b in det.box),
            height=top,
            footprint=(float(extents[0]), float(extents[1])),
            iou=float(iou),
            n_pixels=npx,
            reason="" if cls == det.cls else f"class corrected from {det.cls} by the measured dimensions",
        )

    def _runs_into_occluder(
        self,
        m: np.ndarray,
        block: np.ndarray,
        mine: np.ndarray,
        occluder: np.ndarray,
        roi: np.ndarray,
        pts: np.ndarray,
        camera,
    ) -> bool:
        """Whether the block's pixels ``m`` touch an occluder (``occluded_contact`` pixels within 2 px):
        pixels without depth or too high that survive a 5x5 opening (the sensor's dropout along edges
        and its speckle do not), or another detection's block pixels nearer the camera than the block's
        median distance less ``front_margin``."""
        cfg = self.config
        k = np.ones((5, 5), np.uint8)
        solid = cv2.morphologyEx(occluder.astype(np.uint8), cv2.MORPH_OPEN, k).astype(bool)
        ring = cv2.dilate(m.astype(np.uint8), k).astype(bool) & ~m
        if cfg.front_margin > 0:
            other = ring & block & ~mine
            if other.any():
                cam_p = np.asarray(camera.position, dtype=float)
                near = float(np.median(np.linalg.norm(pts - cam_p, axis=1)))
                front = np.zeros_like(other)
                front[other] = np.linalg.norm(roi[other] - cam_p, axis=1) < near - cfg.front_margin
                solid |= front
        return int((ring & solid).sum()) >= cfg.occluded_contact

    def _footprint(self, pts: np.ndarray, camera) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Top-view centre (2,), principal axes (2, 2) (columns; long first), extents (long, short) (m)
        and the points' median depth along the optical axis (m)."""
        pts = np.asarray(pts, dtype=float)
        n = len(pts)
        xy = np.ascontiguousarray(pts[:, :2].T).T  # (n, 2), each coordinate contiguous
        c = _median(xy)
        d = xy - c
        if n > 2:
            dm = d - d.mean(axis=0)
            cov = (dm.T @ dm) / (n - 1)
        else:
            cov = np.eye(2) * 1e-6
        rel = pts - np.asarray(camera.position, dtype=float)
        dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        # depth noise is along the optical axis; along the ray its sigma is depth_sigma / cos(angle to axis)
        zaxis = np.asarray(camera.T_world_cam)[:3, 2]
        zc = rel @ zaxis
        cosang = np.clip(zc / dist, 0.3, 1.0)
        sig = self.config.depth_sigma * zc**2  # the sensor's sigma grows with the square of the depth
        rxy = rel[:, :2] * (sig / (dist * cosang))[:, None]  # the ray's horizontal part / cos * sigma
        noise = (rxy.T @ rxy) / n
        corr = cov - noise
        w, v = np.linalg.eigh(corr)
        order = np.argsort(w)[::-1]
        v = v[:, order]
        proj = (v.T @ d.T).T  # (n, 2), each axis contiguous
        lo, hi = _percentile(proj, (3.0, 97.0))
        ext = (hi - lo) / 0.94
        # the noise widens the spread along each axis: take it off in quadrature
        nvar = np.array([v[:, 0] @ noise @ v[:, 0], v[:, 1] @ noise @ v[:, 1]])
        ext = np.sqrt(np.maximum(ext**2 - 12 * nvar, (0.5 * ext) ** 2))
        centre = c + v @ ((lo + hi) / 2)
        if ext[1] > ext[0]:
            ext = ext[::-1]
            v = v[:, ::-1]
        return centre, v, ext, float(_median(zc))

    def _rank(
        self, det: DetectionLike, names: Sequence[str], top: float, extents: np.ndarray, noise: float = 0.0
    ) -> list[tuple[float, str, RestShape]]:
        """All (class, resting shape) hypotheses, best first, scored by the detector's log-probabilities
        of class and face group (weighted) and the match of the measured dimensions.

        Returns:
            (score, prior, class name, shape) tuples: the score is the prior (the detector's part) less
            the dimension mismatch.
        """
        cfg = self.config
        # the measured sizes are noisier where the depth is (far end of the table): widen the tolerances
        hs = math.hypot(cfg.height_sigma, cfg.height_noise_gain * noise)
        ds = math.hypot(cfg.dim_sigma, cfg.noise_gain * noise)
        probs = np.asarray(det.class_probs, dtype=float).reshape(-1).tolist()
        faces = np.asarray(det.face_probs, dtype=float).reshape(-1).tolist()
        e0, e1 = float(extents[0]), float(extents[1])
        out = []
        for ci, cname in enumerate(names):
            if cname not in self.class_shapes:
                continue
            pc = probs[ci] if ci < len(probs) else 0.0
            for shape, fl, fs, gi in self._shape_info[cname]:
                dim_cost = ((top - shape.height) / hs) ** 2 + ((e0 - fl) / ds) ** 2 + ((e1 - fs) / ds) ** 2
                pf = faces[gi] if len(faces) == 3 else 1.0 / 3
                prior = cfg.weight_detector * (math.log(pc + 1e-4) + math.log(pf + 1e-3))
                out.append((prior - 0.5 * dim_cost, prior, cname, shape))
        if not out:
            raise PerceptionError(f"no detector class is among the known classes {sorted(self.class_shapes)}")
        out.sort(key=lambda t: -t[0])
        return out

    def _refine(
        self,
        mask: np.ndarray,
        dontcare: np.ndarray,
        offset: tuple[int, int],
        xy0: np.ndarray,
        long_yaw: float,
        shapes: Sequence[RestShape],
        camera,
        table_z: float,
        warm: bool = False,
        up_dir: np.ndarray | None = None,
        floor: float | None = None,
        samples: tuple[np.ndarray, np.ndarray, int] | None = None,
    ) -> tuple[RestShape, np.ndarray, float, float, float]:
        """Fit (x, y, yaw) of the candidate shapes to the observed mask (``warm``: the start is already
        a fit of a similar shape: small steps, no extra turns of the footprint).

        Objective: soft IoU of the projected model (union of convex pieces, linear edge ramp as wide
        as the pixel sampling) with the observed above-table mask, on a regular sub-grid of about
        ``refine_pixels`` pixels. Search: a batched pattern search (the +-step neighbours of every
        start along x, y, yaw and a diagonal evaluated at once; the step halves when no neighbour is
        better). Every candidate starts from the measured long-axis direction and the turns its
        symmetry cannot tell apart. With ``up_dir`` (the predicted image direction of a lying
        block's studs) a fit whose studs point the other way is charged ``stud_nats`` (in IoU units,
        times ``iou_scale``) when the fits are compared.

        ``samples``: :meth:`_samples` of ``mask``, ``dontcare`` and ``offset`` when already known.

        Returns:
            (best shape, xy (2,), yaw, IoU, IoU less the stud-direction charge).
        """
        pix, obs, stride = samples if samples is not None else self._samples(mask, dontcare, offset)
        margin = self.config.table_margin if floor is None else floor
        cam = (
            np.asarray(camera.T_world_cam, dtype=float)[:3, :3],
            np.asarray(camera.T_world_cam, dtype=float)[:3, 3],
            float(camera.fx),
            float(camera.fy),
            float(camera.cx),
            float(camera.cy),
        )
        best = None
        for shape in shapes:
            pieces = []
            for pc in shape.model_pieces():
                v = np.asarray(pc, dtype=float).copy()
                v[:, 2] = np.maximum(v[:, 2], margin) + table_z  # the lowest `margin` is not in the mask
                if v[:, 2].max() > table_z + margin + 1e-4:
                    pieces.append(v)
            yaw0 = long_yaw - (math.pi / 2 if shape.footprint[0] < shape.footprint[1] else 0.0)
            fl, fs = max(shape.footprint), min(shape.footprint)
            square = footprint_period(shape.footprint) < math.pi
            if warm:
                starts = [yaw0]
            elif square:
                starts = [yaw0, yaw0 + math.pi / 4]
            elif fl / fs < 1.4:
                starts = [yaw0, yaw0 + math.pi / 2]
            else:
                starts = [yaw0]
            # a half turn matters when the model is asymmetric, and for a lying block whose studs'
            # direction is predicted (the origin, its bottom face, is on the other side)
            has_up = up_dir is not None and float(np.linalg.norm(up_dir)) > 1e-3
            n_base = len(starts)
            asym = _asymmetric(pieces)
            if asym and square:
                # an asymmetric model on a square footprint (a 2x2 fillet): every quarter turn is another pose
                starts = [a + k * math.pi / 2 for k in range(4) for a in starts]
            elif asym or (shape.off_centre and has_up):
                starts += [a + math.pi for a in starts]
            P = np.array([[xy0[0], xy0[1], a] for a in starts])
            if len(P) == 2 * n_base and has_up and float(np.linalg.norm(up_dir)) >= self.config.stud_confident:
                # a confident stud direction decides between each start and its half turn
                ch = self._stud_charge(shape, P, up_dir, cam, table_z)
                keep = [i if ch[i] <= ch[i + n_base] else i + n_base for i in range(n_base)]
                P = P[keep]
            ew = self.config.empty_weight if shape.group != "upright" else 1.0
            init = None
            sil = _Silhouette(pieces, pix, obs, cam, float(stride), ew)
            if not warm and self.config.yaw_scan > 0:
                # the measured long axis can be far off (a partly hidden block): scan the yaw at the start
                # position in one batched evaluation and add the best scanned yaw as a start when it is
                # not near one already
                period = 2 * math.pi if (asym or shape.off_centre) else math.pi
                scan = yaw0 + np.arange(self.config.yaw_scan) * period / self.config.yaw_scan
                S = np.column_stack([np.full(len(scan), xy0[0]), np.full(len(scan), xy0[1]), scan])
                # the starts are evaluated in the same batch (the search begins from those costs)
                c_all, o_all, _ = sil.cost(np.vstack([P, S]))
                sc = c_all[len(P) :] + self._stud_charge(shape, S, up_dir, cam, table_z)
                best_scan = int(np.argmin(sc))
                a = float(scan[best_scan])
                keep = np.arange(len(P))
                near = [abs(wrap_angle(a - b)) < math.radians(15.0) for b in P[:, 2]]
                if not any(near):
                    P = np.vstack([P, [xy0[0], xy0[1], a]])
                    keep = np.append(keep, len(keep) + best_scan)
                init = (c_all[keep], o_all[keep])
            step0 = (0.0015, 0.0015, math.radians(2.0)) if warm else (0.004, 0.004, math.radians(6.0))
            rounds = self.config.refine_iters // 2 if warm else self.config.refine_iters
            params, costs = _pattern_search(P, sil, rounds, step0=step0, init=init)
            charged = costs + self._stud_charge(shape, params, up_dir, cam, table_z)
            k = int(np.argmin(charged))
            if best is None or charged[k] < best[4]:
                best = (shape, params[k, :2].copy(), float(params[k, 2]), float(costs[k]), float(charged[k]))
        shape, xy, yaw, cost, charged_cost = best
        return shape, xy, yaw, -cost, -charged_cost

    def _samples(
        self, mask: np.ndarray, dontcare: np.ndarray, offset: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """The fit's pixels: a regular sub-grid of about ``refine_pixels`` of the window's pixels that
        are not ``dontcare``; their image coordinates (N, 2), the observed ``mask`` there (N,) and the
        grid's stride (px)."""
        care = ~dontcare
        stride = max(1, int(math.ceil(math.sqrt(care.sum() / self.config.refine_pixels))))
        vv, uu = np.nonzero(care[::stride, ::stride])
        vv, uu = vv * stride, uu * stride
        pix = np.stack([uu + offset[0], vv + offset[1]], axis=1).astype(np.float64)
        obs = mask[vv, uu].astype(np.float64)
        return pix, obs, stride

    def _stud_charge(
        self, shape: RestShape, params: np.ndarray, up_dir: np.ndarray | None, cam: tuple, table_z: float
    ) -> np.ndarray:
        """Cost (IoU units, (m,)) of fits ``params`` (m, 3) whose studs disagree with ``up_dir``."""
        charge = np.zeros(len(params))
        off = np.asarray(shape.origin_offset[:2], dtype=float)
        conf = 0.0 if up_dir is None else float(np.linalg.norm(up_dir))
        if conf < 1e-3 or not shape.off_centre or self.config.stud_nats <= 0 or not len(params):
            return charge
        R, t, fx, fy, cx, cy = cam
        want = np.asarray(up_dir, dtype=float) / conf
        c, s_ = np.cos(params[:, 2]), np.sin(params[:, 2])
        d = -np.stack([c * off[0] - s_ * off[1], s_ * off[0] + c * off[1]], axis=1)  # origin -> box centre = +z
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        p0 = np.column_stack([params[:, 0], params[:, 1], np.full(len(params), table_z + shape.height / 2)])
        p1 = p0 + 0.02 * np.column_stack([d, np.zeros(len(params))])
        pc0, pc1 = (p0 - t) @ R, (p1 - t) @ R
        uv0 = np.stack([fx * pc0[:, 0] / pc0[:, 2], fy * pc0[:, 1] / pc0[:, 2]], axis=1)
        img = np.stack([fx * pc1[:, 0] / pc1[:, 2], fy * pc1[:, 1] / pc1[:, 2]], axis=1) - uv0
        n = np.linalg.norm(img, axis=1)
        ok = n >= 1e-6
        cos = (img[ok] @ want) / n[ok]
        charge[ok] = self.config.stud_nats * self.config.iou_scale * min(conf, 1.0) * (1.0 - cos) / 2
        return charge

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

    def merge(self, results: list[PoseResult]) -> list[PoseResult]:
        """Estimates of the same block (centres closer than ``merge_fraction`` of the smaller footprint
        side) reduced to the highest-scoring one; failed results are kept at the end."""
        return self._merge(results)

    def _merge(self, results: list[PoseResult]) -> list[PoseResult]:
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
