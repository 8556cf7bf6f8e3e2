"""Certified motions: a straight joint segment proven collision-free everywhere, not only at its samples.

Conservative advancement with the distance-bound certificate of :mod:`planning.collision.motion_bound`:
along ``q(t) = a + t (b - a)``, ``t`` in [0, 1], the points of a pair's two geometries approach each other
by at most ``v = bound @ |b - a|`` (m per unit of ``t``). A pair ``d`` apart at ``q(t)`` (beyond its
margin) is therefore free up to ``t + d / v``; it is measured again there. Each pair keeps its own clock, so
a pair far from everything is measured once per segment and a pair that passes close gets as many distance
queries as its clearance asks for. A proven pair stays more than its margin plus half ``CERT_CLEARANCE``
apart everywhere; a pair closer than its margin plus ``CERT_CLEARANCE`` at a measured state, or a segment
that needs more than ``max_queries`` measurements, is not certified: the segment is reported as the first one
that fails, at that state. (Asking the measured states for more than the proof needs ends every approach to
contact after finitely many steps: with equal thresholds the steps shrink towards the contact without end.)

Any lower bound of a pair's distance serves the proof. The checker passes two: a cheap one (distances
between convex hulls of the meshes, a microsecond a pair, never more than the true distance up to the
solver's relative tolerance ``CERT_REL``) for every measurement, and the exact one, asked only for the pairs
whose cheap bound comes within ``CERT_EXACT_BELOW`` of their margin (hulls of neighbouring links can nearly
touch where their meshes keep centimetres apart).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CERT_CLEARANCE",
    "CERT_EXACT_BELOW",
    "CERT_LOOKAHEAD",
    "CERT_MAX_QUERIES",
    "CERT_REL",
    "SegmentCertificate",
    "certify_motion",
    "certify_segment",
    "certify_sweep",
]

CERT_CLEARANCE = 1e-5  # m: a pair must keep this much beyond its margin at every measured state (half of it between)
CERT_REL = 1e-5  # relative error allowed for a distance solver (coal's GJK: about 2e-6 at 1.5 m, measured)
CERT_MAX_QUERIES = 2000  # measured states per segment before it is given up as not certified
CERT_EXACT_BELOW = 1e-3  # m: a lower bound this close to the margin is replaced by the exact distance
SWEEP_WINDOW = 32  # pieces a sweep's proof may reach past the measured state (a longer proof is renewed there)
CERT_LOOKAHEAD = 0.02  # a measured state also re-measures the pairs whose proof ends this soon after it (in t)


@dataclass(frozen=True)
class SegmentCertificate:
    """Outcome of certifying one segment.

    Attributes:
        ok: every state of the segment is proven free.
        t: where the proof stopped (1.0 when ok): the segment parameter of the state that failed.
        pairs: indices (into the bounds' rows) of the pairs closer than their margin there; empty when ok or
            when the query budget ran out.
        queries: states measured.
        distance_queries: pair distances computed.
        reason: why it failed ("" when ok).
    """

    ok: bool
    t: float
    pairs: tuple[int, ...]
    queries: int
    distance_queries: int
    reason: str = ""


def _gave_up(t: float, queries: int, distance_queries: int) -> SegmentCertificate:
    """The certificate of a proof that ran out of its measured states at ``t``."""
    return SegmentCertificate(
        ok=False,
        t=t,
        pairs=(),
        queries=queries,
        distance_queries=distance_queries,
        reason=f"not certified within {queries} measured states (the path stays this close to contact)",
    )


def certify_segment(
    distances: Callable[[np.ndarray, np.ndarray], np.ndarray],
    exact: Callable[[np.ndarray, np.ndarray], np.ndarray] | None,
    bounds: np.ndarray,
    margins: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    max_queries: int = CERT_MAX_QUERIES,
    lookahead: float = CERT_LOOKAHEAD,
) -> SegmentCertificate:
    """Prove the straight segment ``a -> b`` free for every pair, or find where the proof fails.

    Args:
        distances: ``f(q (n,), pairs (k,) int) -> (k,)`` lower bounds of the distances (m) of those pairs at
            ``q`` (0 or negative in contact).
        exact: the same, exact; asked for the pairs whose lower bound comes within ``CERT_EXACT_BELOW`` of
            their margin (None: ``distances`` is exact).
        bounds: (p, n) displacement bound of each pair per unit of each coordinate (m per rad).
        margins: (p,) distance each pair must keep (m): padding, or 0.
        a: (n,) start of the segment (checked by the caller).
        b: (n,) end of the segment.
        max_queries: measured states before giving up.
        lookahead: a measured state also re-measures the pairs whose proof ends within this much of ``t``.

    Returns:
        The certificate (``t`` in [0, 1] along the segment).
    """
    a = np.asarray(a, dtype=float)
    d = np.asarray(b, dtype=float) - a
    return certify_motion(
        distances, exact, bounds @ np.abs(d), margins, lambda t: a + t * d, 1.0, max_queries, lookahead
    )


def certify_motion(
    distances: Callable[[np.ndarray, np.ndarray], np.ndarray],
    exact: Callable[[np.ndarray, np.ndarray], np.ndarray] | None,
    speed: np.ndarray,
    margins: np.ndarray,
    q_at: Callable[[float], np.ndarray],
    length: float,
    max_queries: int = CERT_MAX_QUERIES,
    lookahead: float = CERT_LOOKAHEAD,
) -> SegmentCertificate:
    """Prove a motion ``q_at(t)``, ``t`` in [0, ``length``], free for every pair (conservative advancement).

    Args:
        distances: lower bounds of the pairs' distances (see :func:`certify_segment`).
        exact: exact distances, or None.
        speed: (p,) bound of how fast each pair's geometries approach each other (m per unit of ``t``).
        margins: (p,) distance each pair must keep (m).
        q_at: the state at ``t``.
        length: the end of the motion's parameter.
        max_queries: measured states before giving up.
        lookahead: see :func:`certify_segment` (in units of ``t``).

    Returns:
        The certificate (``t`` where it stopped; ``length`` when ok).
    """
    moving = np.flatnonzero(speed > 0.0)
    clock = np.zeros(len(moving))  # each moving pair is proven free up to its clock
    need = margins[moving] + CERT_CLEARANCE / 2  # proven: the pair stays this far apart
    queries = dist_queries = 0
    while True:
        t = float(clock.min()) if len(clock) else length
        if t >= length:
            return SegmentCertificate(ok=True, t=length, pairs=(), queries=queries, distance_queries=dist_queries)
        if queries >= max_queries:
            return _gave_up(t, queries, dist_queries)
        due = np.flatnonzero(clock <= t + lookahead)
        q = q_at(t)
        gap = distances(q, moving[due]) * (1.0 - CERT_REL) - need[due]
        queries += 1
        dist_queries += len(due)
        low = gap <= CERT_EXACT_BELOW
        if exact is not None and np.any(low):
            gap[low] = exact(q, moving[due[low]]) * (1.0 - CERT_REL) - need[due[low]]
            dist_queries += int(low.sum())
        if np.any(gap <= CERT_CLEARANCE / 2):
            close = tuple(int(k) for k in moving[due[gap <= CERT_CLEARANCE / 2]])
            return SegmentCertificate(
                ok=False,
                t=t,
                pairs=close,
                queries=queries,
                distance_queries=dist_queries,
                reason=f"closer than the margin plus {CERT_CLEARANCE * 1e3:.2g} mm at t={t:.6f}",
            )
        clock[due] = t + gap / speed[moving[due]]


def certify_sweep(
    distances: Callable[[np.ndarray, np.ndarray], np.ndarray],
    exact: Callable[[np.ndarray, np.ndarray], np.ndarray] | None,
    bounds: np.ndarray,
    margins: np.ndarray,
    states: np.ndarray,
    deviation: np.ndarray,
    max_queries: int = 2 * CERT_MAX_QUERIES,
    lookahead: float = 0.5,
) -> SegmentCertificate:
    """Prove free a motion that stays within ``deviation`` of the polyline through ``states`` (a curve given
    by its knots, such as a spline through them), in one sweep that carries every pair's proof across pieces.

    Along the polyline, pair p's geometries approach each other by at most ``bounds[p] @ |dq|`` summed over
    the pieces travelled (the per-joint variation, so each piece counts with its own direction); on piece i
    the curve may be ``deviation[i]`` (per joint) off the polyline, which brings the pair closer by at most
    ``bounds[p] @ deviation[i]``, added to the distance it must keep there.

    Args:
        distances, exact: as for :func:`certify_segment`.
        bounds: (p, n) displacement bounds.
        margins: (p,) distances to keep (m).
        states: (k, n) knots, k >= 2.
        deviation: (k - 1, n) largest distance per joint of the curve from each piece (rad), >= 0.
        max_queries: measured states before giving up.
        lookahead: a measured state also re-measures the pairs whose proof ends within this many pieces.

    Returns:
        The certificate; ``t`` is the position along the knots (piece index plus fraction).
    """
    states = np.asarray(states, dtype=float)
    k = states.shape[0]
    step = np.abs(np.diff(states, axis=0))  # (k-1, n)
    slope_all = bounds @ step.T  # (p, k-1): approach per piece
    moving = np.flatnonzero(slope_all.max(axis=1) > 0.0) if k > 1 else np.zeros(0, dtype=int)
    slope = slope_all[moving]
    level = np.concatenate([np.zeros((len(moving), 1)), np.cumsum(slope, axis=1)], axis=1)  # (m, k)
    need = margins[moving, None] + CERT_CLEARANCE / 2 + bounds[moving] @ np.asarray(deviation, dtype=float).T
    end = float(k - 1)
    clock = np.zeros(len(moving))
    queries = dist_queries = 0
    while True:
        u = float(clock.min()) if len(clock) else end
        if u >= end:
            return SegmentCertificate(ok=True, t=end, pairs=(), queries=queries, distance_queries=dist_queries)
        if queries >= max_queries:
            return _gave_up(u, queries, dist_queries)
        i = min(int(u), k - 2)
        q = states[i] + (u - i) * (states[i + 1] - states[i])
        due = np.flatnonzero(clock <= u + lookahead)
        dist = distances(q, moving[due]) * (1.0 - CERT_REL)
        queries += 1
        dist_queries += len(due)
        low = dist - need[due, i] <= CERT_EXACT_BELOW
        if exact is not None and np.any(low):
            dist[low] = exact(q, moving[due[low]]) * (1.0 - CERT_REL)
            dist_queries += int(low.sum())
        bad = dist - need[due, i] <= CERT_CLEARANCE / 2
        if np.any(bad):
            return SegmentCertificate(
                ok=False,
                t=u,
                pairs=tuple(int(j) for j in moving[due[bad]]),
                queries=queries,
                distance_queries=dist_queries,
                reason=f"closer than the margin, the curve's deviation and {CERT_CLEARANCE * 1e3:.2g} mm at t={u:.4f}",
            )
        # the proof of each due pair ends where travelled approach plus the piece's need reaches its distance
        js = np.arange(i, min(i + SWEEP_WINDOW, k - 1))
        starts = np.maximum(js, u).astype(float)  # (J,)
        s_due = slope[due][:, js]  # (d, J)
        lev0 = level[due, i] + (u - i) * slope[due, i]  # (d,)
        at_start = level[due][:, js] + (starts - js)[None, :] * s_due - lev0[:, None] + need[due][:, js]
        at_end = level[due][:, js + 1] - lev0[:, None] + need[due][:, js]
        hit = at_end >= dist[:, None]
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
        rows = np.arange(len(due))
        j0 = np.maximum(first, 0)
        v0 = at_start[rows, j0]
        sl = s_due[rows, j0]
        inside = starts[j0] + (dist - v0) / np.where(sl > 0, sl, 1.0)
        new = np.where(v0 >= dist, starts[j0], inside)
        clock[due] = np.where(first < 0, float(js[-1] + 1), np.maximum(new, u))
