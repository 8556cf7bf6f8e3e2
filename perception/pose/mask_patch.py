"""A segmenter's mask of one detection, cut to a window of the image."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
