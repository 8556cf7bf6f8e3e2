"""Geometry of the work cell, written once: rotations, poses, angles, and footprints on the table.

Conventions (metres, radians): rotations are (3, 3) matrices acting on column vectors, poses (4, 4)
homogeneous transforms ``world <- frame``; ``rpy`` is ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; angles are
wrapped into ``[-pi, pi)``. Footprints are what a block covers of the table seen from above: convex
polygons (k, 2), counter-clockwise, or the oriented rectangle :class:`Footprint`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


# --- rotations and poses -------------------------------------------------------------------------
def rot_x(a: float) -> np.ndarray:
    """Rotation (3, 3) by ``a`` rad about x."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation (3, 3) by ``a`` rad about y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation (3, 3) by ``a`` rad about z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation (3, 3) ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def pose(R: np.ndarray, p: Sequence[float]) -> np.ndarray:
    """Homogeneous (4, 4) from a rotation (3, 3) and a position (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def yaw_of(rotation: np.ndarray) -> float:
    """Yaw (rad) of a rotation (3, 3) whose z axis is (nearly) vertical: the angle of its x axis in the xy plane."""
    R = np.asarray(rotation, dtype=float)
    return float(np.arctan2(R[1, 0], R[0, 0]))


# --- angles --------------------------------------------------------------------------------------
def wrap_angle(a: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def yaw_error(yaw: float, target: float, symmetry: float) -> float:
    """Smallest |yaw - target| (rad) modulo ``symmetry`` (the turn that maps the shape onto itself)."""
    d = (yaw - target) % symmetry
    return float(min(d, symmetry - d))


# --- convex polygons -----------------------------------------------------------------------------
def convex_hull(pts: np.ndarray) -> np.ndarray:
    """(k, 2) counter-clockwise hull of 2-D points (m, 2) (monotone chain)."""
    p = sorted({(round(float(a), 12), round(float(b), 12)) for a, b in pts})
    if len(p) <= 2:
        return np.array(p, dtype=float)

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 1e-15:
            lower.pop()
        lower.append(q)
    upper: list = []
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 1e-15:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def edge_normals(poly: np.ndarray) -> np.ndarray:
    """(k, 2) unit edge normals of a counter-clockwise polygon (k, 2), pointing inwards."""
    e = np.roll(poly, -1, axis=0) - poly
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def box_polygon(x: tuple[float, float], y: tuple[float, float]) -> np.ndarray:
    """(4, 2) counter-clockwise polygon of the axis-aligned box ``x[0]..x[1]`` by ``y[0]..y[1]``."""
    return np.array([[x[0], y[0]], [x[1], y[0]], [x[1], y[1]], [x[0], y[1]]], dtype=float)


def polygons_overlap(a: np.ndarray, b: np.ndarray, gap: float = 0.0) -> bool:
    """True unless some edge normal of ``a`` or ``b`` separates the two convex polygons by at least ``gap`` (m).

    Exact for ``gap <= 0`` (separating axis theorem); conservative for ``gap > 0`` (the true distance of
    two polygons reported apart is at least ``gap``).
    """
    for axis in np.vstack([edge_normals(a), edge_normals(b)]):
        pa, pb = a @ axis, b @ axis
        if pa.min() >= pb.max() + gap or pb.min() >= pa.max() + gap:
            return False
    return True


def points_polygon_distance(pts: np.ndarray, poly: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """Distances (m) from points (m, 2) to a convex counter-clockwise polygon (k, 2): (m,), 0 inside.

    Args:
        pts: (m, 2) points.
        poly: (k, 2) polygon.
        normals: its :func:`edge_normals`, when already known.
    """
    ab = np.concatenate([poly[1:], poly[:1]]) - poly  # (k, 2) edges
    rel = pts[:, None, :] - poly[None, :, :]  # (m, k, 2)
    t = np.clip((rel * ab).sum(axis=2) / (ab * ab).sum(axis=1), 0.0, 1.0)
    diff = rel - t[..., None] * ab[None, :, :]
    d = np.sqrt((diff * diff).sum(axis=2).min(axis=1))
    n = edge_normals(poly) if normals is None else normals
    inside = np.all((rel * n).sum(axis=2) >= 0.0, axis=1)  # on the inner side of every edge
    return np.where(inside, 0.0, d)


def clip_polygon_x(poly: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """A convex polygon (k, 2) clipped to ``lo <= p[:, 0] <= hi`` (Sutherland-Hodgman)."""
    out = np.asarray(poly, dtype=float)
    for sign, bound in ((1.0, lo), (-1.0, hi)):
        res: list[np.ndarray] = []
        k = len(out)
        for i in range(k):
            p, q = out[i], out[(i + 1) % k]
            dp, dq = sign * (p[0] - bound), sign * (q[0] - bound)
            if dp >= 0:
                res.append(p)
            if (dp >= 0) != (dq >= 0):
                t = dp / (dp - dq)
                res.append(p + t * (q - p))
        out = np.array(res)
    return out


def hull_margin(points: np.ndarray, q: np.ndarray) -> float:
    """Signed distance (m) of ``q`` (2,) inside the convex hull of 2-D points (m, 2); negative outside."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    # hull.equations: n . p + d <= 0 inside, n unit
    return float(-np.max(hull.equations[:, :2] @ q + hull.equations[:, 2]))


def solid_mass_properties(vertices: np.ndarray, faces: np.ndarray, mass: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, centre of mass and inertia of a closed, outward-oriented triangle mesh of uniform density.

    Each face spans a tetrahedron with the origin; their signed volumes, first and second moments add
    up to the solid's (exact for any closed mesh, convex or not).

    Args:
        vertices: (n, 3) vertex positions (m).
        faces: (m, 3) vertex indices of each triangle, counter-clockwise seen from outside.
        mass: the solid's mass (kg).

    Returns:
        (volume (m^3), (3,) centre of mass (m), (3, 3) inertia tensor about the centre of mass (kg m^2)).

    Raises:
        ValueError: a mesh that encloses no volume (open, inside out or empty).
    """
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces, dtype=np.int64)]  # (m, 3 corners, 3)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    volume = float(vol.sum())
    if not volume > 0.0:
        raise ValueError(f"the mesh encloses no volume (signed volume {volume:.3g} m^3)")
    com = (vol[:, None] * (a + b + c)).sum(axis=0) / (4.0 * volume)
    s = a + b + c
    # second moment of a tetrahedron (0, a, b, c): V / 20 (a a^T + b b^T + c c^T + s s^T)
    second = np.einsum("i,ij,ik->jk", vol, a, a) + np.einsum("i,ij,ik->jk", vol, b, b)
    second += np.einsum("i,ij,ik->jk", vol, c, c) + np.einsum("i,ij,ik->jk", vol, s, s)
    second *= mass / (20.0 * volume)
    second -= mass * np.outer(com, com)  # about the centre of mass
    second = (second + second.T) / 2.0  # exactly symmetric (the sums above differ in their rounding)
    inertia = np.trace(second) * np.eye(3) - second
    return volume, com, inertia


@dataclass(frozen=True, eq=False)
class FootprintPolygon:
    """A placed footprint polygon with what repeated overlap tests need precomputed.

    Attributes:
        poly: (k, 2) counter-clockwise polygon (m).
        normals: (k, 2) its unit edge normals.
        center: (2,) vertex mean.
        radius: largest distance of a vertex from ``center`` (m).
    """

    poly: np.ndarray
    normals: np.ndarray
    center: np.ndarray
    radius: float

    @classmethod
    def of(cls, poly: np.ndarray) -> FootprintPolygon:
        c = poly.mean(axis=0)
        return cls(poly, edge_normals(poly), c, float(np.sqrt(((poly - c) ** 2).sum(axis=1).max())))

    def overlaps_translated(self, shifts: np.ndarray, other: FootprintPolygon, gap: float) -> np.ndarray:
        """For each shift (m, 2): whether ``self.poly + shift`` overlaps ``other`` (:func:`polygons_overlap`): (m,)."""
        axes = np.vstack([self.normals, other.normals])  # (j, 2)
        pa = self.poly @ axes.T  # (k, j)
        pb = other.poly @ axes.T
        off = shifts @ axes.T  # (m, j)
        amin, amax = pa.min(axis=0) + off, pa.max(axis=0) + off
        separated = (amin >= pb.max(axis=0) + gap) | (pb.min(axis=0) >= amax + gap)
        return ~np.any(separated, axis=1)


# --- oriented rectangles -------------------------------------------------------------------------
@dataclass(frozen=True)
class Footprint:
    """An oriented rectangle on the table: centre (x, y), full sizes (sx, sy) before yaw, yaw (rad)."""

    x: float
    y: float
    sx: float
    sy: float
    yaw: float = 0.0

    def corners(self, inflate: float = 0.0) -> np.ndarray:
        """(4, 2) counter-clockwise corners, the rectangle grown by ``inflate`` on every side."""
        hx, hy = self.sx / 2 + inflate, self.sy / 2 + inflate
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return local @ np.array([[c, s], [-s, c]]) + np.array([self.x, self.y])

    def overlaps(self, other: Footprint, clearance: float = 0.0) -> bool:
        """Whether the two rectangles overlap (touching is not overlapping), this one grown by ``clearance``."""
        return polygons_overlap(self.corners(clearance), other.corners())

    def area(self) -> float:
        return self.sx * self.sy

    def overlap_area(self, other: Footprint) -> float:
        """Area (m^2) the two rectangles share."""
        import cv2

        a = (1000.0 * self.corners()).astype(np.float32)  # mm: OpenCV's float polygons
        b = (1000.0 * other.corners()).astype(np.float32)
        inter, _ = cv2.intersectConvexConvex(a, b)
        return float(inter) * 1e-6

    def inside_box(self, lower: Sequence[float], upper: Sequence[float], margin: float = 0.0) -> bool:
        """Whether the rectangle grown by ``margin`` lies inside the axis-aligned box ``lower``..``upper`` (x, y)."""
        c = self.corners(margin)
        lo, hi = np.asarray(lower, dtype=float)[:2], np.asarray(upper, dtype=float)[:2]
        return bool(np.all(c >= lo) and np.all(c <= hi))

    def distance_to_point(self, p: Sequence[float]) -> float:
        """Distance (m) from the point to the rectangle (0 inside)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = np.asarray(p, dtype=float)[:2] - (self.x, self.y)
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        q = np.maximum(np.abs(local) - (self.sx / 2, self.sy / 2), 0.0)
        return float(np.hypot(*q))
