"""Block heights in a detection's window: smoothing of a height image with holes."""

from __future__ import annotations

import math

import cv2
import numpy as np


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
