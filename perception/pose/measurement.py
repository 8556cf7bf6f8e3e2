"""What the depth says of a block before any model is fitted: top height and top-view footprint.

The footprint is the principal axes of the block's points on the ground plane, with the depth-noise
covariance along the viewing rays subtracted, and extents from robust percentiles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.camera import CameraModel
from perception.pose.order_statistics import _median, _percentile


@dataclass(frozen=True)
class Measurement:
    """A block measured from its points.

    Attributes:
        top: height of the block's top above the table (m; a high percentile of its points' heights).
        centre: (2,) top-view centre of the footprint, world xy (m).
        axes: (2, 2) principal axes of the footprint (columns, unit; the long one first).
        extents: (2,) footprint extents along the axes, (long, short) (m).
        depth: median depth of the points along the optical axis (m).
    """

    top: float
    centre: np.ndarray
    axes: np.ndarray
    extents: np.ndarray
    depth: float

    @property
    def long_yaw(self) -> float:
        """Direction of the long axis in the world xy plane (rad)."""
        return math.atan2(self.axes[1, 0], self.axes[0, 0])

    def depth_noise(self, depth_sigma: float) -> float:
        """The sensor's depth noise at the block's distance (m), for a noise of ``depth_sigma`` at 1 m
        (it grows with the square of the depth)."""
        return depth_sigma * self.depth**2


def top_height(heights: np.ndarray, percentile: float) -> float:
    """The ``percentile`` of the heights (n,) (m) of a block's points: its top above the table (m)."""
    return float(_percentile(heights, percentile))


def measure_footprint(
    pts: np.ndarray, camera: CameraModel, depth_sigma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Top-view footprint of a block's points.

    Args:
        pts: (n, 3) world points of the block (m).
        camera: the ``perception.camera.CameraModel`` that saw them.
        depth_sigma: the sensor's depth noise at 1 m (m, standard deviation along the optical axis).

    Returns:
        Centre (2,), principal axes (2, 2) (columns; long first), extents (long, short) (m) and the
        points' median depth along the optical axis (m).
    """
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
    sig = depth_sigma * zc**2  # the sensor's sigma grows with the square of the depth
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
