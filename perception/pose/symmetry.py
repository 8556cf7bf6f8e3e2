"""Yaw symmetry of a block model: the turns about the vertical that map it onto itself."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def footprint_period(footprint: Sequence[float], tol: float = 0.004) -> float:
    """Yaw symmetry of a rectangle: pi/2 for a square (within ``tol`` m), else pi."""
    return math.pi / 2 if abs(footprint[0] - footprint[1]) < tol else math.pi


def _asymmetric(pieces: Sequence[np.ndarray], tol: float = 0.002) -> bool:
    """True when the model is not symmetric under a half turn about the vertical (a piece off-centre)."""
    return any(float(np.linalg.norm(np.asarray(v)[:, :2].mean(axis=0))) > tol for v in pieces)
