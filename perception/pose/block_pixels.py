"""The block's pixels in a detection's window, and the occluders around them.

Pixels whose world point lies between ``table_margin`` and ``max_height`` above the table are block
pixels; the detection keeps those it owns (or a segmenter's mask), without speckle, in its largest
connected regions. Pixels without depth or higher than ``max_height`` are occluders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from perception.camera import CameraModel
from perception.pose.config import PoseConfig


@dataclass(frozen=True)
class BlockPixels:
    """One detection's pixels in its window (h, w) of the image.

    Attributes:
        window_points: (h, w, 3) world points of the window (m), NaN where there is no depth.
        heights: (h, w) height of every point above the table plane (m), NaN without depth.
        mask: (h, w) bool: the block's pixels.
        above_table: (h, w) bool: pixels of any block (between ``table_margin`` and ``max_height``
            above the table), and a segmenter's mask.
        occluder: (h, w) bool: pixels without depth or at least ``max_height`` above the table.
        owned: (h, w) bool: the pixels the detection owns (nearest box centre), and a segmenter's mask.
        points: (n, 3) world points of the block's pixels (m).
        count: n, the number of the block's pixels.
    """

    window_points: np.ndarray
    heights: np.ndarray
    mask: np.ndarray
    above_table: np.ndarray
    occluder: np.ndarray
    owned: np.ndarray
    points: np.ndarray
    count: int

    @property
    def dont_care(self) -> np.ndarray:
        """(h, w) bool: the pixels the silhouette fit ignores, those of other detections and the
        occluders (none of the block's own)."""
        return (~self.owned | self.occluder) & ~self.mask

    @property
    def block_heights(self) -> np.ndarray:
        """(n,) heights of the block's pixels above the table (m)."""
        return self.heights[self.mask]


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


def find_block_pixels(
    window_points: np.ndarray,
    table_z: float,
    owned: np.ndarray,
    given: np.ndarray | None,
    config: PoseConfig,
) -> BlockPixels | None:
    """The block's pixels in a detection's window.

    Args:
        window_points: (h, w, 3) world points of the window (m), NaN where there is no depth.
        table_z: height of the table plane (m).
        owned: (h, w) bool: the pixels the detection owns.
        given: (h, w) bool: a segmenter's mask of the detection, or None (the pixels come from the
            depth: above the table, owned, a 3x3 median against speckle).
        config: the estimator's settings (``table_margin``, ``max_height``, ``smooth_sigma``,
            ``keep_fraction``).

    Returns:
        The pixels, or None when the window holds no region of block pixels.
    """
    cfg = config
    heights = window_points[..., 2] - table_z
    hm = _smooth_heights(heights, cfg.smooth_sigma) if cfg.smooth_sigma > 0 else heights  # for the mask only
    with np.errstate(invalid="ignore"):
        block = (hm > cfg.table_margin) & (hm < cfg.max_height)
        occluder = ~np.isfinite(hm) | (hm >= cfg.max_height)
    if given is not None:
        # a segmenter's mask: its pixels with depth, whatever their measured height; the box
        # ownership does not cut it
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(heights) & (heights < cfg.max_height)
        m = (given & valid).astype(np.uint8)
        owned = owned | given
        block = block | given
    else:
        m = (owned & block).astype(np.uint8)
        m = cv2.medianBlur(m, 3) & block.astype(np.uint8)  # the median may switch on a pixel without depth
    # regions: found on the mask with one-pixel gaps closed (a row of pixels without depth or a
    # noisy low reading can cut a block in two); kept: the largest and those at least
    # ``keep_fraction`` of its size (speckle and a neighbour's corner are smaller)
    closed = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    if n <= 1:
        return None
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = 1 + np.nonzero(areas >= cfg.keep_fraction * areas.max())[0]
    kept = np.zeros(n, bool)
    kept[keep] = True
    mask = kept[lab] & (m > 0)
    return BlockPixels(
        window_points=window_points,
        heights=heights,
        mask=mask,
        above_table=block,
        occluder=occluder,
        owned=owned,
        points=window_points[mask],
        count=int(mask.sum()),
    )


def runs_into_occluder(pixels: BlockPixels, camera: CameraModel, config: PoseConfig) -> bool:
    """Whether the block's pixels touch an occluder (``occluded_contact`` pixels within 2 px): pixels
    without depth or too high that survive a 5x5 opening (the sensor's dropout along edges and its
    speckle do not), or another detection's block pixels nearer the camera than the block's median
    distance less ``front_margin``.

    Args:
        pixels: the block's pixels.
        camera: the ``perception.camera.CameraModel`` of the image.
        config: the estimator's settings (``occluded_contact``, ``front_margin``).
    """
    cfg = config
    m = pixels.mask
    k = np.ones((5, 5), np.uint8)
    solid = cv2.morphologyEx(pixels.occluder.astype(np.uint8), cv2.MORPH_OPEN, k).astype(bool)
    ring = cv2.dilate(m.astype(np.uint8), k).astype(bool) & ~m
    if cfg.front_margin > 0:
        other = ring & pixels.above_table & ~pixels.owned
        if other.any():
            cam_p = np.asarray(camera.position, dtype=float)
            near = float(np.median(np.linalg.norm(pixels.points - cam_p, axis=1)))
            front = np.zeros_like(other)
            front[other] = np.linalg.norm(pixels.window_points[other] - cam_p, axis=1) < near - cfg.front_margin
            solid |= front
    return int((ring & solid).sum()) >= cfg.occluded_contact
