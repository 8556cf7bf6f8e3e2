"""Angles of the perception library (rad): wrapping and yaw differences modulo a symmetry."""

from __future__ import annotations

import math


def wrap_angle(a: float) -> float:
    """Angle ``a`` (rad) wrapped into [-pi, pi), the convention of ``megapick.model.geometry``.

    It is wrapped from the upper end and pi is then taken to -pi: inside the interval this gives the
    very floats of the (-pi, pi] wrap the pose fit was tuned with, where ``(a + pi) % (2 pi) - pi``
    differs in the last bit for about a quarter of the fitted yaws.
    """
    w = float(-((-a + math.pi) % (2 * math.pi) - math.pi))
    return -math.pi if w == math.pi else w


def yaw_error(a: float, b: float, period: float) -> float:
    """Smallest absolute difference (rad) of two yaws modulo ``period`` (2 pi, pi or pi/2)."""
    d = (a - b) % period
    return float(min(d, period - d))
