"""Block pose from an RGB-D frame: detections + depth point cloud -> class, position, yaw, resting face.

Pure numpy + OpenCV (no torch, no ``megapick``). Per detection:

1. **Points.** Pixels inside the (padded) detection box whose world point lies between
   ``table_margin`` and ``max_height`` above the table plane. Pixels inside several boxes belong to the
   detection whose box centre is nearest (normalised by box size): this separates touching blocks.
   Speckle from depth noise is removed with a morphological opening, and only the largest connected
   region is kept.
2. **Measurement.** Height of the top (a high percentile of the point heights) and the top-view
   footprint (principal axes of the ground-plane points, with the depth-noise covariance along the
   viewing rays subtracted; extents from robust percentiles).
3. **Hypothesis.** Every (class, resting shape) pair is scored by the detector's class and face
   probabilities and by how well its footprint and height match the measurement, so the measured
   dimensions confirm or correct the detector's class.
4. **Silhouette fit.** ``(x, y, yaw)`` are refined by maximising the overlap of the projected model of
   the chosen hypothesis (and of the shapes of the same size, which the silhouette decides between;
   and, when the block's pixels run into an occluder or a block in front, of the best larger
   hypothesis, since the measured extents are then those of the visible part) with the observed
   above-table mask in the image (or a segmenter's mask; union of convex pieces with a linear edge ramp,
   soft IoU on a pixel sub-grid), by a batched pattern search. The image silhouette is sharp to a pixel
   where the noisy depth is not.
   Cost: the pixels and the model are converted once per fit (:class:`_Silhouette`), so that one
   evaluation of a batch of poses is a fixed handful of numpy operations; a pose's hull order (which
   corners outline each piece) is found with OpenCV and reused for the neighbours of a search point as
   long as it still outlines them.
5. **Merge.** Estimates of the same block (centres closer than half the smaller footprint side) are
   merged, the higher score kept.

Resting shapes: a block resting in a pose occupies an axis-aligned box (before yaw) of footprint
``(fx, fy)`` and height ``h``; its frame origin (the centre of its bottom face) sits at ``origin_offset``
from the box's ground-centre, before yaw. ``position`` reported is the block-frame origin (as the
simulator's poses give it); ``center`` is the ground point under the box's centre (independent of how
the block is flipped). Yaw is reported modulo the model's symmetry (pi, or pi/2 for a square footprint; 2 pi
for an asymmetric model or a block lying on a side, whose origin is off the footprint's centre).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import cv2
import numpy as np

from perception.errors import PerceptionError

log = logging.getLogger(__name__)

FACE_GROUPS = ("upright", "upside_down", "side")
RESTING_NAMES = ("upright", "upside_down", "side_x_pos", "side_x_neg", "side_y_pos", "side_y_neg")


def face_group(resting: str) -> str:
    """``"upright"``, ``"upside_down"`` or ``"side"`` for a resting pose name."""
    if resting in ("upright", "upside_down"):
        return resting
    if resting.startswith("side"):
        return "side"
    raise PerceptionError(f"unknown resting pose {resting!r}; known: {', '.join(RESTING_NAMES)}")


@dataclass(frozen=True, eq=False)
class RestShape:
    """The box a block occupies in one resting pose, before yaw about the world z.

    Attributes:
        name: resting pose name (``"upright"``, ``"side_x_pos"``, ...).
        footprint: (fx, fy) extents along the world x and y before yaw (m).
        height: top of the box above the supporting surface (m).
        origin_offset: (3,) block-frame origin minus the box's ground-centre, before yaw (m).
        pieces: convex pieces of the block's silhouette model, each (k, 3) vertices relative to the
            box's ground-centre before yaw (m); empty: the box itself.
    """

    name: str
    footprint: tuple[float, float]
    height: float
    origin_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pieces: tuple[np.ndarray, ...] = ()

    def model_pieces(self) -> tuple[np.ndarray, ...]:
        """The silhouette model's convex pieces ((k, 3) each; the box when none were given)."""
        if self.pieces:
            return self.pieces
        fx, fy = self.footprint
        box = np.array([[sx * fx / 2, sy * fy / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, self.height)])
        return (box,)

    @property
    def group(self) -> str:
        return face_group(self.name)

    @property
    def off_centre(self) -> bool:
        """The origin (bottom-face centre) is off the footprint's centre: a block lying on a side, whose
        half turn is another pose."""
        return float(np.linalg.norm(self.origin_offset[:2])) > 1e-4


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def default_rest_rotation(name: str) -> np.ndarray:
    """Surface <- block rotation (3, 3) of a resting pose, in this module's default convention.

    ``side_x_pos`` lies on its +x face (block +x points down), ``side_y_neg`` on its -y face, and so on;
    ``upside_down`` is a half turn about the block x axis. The catalog may use other rotations: pass
    its shapes through :func:`rest_shape_from_rotation` then.
    """
    table = {
        "upright": np.eye(3),
        "upside_down": _rot_x(math.pi),
        "side_x_pos": _rot_y(math.pi / 2),  # block +x -> world -z
        "side_x_neg": _rot_y(-math.pi / 2),
        "side_y_pos": _rot_x(-math.pi / 2),  # block +y -> world -z
        "side_y_neg": _rot_x(math.pi / 2),
    }
    if name not in table:
        raise PerceptionError(f"unknown resting pose {name!r}; known: {', '.join(table)}")
    return table[name]


def rest_shape_from_rotation(
    name: str, dims: Sequence[float], rotation: np.ndarray, pieces: Sequence[np.ndarray] = ()
) -> RestShape:
    """The resting box of a block of bounding box ``dims`` (x, y, z) (m; origin at the centre of the
    bottom face) turned by ``rotation`` (3, 3) surface <- block and set down on the surface.

    ``pieces``: optional convex pieces of the block's shape, (k, 3) vertices in the block frame each;
    they are turned and moved into the shape's frame (relative to the ground-centre)."""
    X, Y, Z = (float(d) for d in dims)
    R = np.asarray(rotation, dtype=float)
    corners = np.array([[sx * X / 2, sy * Y / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, Z)])
    w = corners @ R.T
    lo, hi = w.min(axis=0), w.max(axis=0)
    ground_centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return RestShape(
        name=name,
        footprint=(float(hi[0] - lo[0]), float(hi[1] - lo[1])),
        height=float(hi[2] - lo[2]),
        origin_offset=tuple(float(v) for v in (-ground_centre)),
        pieces=tuple(np.asarray(pc, dtype=float) @ R.T - ground_centre for pc in pieces),
    )


def default_rest_shapes(
    class_dims: Mapping[str, Sequence[float]], rests: Sequence[str] = ("upright", "upside_down", "side_x_pos")
) -> dict[str, tuple[RestShape, ...]]:
    """Resting shapes of every class from its bounding box alone (default rotations, see
    :func:`default_rest_rotation`)."""
    out = {}
    for name, dims in class_dims.items():
        if len(dims) != 3 or not all(float(d) > 0 for d in dims):
            raise PerceptionError(f"class {name!r}: dims must be three positive sizes (m), got {dims}")
        out[name] = tuple(rest_shape_from_rotation(r, dims, default_rest_rotation(r)) for r in rests)
    return out


@dataclass(frozen=True)
class MaskPatch:
    """A detection's pixels in a window of the image: ``mask`` (h, w) bool whose top-left pixel is
    ``(u0, v0)``."""

    u0: int
    v0: int
    mask: np.ndarray

    def window(self, u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
        """The mask on the image window ``[v0:v1, u0:u1]`` (False outside the patch)."""
        out = np.zeros((v1 - v0, u1 - u0), dtype=bool)
        h, w = self.mask.shape
        a0, b0 = max(u0, self.u0), max(v0, self.v0)
        a1, b1 = min(u1, self.u0 + w), min(v1, self.v0 + h)
        if a0 < a1 and b0 < b1:
            src = self.mask[b0 - self.v0 : b1 - self.v0, a0 - self.u0 : a1 - self.u0]
            out[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0] = src
        return out


class DetectionLike(Protocol):
    """What pose estimation reads from a detection (a :class:`Detection` is one)."""

    box: tuple[float, float, float, float]
    cls: str
    score: float
    class_probs: np.ndarray
    face_probs: np.ndarray
    # optional: ``up_dir`` (2,), the image direction of a lying block's studs (see perception.classifier)


@dataclass(frozen=True)
class PoseConfig:
    """Settings of :class:`PoseEstimator`.

    Attributes:
        table_margin: a point counts as block when this far above the table plane (m).
        max_height: points higher than this above the table are occluders, ignored (m).
        box_pad: detection boxes are grown by this many pixels on each side ...
        box_pad_fraction: ... plus this fraction of their larger side (a detector's box may be short).
        min_pixels: fewer block pixels than this -> status ``TOO_FEW_POINTS``.
        depth_sigma: depth noise at 1 m (m, standard deviation along the optical axis; it grows with
            the square of the depth), for the covariance correction.
        height_percentile: percentile of point heights taken as the top of the block.
        dim_sigma: tolerance of the footprint extents in the hypothesis score (m).
        height_sigma: tolerance of the height in the hypothesis score (m).
        weight_detector: weight of the detector's log-probabilities against the dimension score.
        refine: run the silhouette fit.
        refine_iters: rounds of the silhouette pattern search.
        refine_pixels: about this many pixels (a regular sub-grid of the box) enter the fit.
        empty_weight: in the fit of a block that is not upright, weight of model pixels seen at table
            height (its open underside shows the inner wall at table height), against 1 for a block
            pixel the model misses.
        iou_scale: among shapes of the same size, a silhouette IoU better by this much counts as
            much as a detector log-probability better by one.
        merge_fraction: centres closer than this fraction of the smaller footprint side are one block.
        noise_gain: the tolerance ``dim_sigma`` of the footprint is combined (in quadrature) with this
            many times the depth noise at the block's distance (``depth_sigma * z**2``).
        height_noise_gain: the same for ``height_sigma``.
        keep_fraction: connected regions of the block mask at least this fraction of the largest one
            are kept (the rest is speckle or a neighbour's corner).
        smooth_sigma: for the block mask only, the heights are smoothed with a Gaussian of this many
            pixels (normalised over the pixels with depth) before thresholding: the sensor's depth noise
            is independent per pixel and at the far end of the table (sigma 11-20 mm) as large as a
            flat block's height; the measured top height uses the raw points. 0 turns it off.
        stud_nats: a fit whose studs point against the detection's ``up_dir`` (the image direction of
            a lying block's +z axis, from the crop classifier) costs this many nats (times the
            direction's confidence, its length), one at right angles half of it.
        yaw_scan: before the fit, this many yaws over the model's period are scored at the start position;
            the best is added as a start when no start is within 15 deg of it (0: off).
        stud_confident: with a stud direction at least this long (confident), the starts whose studs
            point the other way are not fitted.
        prune_nats: among shapes of the same size, those whose prior (log-probability of class and face)
            is more than this below the best one's are not fitted (they would need a silhouette IoU
            better by ``prune_nats * iou_scale`` to win).
        max_hypotheses: fit at most this many of those shapes, best ranked first (0: no limit); 1 gives
            a quick check of a detection (is there a block that fits?) at the cost of one fit.
        size_nats: when the block's pixels run into an occluder (see ``occluded_contact``), the best
            hypothesis of a larger size in the same face group is fitted too if its score (prior and
            dimensions) is within this many nats of the chosen one's; the silhouette decides (0: off).
            Measured on the tuning seeds (docs/perception.md): a 1x4 behind a patch or the arm was
            taken for a 1x3.
        occluded_contact: pixels of an occluder within 2 px of the block's pixels that make its extents
            a lower bound: no depth or higher than ``max_height`` (after a 5x5 opening that removes the
            sensor's dropout along edges), or another detection's block pixels nearer the camera than
            the block's median distance less ``front_margin``.
        front_margin: see ``occluded_contact`` (m; 0: other blocks never count as occluders).
    """

    table_margin: float = 0.008
    max_height: float = 0.15
    box_pad: int = 3
    box_pad_fraction: float = 0.0
    min_pixels: int = 12
    depth_sigma: float = 0.007
    height_percentile: float = 93.0
    dim_sigma: float = 0.010
    height_sigma: float = 0.007
    weight_detector: float = 1.0
    refine: bool = True
    refine_iters: int = 40
    refine_pixels: int = 350
    empty_weight: float = 0.15
    iou_scale: float = 0.02
    merge_fraction: float = 0.5
    noise_gain: float = 3.0
    height_noise_gain: float = 1.0
    keep_fraction: float = 0.3
    smooth_sigma: float = 0.0
    stud_nats: float = 3.0
    stud_confident: float = 0.8
    yaw_scan: int = 12
    prune_nats: float = 2.3
    max_hypotheses: int = 0
    size_nats: float = 1.5
    occluded_contact: int = 3
    front_margin: float = 0.02


class PoseStatus(Enum):
    OK = "ok"
    TOO_FEW_POINTS = "too_few_points"
    NOT_CONFIRMED = "not_confirmed"  # a weak detection whose fit did not confirm it (see PoseTask)


CONFIRM_QUICK_MARGIN = 0.05  # a weak detection's one-hypothesis fit may fall this far short of confirm_iou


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
        up = getattr(det, "up_dir", None)
        return cls(
            box=tuple(float(b) for b in det.box),
            cls=str(det.cls),
            score=float(det.score),
            class_probs=np.asarray(det.class_probs, dtype=float),
            face_probs=np.asarray(det.face_probs, dtype=float),
            up_dir=None if up is None else np.asarray(up, dtype=float),
        )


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
        yaw: yaw (rad) in (-pi, pi], world <- block = Rz(yaw) @ resting rotation.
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


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return float(-((-a + math.pi) % (2 * math.pi) - math.pi))


def yaw_error(a: float, b: float, period: float) -> float:
    """Smallest absolute difference (rad) of two yaws modulo ``period`` (2 pi, pi or pi/2)."""
    d = (a - b) % period
    return float(min(d, period - d))


def footprint_period(footprint: Sequence[float], tol: float = 0.004) -> float:
    """Yaw symmetry of a rectangle: pi/2 for a square (within ``tol`` m), else pi."""
    return math.pi / 2 if abs(footprint[0] - footprint[1]) < tol else math.pi


def _smooth_heights(h: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing of a height image (H, W) with NaN holes (normalised convolution; holes stay
    NaN)."""
    valid = np.isfinite(h)
    k = int(2 * math.ceil(2.5 * sigma) + 1)
    num = cv2.GaussianBlur(np.where(valid, h, 0.0).astype(np.float32), (k, k), sigma)
    den = cv2.GaussianBlur(valid.astype(np.float32), (k, k), sigma)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    out[~valid] = np.nan
    return out


def _percentile(a: np.ndarray, q: float | Sequence[float]) -> np.ndarray:
    """``np.percentile(a, q, axis=0)`` (linear interpolation) by a partial sort: the same values at a
    fraction of the cost on short arrays."""
    a = np.asarray(a)
    n = a.shape[0]
    qs = np.atleast_1d(np.asarray(q, dtype=float))
    pos = qs / 100.0 * (n - 1)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, n - 1)
    part = np.partition(a, np.unique(np.concatenate([lo, hi])), axis=0)
    t = (pos - lo).reshape((-1,) + (1,) * (a.ndim - 1))
    x, y = part[lo], part[hi]
    # numpy's lerp: from the nearer end
    out = np.where(t >= 0.5, y - (y - x) * (1 - t), x + (y - x) * t)
    return out if np.ndim(q) else out[0]


def _median(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=0)`` by a partial sort (the mean of the two middle values for an even count)."""
    a = np.asarray(a)
    n = a.shape[0]
    h = n // 2
    if n % 2:
        return np.partition(a, h, axis=0)[h]
    part = np.partition(a, (h - 1, h), axis=0)
    return (part[h - 1] + part[h]) / 2


def _asymmetric(pieces: Sequence[np.ndarray], tol: float = 0.002) -> bool:
    """True when the model is not symmetric under a half turn about the vertical (a piece off-centre)."""
    return any(float(np.linalg.norm(np.asarray(v)[:, :2].mean(axis=0))) > tol for v in pieces)


@functools.cache
def _cyclic(k: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """For a hull of m edges (m = 1..k) listed over k slots: the index of every slot's edge and of its
    end vertex in the hull's vertex list (the edges repeated cyclically)."""
    return {m: (np.arange(k) % m, (np.arange(k) + 1) % m) for m in range(1, k + 1)}


class _Silhouette:
    """The fit's objective for one shape and one detection: negative soft IoU of the projected model with
    the observed mask on the sampled pixels. Everything that does not depend on the pose (the model's
    vertices in camera terms, the pixels, the mask, the edge ramp) is converted once, so that the
    evaluation of a batch of poses is a few numpy operations whatever its size.

    The model is a union of convex pieces; the silhouette of a piece at a pose is the convex hull of its
    projected vertices, and a pixel's signed distance (px) to it is the smallest over the hull's edges.
    A hull's *order* (which corners outline the piece, in which sequence) is found with OpenCV; it may
    be reused for poses that moved too little to change it (the neighbours of a pattern-search point),
    and :meth:`still_hull` tells whether it still outlines a moved pose.

    Args:
        pieces: convex pieces (k, 3) each, world heights, centred at the origin before the pose.
        pix: (N, 2) pixel coordinates taken into account; obs: (N,) observed mask (0/1) there.
        cam: (R world<-cam, t, fx, fy, cx, cy).
        ramp: width (px) of the linear edge ramp (the spacing of the sampled pixels keeps it smooth).
        empty_weight: weight of model pixels observed at table height (< 1: a lying block's open
            underside, which shows the table-level inner wall, costs less than a missed block pixel).
    """

    def __init__(
        self,
        pieces: Sequence[np.ndarray],
        pix: np.ndarray,
        obs: np.ndarray,
        cam: tuple,
        ramp: float = 1.0,
        empty_weight: float = 1.0,
    ) -> None:
        R, t, fx, fy, cx, cy = cam
        R = np.asarray(R, dtype=float)
        pieces = [np.asarray(v, dtype=float) for v in pieces]
        self.sizes = [len(v) for v in pieces]
        self.starts = [int(s) for s in np.cumsum([0, *self.sizes[:-1]])][: len(self.sizes)]
        self.K = sum(self.sizes)
        V = np.concatenate(pieces) if pieces else np.zeros((0, 3))
        pix = np.asarray(pix, dtype=float)
        # pixels relative to their mean (float32 keeps 1e-5 px there)
        self.origin = pix.mean(axis=0) if len(pix) else np.zeros(2)
        # camera coordinates of a vertex at pose (x, y, yaw): x' R[0] + y' R[1] + (z R[2] - t R), with
        # (x', y') the vertex turned by yaw and moved by (x, y); as homogeneous image coordinates
        # (fx X + cx' Z, fy Y + cy' Z, Z): [cos, sin, x, y, 1] @ M, three columns per vertex
        K_ = np.array([[fx, 0.0, cx - self.origin[0]], [0.0, fy, cy - self.origin[1]], [0.0, 0.0, 1.0]])
        r0, r1 = R[0], R[1]
        vx, vy = V[:, 0:1], V[:, 1:2]
        c0 = V[:, 2:3] * R[2] - np.asarray(t, dtype=float) @ R
        rows = [vx * r0 + vy * r1, vx * r1 - vy * r0, np.tile(r0, (self.K, 1)), np.tile(r1, (self.K, 1)), c0]
        M = np.stack([r @ K_.T for r in rows])  # (5, K, 3)
        # image points as complex numbers u + i v: (Q @ Mc) / (Q @ Mz) for Q = [cos, sin, x, y, 1] (n, 5)
        self.Mc, self.Mz = M[..., 0] + 1j * M[..., 1], np.ascontiguousarray(M[..., 2])
        local = pix - self.origin
        self.pix = np.vstack([local[:, 0], local[:, 1], np.ones(len(pix))]).astype(np.float32)  # (3, N)
        obs = np.asarray(obs, dtype=float)
        self.weights = np.stack([obs, np.ones_like(obs)], axis=1)  # (N, 2): covered & observed, covered
        self.obs_sum = float(obs.sum())
        self.inv_ramp = 1.0 / float(ramp)
        self.empty_weight = float(empty_weight)
        piece = np.repeat(np.arange(len(self.sizes)), self.sizes)
        self.other_piece = piece[:, None] != piece[None, :]  # (K, K): edge slot and vertex of different pieces
        self.mean_of_piece = (piece[:, None] == np.arange(len(self.sizes))[None, :]) / np.asarray(self.sizes, float)
        self._cyclic = [_cyclic(k) for k in self.sizes]
        self._set_widths([0] * len(self.sizes))
        self.evaluations = 0  # batched cost evaluations (for profiling)

    def _set_widths(self, widths: Sequence[int]) -> None:
        """The edge slots evaluated: the first ``widths[j]`` of piece j's (the most edges of any of its
        hulls so far; a hull's edges are repeated cyclically over its piece's slots, so these are all of
        them)."""
        self.widths = [int(w) for w in widths]
        pieces = zip(self.starts, self.widths, strict=True)
        slots = np.concatenate([np.zeros(0, np.int64), *(s0 + np.arange(w) for s0, w in pieces)])
        self.cols = np.concatenate([slots, self.K + slots]).astype(np.int64)
        self.E = len(slots)

    @staticmethod
    def _q(P: np.ndarray) -> np.ndarray:
        Q = np.empty((len(P), 5))
        np.cos(P[:, 2], out=Q[:, 0])
        np.sin(P[:, 2], out=Q[:, 1])
        Q[:, 2:4] = P[:, :2]
        Q[:, 4] = 1.0
        return Q

    def project(self, P: np.ndarray) -> np.ndarray:
        """Image points (n, K) of the model's vertices at poses P (n, 3) = (x, y, yaw), relative to
        ``origin``, as complex numbers u + i v (px)."""
        Q = self._q(P)
        return (Q @ self.Mc) / (Q @ self.Mz)

    def hulls(self, z: np.ndarray) -> np.ndarray:
        """The hull order (n, 2 K) at the projected poses ``z`` (n, K) (see :meth:`project`): start
        vertex (columns 0..K-1) and end vertex (columns K..2K-1) of an edge of piece j in the columns of
        piece j's vertices, the hull's edges repeated cyclically; every hull runs with its inside on the
        left."""
        n = len(z)
        a = np.empty((n, self.K), np.int64)
        b = np.empty((n, self.K), np.int64)
        width = list(self.widths)
        for j, (s0, k) in enumerate(zip(self.starts, self.sizes, strict=True)):
            pts = np.empty((n, k, 2), np.float32)
            pts[..., 0] = z[:, s0 : s0 + k].real
            pts[..., 1] = z[:, s0 : s0 + k].imag
            cyc = self._cyclic[j]
            for i in range(n):
                h = cv2.convexHull(pts[i], returnPoints=False).reshape(-1) + s0
                m = len(h)
                width[j] = max(width[j], m)
                ia, ib = cyc[m]
                a[i, s0 : s0 + k] = h[ia]
                b[i, s0 : s0 + k] = h[ib]
        # orientation: every edge of a convex outline turns the same way about an inner point (the
        # piece's vertex mean); a hull the wrong way round has its edges reversed
        rows = np.arange(n)[:, None]
        first = np.asarray(self.starts)
        c = z @ self.mean_of_piece  # (n, pieces)
        turn = (np.conj(z[rows, a[:, first]] - c) * (z[rows, b[:, first]] - c)).imag
        for i, j in zip(*np.nonzero(turn < 0), strict=True):
            s0, k = self.starts[j], self.sizes[j]
            a[i, s0 : s0 + k], b[i, s0 : s0 + k] = b[i, s0 : s0 + k], a[i, s0 : s0 + k].copy()
        if width != self.widths:
            self._set_widths(width)
        return np.concatenate([a, b], axis=1)

    def still_hull(self, z: np.ndarray, order: np.ndarray, tol: float = 1e-4) -> np.ndarray:
        """(n,) bool: the order (n, 2 K) still outlines the projected poses ``z`` (n, K): every vertex of a
        piece is on the inner side of every one of its edges (cross product to ``tol`` px**2)."""
        rows = np.arange(len(z))[:, None]
        pa = z[rows, order[:, : self.K]]  # (n, K)
        e = z[rows, order[:, self.K :]] - pa
        cross = (np.conj(e)[:, :, None] * (z[:, None, :] - pa[:, :, None])).imag  # (n, edges, vertices)
        return ((cross >= -tol) | self.other_piece).all(axis=(1, 2))

    def cost(self, P: np.ndarray, order: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Negative soft IoU (n,) at poses P (n, 3); the hull order used (``order`` when given, see
        :meth:`hulls`; computed when None) and the projected vertices (n, K) (see :meth:`project`)."""
        self.evaluations += 1
        n = len(P)
        z = self.project(P)
        if not self.K:  # no model above the mask's floor: it covers nothing
            return np.zeros(n), np.zeros((n, 0), np.int64), z
        if order is None:
            order = self.hulls(z)
        E = self.E
        g = np.take(z, order[:, self.cols].T + np.arange(n) * self.K)  # (2E, n): every edge's start, then its end
        pa = g[:E]
        e = g[E:] - pa
        # inward unit normal i e / |e| (the hulls run with their inside on the left), scaled by the ramp;
        # the offset + 1/2: the coverage before clipping
        nrm = e * (1j * self.inv_ramp / (np.abs(e) + 1e-12))
        A = np.empty((E, n, 3), np.float32)
        A[..., 0] = nrm.real
        A[..., 1] = nrm.imag
        A[..., 2] = 0.5 - (pa * np.conj(nrm)).real
        d = (A.reshape(E * n, 3) @ self.pix).reshape(E, n, -1)  # ramp-scaled signed distances + 1/2
        cov, e0 = None, 0
        for w in self.widths:  # inside a piece: inside all its edges
            dj = d[e0 : e0 + w].min(axis=0)
            cov = dj if cov is None else np.maximum(cov, dj, out=cov)  # inside the model: inside a piece
            e0 += w
        np.maximum(cov, 0.0, out=cov)
        np.minimum(cov, 1.0, out=cov)  # the model's soft coverage of every pixel
        inter, covered = (cov.astype(np.float64) @ self.weights).T
        union = inter + self.empty_weight * (covered - inter) + (self.obs_sum - inter)
        return -inter / np.maximum(union, 1e-6), order, z


_PATTERN = np.array(  # the moves of one pattern-search round (the current point's cost is known)
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 1, 0], [-1, -1, 0]],
    dtype=float,
)


def _pattern_search(
    P0: np.ndarray,
    sil: _Silhouette,
    max_rounds: int,
    step0: tuple[float, float, float] = (0.004, 0.004, math.radians(6.0)),
    min_step: float = 2.5e-4,
    init: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Batched pattern search of ``sil``'s cost from each start in P0 (m, 3) until the position step is
    below ``min_step`` (m); returns the final poses (m, 3) and costs (m,). ``init``: the starts' costs
    (m,) and hull orders (m, 2 K) when already evaluated (``sil.cost(P0)[:2]``).

    Every round evaluates the moves of :data:`_PATTERN` around every active point at once; a point
    moves to its best neighbour when that is better, else its step halves."""
    P = P0.astype(float).copy()
    step = np.tile(np.asarray(step0, dtype=float), (len(P), 1))
    cost, order = (np.array(init[0], dtype=float), np.array(init[1])) if init is not None else sil.cost(P)[:2]
    k = len(_PATTERN)
    ids = np.arange(len(P))  # the active points: position step not yet below min_step
    for _ in range(max_rounds):
        if not len(ids):
            break
        cand = (P[ids, None, :] + _PATTERN[None] * step[ids, None, :]).reshape(-1, 3)
        # the neighbours reuse their centre's hull order (a step of a few mm or degrees seldom
        # changes which corners outline a piece)
        cc, _, uv = sil.cost(cand, np.repeat(order[ids], k, axis=0))
        rows = np.arange(0, len(cc), k) + cc.reshape(-1, k).argmin(axis=1)
        better = cc[rows] < cost[ids] - 1e-9
        mi, rows = ids[better], rows[better]
        step[ids[~better]] /= 2
        if len(mi):
            # the cost at a point that moved is exact when the reused order still outlines it (the
            # usual case); where it does not, the order is found again and the cost evaluated again,
            # and the move is undone (the step halves) unless that cost is still better: a cost
            # found with an order that is no longer the outline can be too good, and the search would
            # go to and fro between two points
            redo = ~sil.still_hull(uv[rows], order[mi])
            if redo.any():
                ri, rr = mi[redo], rows[redo]
                c_new, o_new, _ = sil.cost(cand[rr])
                ok = c_new < cost[ri] - 1e-9
                order[ri[ok]] = o_new[ok]
                cost[ri[ok]] = c_new[ok]
                P[ri[ok]] = cand[rr[ok]]
                step[ri[~ok]] /= 2
                mi, rows = mi[~redo], rows[~redo]
            P[mi] = cand[rows]
            cost[mi] = cc[rows]
        ids = ids[step[ids, 0] >= min_step]
    return P, cost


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
