"""Dense path re-checks: linear interpolation of a joint path with a step bound, and the result of checking it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planning.errors import PlanningError

__all__ = ["PathCheck", "densify"]


@dataclass(frozen=True)
class PathCheck:
    """Result of a dense path re-check.

    Attributes:
        ok: every interpolated state is within limits and collision-free.
        first_bad_index: segment index i (between path[i] and path[i+1]) of the first bad state, or -1.
        first_bad_q: (n,) the first bad state, or None when ok.
        checks: number of states checked.
        pairs: colliding pairs at the first bad state.
    """

    ok: bool
    first_bad_index: int
    first_bad_q: np.ndarray | None
    checks: int
    pairs: list[tuple[str, str]] = field(default_factory=list)


def densify(path: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of a joint path so that no step exceeds ``resolution`` (rad, L-inf norm).

    Args:
        path: (k, n) waypoints.
        resolution: largest change of any joint between consecutive states (rad).

    Returns:
        ``(states, segment)``: states (m, n) including every waypoint, and segment (m,) the index i of the
        segment path[i] -> path[i+1] each state lies on (the last waypoint gets k - 2).
    """
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[0] < 1:
        raise PlanningError(f"path must have shape (k >= 1, n), got {path.shape}")
    if not resolution > 0:
        raise PlanningError(f"resolution must be positive, got {resolution}")
    if path.shape[0] == 1:
        return path.copy(), np.zeros(1, dtype=int)
    out = [path[:1]]
    seg = [np.zeros(1, dtype=int)]
    for i in range(path.shape[0] - 1):
        d = path[i + 1] - path[i]
        m = max(1, int(np.ceil(np.max(np.abs(d)) / resolution - 1e-12)))
        s = (np.arange(1, m + 1) / m)[:, None]
        out.append(path[i] + s * d)
        seg.append(np.full(m, i, dtype=int))
    return np.vstack(out), np.concatenate(seg)
