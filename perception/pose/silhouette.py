"""The silhouette fit's objective: soft IoU of a projected block model with the observed mask.

The model is a union of convex pieces; its silhouette at a pose (x, y, yaw) is rasterised onto a
sub-grid of pixels with a linear edge ramp, for a batch of poses at once.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import cv2
import numpy as np


@functools.cache
def _cyclic(k: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """For a hull of m edges (m = 1..k) listed over k slots: the index of every slot's edge and of its
    end vertex in the hull's vertex list (the edges repeated cyclically)."""
    return {m: (np.arange(k) % m, (np.arange(k) + 1) % m) for m in range(1, k + 1)}


class _Silhouette:
    """The fit's objective for one shape and one detection: negative soft IoU of the projected model with
    the observed mask on the sampled pixels. Everything that does not depend on the pose (the model's
    vertices in camera terms, the pixels, the mask, the edge ramp) is converted once, so that the
    evaluation of a batch of poses is a few numpy operations whatever its size.

    The model is a union of convex pieces; the silhouette of a piece at a pose is the convex hull of its
    projected vertices, and a pixel's signed distance (px) to it is the smallest over the hull's edges.
    A hull's *order* (which corners outline the piece, in which sequence) is found with OpenCV; it may
    be reused for poses that moved too little to change it (the neighbours of a pattern-search point),
    and :meth:`still_hull` tells whether it still outlines a moved pose.

    Args:
        pieces: convex pieces (k, 3) each, world heights, centred at the origin before the pose.
        pix: (N, 2) pixel coordinates taken into account; obs: (N,) observed mask (0/1) there.
        cam: (R world<-cam, t, fx, fy, cx, cy).
        ramp: width (px) of the linear edge ramp (the spacing of the sampled pixels keeps it smooth).
        empty_weight: weight of model pixels observed at table height (< 1: a lying block's open
            underside, which shows the table-level inner wall, costs less than a missed block pixel).
    """

    def __init__(
        self,
        pieces: Sequence[np.ndarray],
        pix: np.ndarray,
        obs: np.ndarray,
        cam: tuple,
        ramp: float = 1.0,
        empty_weight: float = 1.0,
    ) -> None:
        R, t, fx, fy, cx, cy = cam
        R = np.asarray(R, dtype=float)
        pieces = [np.asarray(v, dtype=float) for v in pieces]
        self.sizes = [len(v) for v in pieces]
        self.starts = [int(s) for s in np.cumsum([0, *self.sizes[:-1]])][: len(self.sizes)]
        self.K = sum(self.sizes)
        V = np.concatenate(pieces) if pieces else np.zeros((0, 3))
        pix = np.asarray(pix, dtype=float)
        # pixels relative to their mean (float32 keeps 1e-5 px there)
        self.origin = pix.mean(axis=0) if len(pix) else np.zeros(2)
        # camera coordinates of a vertex at pose (x, y, yaw): x' R[0] + y' R[1] + (z R[2] - t R), with
        # (x', y') the vertex turned by yaw and moved by (x, y); as homogeneous image coordinates
        # (fx X + cx' Z, fy Y + cy' Z, Z): [cos, sin, x, y, 1] @ M, three columns per vertex
        K_ = np.array([[fx, 0.0, cx - self.origin[0]], [0.0, fy, cy - self.origin[1]], [0.0, 0.0, 1.0]])
        r0, r1 = R[0], R[1]
        vx, vy = V[:, 0:1], V[:, 1:2]
        c0 = V[:, 2:3] * R[2] - np.asarray(t, dtype=float) @ R
        rows = [vx * r0 + vy * r1, vx * r1 - vy * r0, np.tile(r0, (self.K, 1)), np.tile(r1, (self.K, 1)), c0]
        M = np.stack([r @ K_.T for r in rows])  # (5, K, 3)
        # image points as complex numbers u + i v: (Q @ Mc) / (Q @ Mz) for Q = [cos, sin, x, y, 1] (n, 5)
        self.Mc, self.Mz = M[..., 0] + 1j * M[..., 1], np.ascontiguousarray(M[..., 2])
        local = pix - self.origin
        self.pix = np.vstack([local[:, 0], local[:, 1], np.ones(len(pix))]).astype(np.float32)  # (3, N)
        obs = np.asarray(obs, dtype=float)
        self.weights = np.stack([obs, np.ones_like(obs)], axis=1)  # (N, 2): covered & observed, covered
        self.obs_sum = float(obs.sum())
        self.inv_ramp = 1.0 / float(ramp)
        self.empty_weight = float(empty_weight)
        piece = np.repeat(np.arange(len(self.sizes)), self.sizes)
        self.other_piece = piece[:, None] != piece[None, :]  # (K, K): edge slot and vertex of different pieces
        self.mean_of_piece = (piece[:, None] == np.arange(len(self.sizes))[None, :]) / np.asarray(self.sizes, float)
        self._cyclic = [_cyclic(k) for k in self.sizes]
        self._set_widths([0] * len(self.sizes))
        self.evaluations = 0  # batched cost evaluations (for profiling)

    def _set_widths(self, widths: Sequence[int]) -> None:
        """The edge slots evaluated: the first ``widths[j]`` of piece j's (the most edges of any of its
        hulls so far; a hull's edges are repeated cyclically over its piece's slots, so these are all of
        them)."""
        self.widths = [int(w) for w in widths]
        pieces = zip(self.starts, self.widths, strict=True)
        slots = np.concatenate([np.zeros(0, np.int64), *(s0 + np.arange(w) for s0, w in pieces)])
        self.cols = np.concatenate([slots, self.K + slots]).astype(np.int64)
        self.E = len(slots)

    @staticmethod
    def _q(P: np.ndarray) -> np.ndarray:
        Q = np.empty((len(P), 5))
        np.cos(P[:, 2], out=Q[:, 0])
        np.sin(P[:, 2], out=Q[:, 1])
        Q[:, 2:4] = P[:, :2]
        Q[:, 4] = 1.0
        return Q

    def project(self, P: np.ndarray) -> np.ndarray:
        """Image points (n, K) of the model's vertices at poses P (n, 3) = (x, y, yaw), relative to
        ``origin``, as complex numbers u + i v (px)."""
        Q = self._q(P)
        return (Q @ self.Mc) / (Q @ self.Mz)

    def hulls(self, z: np.ndarray) -> np.ndarray:
        """The hull order (n, 2 K) at the projected poses ``z`` (n, K) (see :meth:`project`): start
        vertex (columns 0..K-1) and end vertex (columns K..2K-1) of an edge of piece j in the columns of
        piece j's vertices, the hull's edges repeated cyclically; every hull runs with its inside on the
        left."""
        n = len(z)
        a = np.empty((n, self.K), np.int64)
        b = np.empty((n, self.K), np.int64)
        width = list(self.widths)
        for j, (s0, k) in enumerate(zip(self.starts, self.sizes, strict=True)):
            pts = np.empty((n, k, 2), np.float32)
            pts[..., 0] = z[:, s0 : s0 + k].real
            pts[..., 1] = z[:, s0 : s0 + k].imag
            cyc = self._cyclic[j]
            for i in range(n):
                h = cv2.convexHull(pts[i], returnPoints=False).reshape(-1) + s0
                m = len(h)
                width[j] = max(width[j], m)
                ia, ib = cyc[m]
                a[i, s0 : s0 + k] = h[ia]
                b[i, s0 : s0 + k] = h[ib]
        # orientation: every edge of a convex outline turns the same way about an inner point (the
        # piece's vertex mean); a hull the wrong way round has its edges reversed
        rows = np.arange(n)[:, None]
        first = np.asarray(self.starts)
        c = z @ self.mean_of_piece  # (n, pieces)
        turn = (np.conj(z[rows, a[:, first]] - c) * (z[rows, b[:, first]] - c)).imag
        for i, j in zip(*np.nonzero(turn < 0), strict=True):
            s0, k = self.starts[j], self.sizes[j]
            a[i, s0 : s0 + k], b[i, s0 : s0 + k] = b[i, s0 : s0 + k], a[i, s0 : s0 + k].copy()
        if width != self.widths:
            self._set_widths(width)
        return np.concatenate([a, b], axis=1)

    def still_hull(self, z: np.ndarray, order: np.ndarray, tol: float = 1e-4) -> np.ndarray:
        """(n,) bool: the order (n, 2 K) still outlines the projected poses ``z`` (n, K): every vertex of a
        piece is on the inner side of every one of its edges (cross product to ``tol`` px**2)."""
        rows = np.arange(len(z))[:, None]
        pa = z[rows, order[:, : self.K]]  # (n, K)
        e = z[rows, order[:, self.K :]] - pa
        cross = (np.conj(e)[:, :, None] * (z[:, None, :] - pa[:, :, None])).imag  # (n, edges, vertices)
        return ((cross >= -tol) | self.other_piece).all(axis=(1, 2))

    def cost(self, P: np.ndarray, order: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Negative soft IoU (n,) at poses P (n, 3); the hull order used (``order`` when given, see
        :meth:`hulls`; computed when None) and the projected vertices (n, K) (see :meth:`project`)."""
        self.evaluations += 1
        n = len(P)
        z = self.project(P)
        if not self.K:  # no model above the mask's floor: it covers nothing
            return np.zeros(n), np.zeros((n, 0), np.int64), z
        if order is None:
            order = self.hulls(z)
        E = self.E
        g = np.take(z, order[:, self.cols].T + np.arange(n) * self.K)  # (2E, n): every edge's start, then its end
        pa = g[:E]
        e = g[E:] - pa
        # inward unit normal i e / |e| (the hulls run with their inside on the left), scaled by the ramp;
        # the offset + 1/2: the coverage before clipping
        nrm = e * (1j * self.inv_ramp / (np.abs(e) + 1e-12))
        A = np.empty((E, n, 3), np.float32)
        A[..., 0] = nrm.real
        A[..., 1] = nrm.imag
        A[..., 2] = 0.5 - (pa * np.conj(nrm)).real
        d = (A.reshape(E * n, 3) @ self.pix).reshape(E, n, -1)  # ramp-scaled signed distances + 1/2
        cov, e0 = None, 0
        for w in self.widths:  # inside a piece: inside all its edges
            dj = d[e0 : e0 + w].min(axis=0)
            cov = dj if cov is None else np.maximum(cov, dj, out=cov)  # inside the model: inside a piece
            e0 += w
        np.maximum(cov, 0.0, out=cov)
        np.minimum(cov, 1.0, out=cov)  # the model's soft coverage of every pixel
        inter, covered = (cov.astype(np.float64) @ self.weights).T
        union = inter + self.empty_weight * (covered - inter) + (self.obs_sum - inter)
        return -inter / np.maximum(union, 1e-6), order, z
