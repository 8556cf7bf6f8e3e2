"""Angles of the perception library (rad): wrapping and yaw differences modulo a symmetry."""

from __future__ import annotations

import math


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return float(-((-a + math.pi) % (2 * math.pi) - math.pi))


def yaw_error(a: float, b: float, period: float) -> float:
    """Smallest absolute difference (rad) of two yaws modulo ``period`` (2 pi, pi or pi/2)."""
    d = (a - b) % period
    return float(min(d, period - d))
