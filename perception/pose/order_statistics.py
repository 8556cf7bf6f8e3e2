"""Percentiles and medians along the first axis by a partial sort (numpy's values, faster on short arrays)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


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
