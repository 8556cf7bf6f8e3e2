"""The batched pattern search that maximises the silhouette overlap over (x, y, yaw)."""

from __future__ import annotations

import math

import numpy as np

from perception.pose.silhouette import _Silhouette

_PATTERN = np.array(  # the moves of one pattern-search round (the current point's cost is known)
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 1, 0], [-1, -1, 0]],
    dtype=float,
)


def _pattern_search(
    P0: np.ndarray,
    sil: _Silhouette,
    max_rounds: int,
    step0: tuple[float, float, float] = (0.004, 0.004, math.radians(6.0)),
    min_step: float = 2.5e-4,
    init: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Batched pattern search of ``sil``'s cost from each start in P0 (m, 3) until the position step is
    below ``min_step`` (m); returns the final poses (m, 3) and costs (m,). ``init``: the starts' costs
    (m,) and hull orders (m, 2 K) when already evaluated (``sil.cost(P0)[:2]``).

    Every round evaluates the moves of :data:`_PATTERN` around every active point at once; a point
    moves to its best neighbour when that is better, else its step halves."""
    P = P0.astype(float).copy()
    step = np.tile(np.asarray(step0, dtype=float), (len(P), 1))
    cost, order = (np.array(init[0], dtype=float), np.array(init[1])) if init is not None else sil.cost(P)[:2]
    k = len(_PATTERN)
    ids = np.arange(len(P))  # the active points: position step not yet below min_step
    for _ in range(max_rounds):
        if not len(ids):
            break
        cand = (P[ids, None, :] + _PATTERN[None] * step[ids, None, :]).reshape(-1, 3)
        # the neighbours reuse their centre's hull order (a step of a few mm or degrees seldom
        # changes which corners outline a piece)
        cc, _, uv = sil.cost(cand, np.repeat(order[ids], k, axis=0))
        rows = np.arange(0, len(cc), k) + cc.reshape(-1, k).argmin(axis=1)
        better = cc[rows] < cost[ids] - 1e-9
        mi, rows = ids[better], rows[better]
        step[ids[~better]] /= 2
        if len(mi):
            # the cost at a point that moved is exact when the reused order still outlines it (the
            # usual case); where it does not, the order is found again and the cost evaluated again,
            # and the move is undone (the step halves) unless that cost is still better: a cost
            # found with an order that is no longer the outline can be too good, and the search would
            # go to and fro between two points
            redo = ~sil.still_hull(uv[rows], order[mi])
            if redo.any():
                ri, rr = mi[redo], rows[redo]
                c_new, o_new, _ = sil.cost(cand[rr])
                ok = c_new < cost[ri] - 1e-9
                order[ri[ok]] = o_new[ok]
                cost[ri[ok]] = c_new[ok]
                P[ri[ok]] = cand[rr[ok]]
                step[ri[~ok]] /= 2
                mi, rows = mi[~redo], rows[~redo]
            P[mi] = cand[rows]
            cost[mi] = cc[rows]
        ids = ids[step[ids, 0] >= min_step]
    return P, cost
