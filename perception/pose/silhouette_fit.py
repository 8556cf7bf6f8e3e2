"""The silhouette fit of one detection's candidate shapes: (x, y, yaw) that best overlap its mask.

Objective: soft IoU of the projected model (union of convex pieces, linear edge ramp as wide as the
pixel sampling, :class:`~perception.pose.silhouette._Silhouette`) with the observed above-table mask,
on a regular sub-grid of about ``refine_pixels`` pixels. Search: a batched pattern search
(:func:`~perception.pose.pattern_search._pattern_search`) from the measured long-axis direction and the
turns the shape's symmetry cannot tell apart, and the best of a scan of yaws. With ``up_dir`` (the
predicted image direction of a lying block's studs) a fit whose studs point the other way is charged
``stud_nats`` (in IoU units, times ``iou_scale``) when the fits are compared.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from perception.camera import CameraModel
from perception.pose.angles import wrap_angle
from perception.pose.config import PoseConfig
from perception.pose.pattern_search import _pattern_search
from perception.pose.rest_shape import RestShape
from perception.pose.silhouette import _Silhouette
from perception.pose.symmetry import _asymmetric, footprint_period

#: The camera as the silhouette sees it: (R world <- cam (3, 3), t (3,) (m), fx, fy, cx, cy (px)).
CameraTerms = tuple[np.ndarray, np.ndarray, float, float, float, float]


class ShapeFit(NamedTuple):
    """The best fit of one or more candidate shapes.

    Attributes:
        shape: the shape fitted best.
        xy: (2,) ground point under its box centre, world (m).
        yaw: its yaw (rad), not wrapped.
        iou: silhouette IoU of the fit (0..1).
        charged_iou: ``iou`` less the stud-direction charge (IoU units): what the fits are compared by.
    """

    shape: RestShape
    xy: np.ndarray
    yaw: float
    iou: float
    charged_iou: float


@dataclass(frozen=True)
class FitPixels:
    """The pixels the fit evaluates.

    Attributes:
        pix: (N, 2) image coordinates (u, v) (px).
        obs: (N,) the observed mask there (0 or 1).
        stride: spacing of the sub-grid they lie on (px).
    """

    pix: np.ndarray
    obs: np.ndarray
    stride: int


def sample_pixels(mask: np.ndarray, dontcare: np.ndarray, offset: tuple[int, int], count: int) -> FitPixels:
    """A regular sub-grid of about ``count`` of a window's pixels that are not ``dontcare``.

    Args:
        mask: (h, w) bool: the observed block pixels of the window.
        dontcare: (h, w) bool: pixels left out.
        offset: image coordinates (u0, v0) of the window's top-left pixel.
        count: about this many pixels are taken.
    """
    care = ~dontcare
    stride = max(1, int(math.ceil(math.sqrt(care.sum() / count))))
    vv, uu = np.nonzero(care[::stride, ::stride])
    vv, uu = vv * stride, uu * stride
    pix = np.stack([uu + offset[0], vv + offset[1]], axis=1).astype(np.float64)
    obs = mask[vv, uu].astype(np.float64)
    return FitPixels(pix=pix, obs=obs, stride=stride)


def camera_terms(camera: CameraModel) -> CameraTerms:
    """The camera's pose and intrinsics as the silhouette takes them."""
    T = np.asarray(camera.T_world_cam, dtype=float)
    return (T[:3, :3], T[:3, 3], float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))


def stud_charge(
    shape: RestShape,
    params: np.ndarray,
    up_dir: np.ndarray | None,
    cam: CameraTerms,
    table_z: float,
    config: PoseConfig,
) -> np.ndarray:
    """Cost (IoU units, (m,)) of fits ``params`` (m, 3) = (x, y, yaw) whose studs disagree with ``up_dir``
    (the predicted image direction (2,) of a lying block's studs, its length the confidence; None: no
    charge)."""
    charge = np.zeros(len(params))
    off = np.asarray(shape.origin_offset[:2], dtype=float)
    conf = 0.0 if up_dir is None else float(np.linalg.norm(up_dir))
    if conf < 1e-3 or not shape.off_centre or config.stud_nats <= 0 or not len(params):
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
    charge[ok] = config.stud_nats * config.iou_scale * min(conf, 1.0) * (1.0 - cos) / 2
    return charge


def _model_above_floor(shape: RestShape, floor: float, table_z: float) -> list[np.ndarray]:
    """The shape's convex pieces (k, 3) at world heights, cut at ``floor`` above the table (the lowest
    ``floor`` of the block is not in the mask); pieces that do not rise above it are left out."""
    pieces = []
    for pc in shape.model_pieces():
        v = np.asarray(pc, dtype=float).copy()
        v[:, 2] = np.maximum(v[:, 2], floor) + table_z
        if v[:, 2].max() > table_z + floor + 1e-4:
            pieces.append(v)
    return pieces


def _start_poses(
    shape: RestShape, xy0: np.ndarray, yaw0: float, asym: bool, warm: bool, has_up: bool
) -> tuple[np.ndarray, int]:
    """The starts (m, 3) of the search, and how many there are before the half or quarter turns.

    Every start has the measured position; the yaws are ``yaw0`` and the turns the footprint cannot
    tell apart (a square's 45 deg, a nearly square one's 90 deg; none when ``warm``), each with its half
    turn when that is another pose (an asymmetric model; a lying block with a stud direction, whose
    origin, its bottom face, is on the other side) or its quarter turns (an asymmetric model on a
    square footprint).
    """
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
    n_base = len(starts)
    if asym and square:
        # an asymmetric model on a square footprint (a 2x2 fillet): every quarter turn is another pose
        starts = [a + k * math.pi / 2 for k in range(4) for a in starts]
    elif asym or (shape.off_centre and has_up):
        starts += [a + math.pi for a in starts]
    return np.array([[xy0[0], xy0[1], a] for a in starts]), n_base


def _agreeing_with_studs(
    P: np.ndarray,
    n_base: int,
    shape: RestShape,
    up_dir: np.ndarray,
    cam: CameraTerms,
    table_z: float,
    config: PoseConfig,
) -> np.ndarray:
    """Of every start (m, 3) and its half turn (the second half of ``P``), the one whose studs agree
    better with a confident stud direction."""
    ch = stud_charge(shape, P, up_dir, cam, table_z, config)
    keep = [i if ch[i] <= ch[i + n_base] else i + n_base for i in range(n_base)]
    return P[keep]


def _scan_yaw(
    sil: _Silhouette,
    P: np.ndarray,
    xy0: np.ndarray,
    yaw0: float,
    period: float,
    shape: RestShape,
    up_dir: np.ndarray | None,
    cam: CameraTerms,
    table_z: float,
    config: PoseConfig,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Scan ``yaw_scan`` yaws over ``period`` at the start position in one batched evaluation, with the
    starts ``P`` (m, 3) in the same batch; add the best scanned yaw as a start when no start is within
    15 deg of it (the measured long axis can be far off: a partly hidden block).

    Returns:
        The starts (m', 3) and their costs (m',) and hull orders (m', 2 K) (the search begins from those).
    """
    scan = yaw0 + np.arange(config.yaw_scan) * period / config.yaw_scan
    S = np.column_stack([np.full(len(scan), xy0[0]), np.full(len(scan), xy0[1]), scan])
    c_all, o_all, _ = sil.cost(np.vstack([P, S]))
    sc = c_all[len(P) :] + stud_charge(shape, S, up_dir, cam, table_z, config)
    best_scan = int(np.argmin(sc))
    a = float(scan[best_scan])
    keep = np.arange(len(P))
    near = [abs(wrap_angle(a - b)) < math.radians(15.0) for b in P[:, 2]]
    if not any(near):
        P = np.vstack([P, [xy0[0], xy0[1], a]])
        keep = np.append(keep, len(keep) + best_scan)
    return P, (c_all[keep], o_all[keep])


def _fit_shape(
    shape: RestShape,
    pixels: FitPixels,
    xy0: np.ndarray,
    long_yaw: float,
    cam: CameraTerms,
    table_z: float,
    floor: float,
    config: PoseConfig,
    warm: bool,
    up_dir: np.ndarray | None,
) -> ShapeFit:
    """The best fit of one shape (see :func:`fit_shapes`)."""
    pieces = _model_above_floor(shape, floor, table_z)
    yaw0 = shape.yaw_for_long_axis(long_yaw)
    has_up = up_dir is not None and float(np.linalg.norm(up_dir)) > 1e-3
    asym = _asymmetric(pieces)
    P, n_base = _start_poses(shape, xy0, yaw0, asym, warm, has_up)
    if len(P) == 2 * n_base and has_up and float(np.linalg.norm(up_dir)) >= config.stud_confident:
        P = _agreeing_with_studs(P, n_base, shape, up_dir, cam, table_z, config)
    ew = config.empty_weight if shape.group != "upright" else 1.0
    init = None
    sil = _Silhouette(pieces, pixels.pix, pixels.obs, cam, float(pixels.stride), ew)
    if not warm and config.yaw_scan > 0:
        period = 2 * math.pi if (asym or shape.off_centre) else math.pi
        P, init = _scan_yaw(sil, P, xy0, yaw0, period, shape, up_dir, cam, table_z, config)
    step0 = (0.0015, 0.0015, math.radians(2.0)) if warm else (0.004, 0.004, math.radians(6.0))
    rounds = config.refine_iters // 2 if warm else config.refine_iters
    params, costs = _pattern_search(P, sil, rounds, step0=step0, init=init)
    charged = costs + stud_charge(shape, params, up_dir, cam, table_z, config)
    k = int(np.argmin(charged))
    return ShapeFit(
        shape=shape,
        xy=params[k, :2].copy(),
        yaw=float(params[k, 2]),
        iou=-float(costs[k]),
        charged_iou=-float(charged[k]),
    )


def fit_shapes(
    pixels: FitPixels,
    xy0: np.ndarray,
    long_yaw: float,
    shapes: Sequence[RestShape],
    cam: CameraTerms,
    table_z: float,
    config: PoseConfig,
    *,
    warm: bool = False,
    up_dir: np.ndarray | None = None,
    floor: float | None = None,
) -> ShapeFit:
    """Fit (x, y, yaw) of the candidate shapes to the observed mask; the best fit of any of them.

    Args:
        pixels: the pixels evaluated (:func:`sample_pixels`).
        xy0: (2,) measured footprint centre, world (m).
        long_yaw: measured direction of the footprint's long axis (rad).
        shapes: the candidate shapes, at least one.
        cam: the camera (:func:`camera_terms`).
        table_z: height of the table plane (m).
        config: the estimator's settings.
        warm: the start is already a fit of a shape of the same footprint: small steps, half the
            rounds, no extra turns of the footprint and no yaw scan.
        up_dir: (2,) predicted image direction of a lying block's studs (its length the confidence),
            or None.
        floor: the mask's floor above the table (m); None: ``table_margin`` (a segmenter's mask
            reaches the table: 0).
    """
    margin = config.table_margin if floor is None else floor
    best: ShapeFit | None = None
    for shape in shapes:
        fit = _fit_shape(shape, pixels, xy0, long_yaw, cam, table_z, margin, config, warm, up_dir)
        if best is None or fit.charged_iou > best.charged_iou:
            best = fit
    return best
