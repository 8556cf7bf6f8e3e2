"""Certified motions: a straight joint segment proven collision-free everywhere, not only at its samples.

Conservative advancement with the distance-bound certificate of :mod:`planning.collision.motion_bound`:
along ``q(t) = a + t (b - a)``, ``t`` in [0, 1], the points of a pair's two geometries approach each other
by at most ``v = bound @ |b - a|`` (m per unit of ``t``). A pair ``d`` apart at ``q(t)`` (beyond its
margin) is therefore free up to ``t + d / v``; it is measured again there. Each pair keeps its own clock, so
a pair far from everything is measured once per segment and a pair that passes close gets as many distance
queries as its clearance asks for. A pair closer than its margin plus ``CERT_CLEARANCE`` at a measured
state, or a segment that needs more than ``max_queries`` measurements, is not certified: the segment is
reported as the first one that fails, at that state.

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
]

CERT_CLEARANCE = 1e-5  # m: a pair must keep this much beyond its margin at every measured state
CERT_REL = 1e-5  # relative error allowed for a distance solver (coal's GJK: about 2e-6 at 1.5 m, measured)
CERT_MAX_QUERIES = 2000  # measured states per segment before it is given up as not certified
CERT_EXACT_BELOW = 1e-3  # m: a lower bound this close to the margin is replaced by the exact distance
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
    need = margins[moving] + CERT_CLEARANCE
    queries = dist_queries = 0
    while True:
        t = float(clock.min()) if len(clock) else length
        if t >= length:
            return SegmentCertificate(ok=True, t=length, pairs=(), queries=queries, distance_queries=dist_queries)
        if queries >= max_queries:
            return SegmentCertificate(
                ok=False,
                t=t,
                pairs=(),
                queries=queries,
                distance_queries=dist_queries,
                reason=f"not certified within {max_queries} measured states (the path stays this close to contact)",
            )
        due = np.flatnonzero(clock <= t + lookahead)
        q = q_at(t)
        gap = distances(q, moving[due]) * (1.0 - CERT_REL) - need[due]
        queries += 1
        dist_queries += len(due)
        low = gap <= CERT_EXACT_BELOW
        if exact is not None and np.any(low):
            gap[low] = exact(q, moving[due[low]]) * (1.0 - CERT_REL) - need[due[low]]
            dist_queries += int(low.sum())
        if np.any(gap <= 0.0):
            close = tuple(int(k) for k in moving[due[gap <= 0.0]])
            return SegmentCertificate(
                ok=False,
                t=t,
                pairs=close,
                queries=queries,
                distance_queries=dist_queries,
                reason=f"closer than the margin plus {CERT_CLEARANCE * 1e3:.2g} mm at t={t:.6f}",
            )
        clock[due] = t + gap / speed[moving[due]]
