"""The learning-rate schedule shared by the detector's and the crop classifier's training."""

from __future__ import annotations

import math


def warmup_cosine(base: float, progress: float) -> float:
    """Learning rate at ``progress`` in [0, 1] of a training run: linear warm-up from 10 % to 100 % of
    ``base`` over the first 5 %, then cosine decay to 5 % of ``base``."""
    if progress < 0.05:
        return base * (0.1 + 0.9 * progress / 0.05)
    q = (progress - 0.05) / 0.95
    return base * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * q)))
