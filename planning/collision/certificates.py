"""Pair certificates: per-robot tables of joint-angle cells in which a robot self pair is proven collision-free.

A robot self pair whose two geometries are separated by at most two revolute joints has a relative pose
that depends only on those (one or two) joint angles, periodically in 2 pi. The joint circle(s) are cut into
cells of width h; when the pair is farther apart than ``delta = sum_i r_i h_i / 2`` at the centre of a cell,
it is collision-free everywhere in that cell: turning joint i by at most h_i / 2 moves the points of one
geometry relative to the other by at most r_i h_i / 2 (r_i: the smaller of the two geometries' largest
distances to the joint axis, computed conservatively). Cells are decided lazily, once per robot and pair,
with one coal collision query at the cell centre with ``security_margin = delta + CERT_EPS``; a cell that
is not proven free falls back to the exact pair check. The answers are identical to the plain check.
"""

from __future__ import annotations

import math
import weakref

import coal
import numpy as np
import pinocchio as pin

from planning.collision.model import CollisionModel
from planning.collision.shapes import bounding_sphere, describe_coal_geometry
from planning.robot import RobotModel

__all__ = [
    "CERT_EAGER_CELLS",
    "CERT_EPS",
    "CERT_MAX_CELLS",
    "CERT_NEAR",
    "CERT_TARGET",
    "PairCertificate",
    "certify_self_pairs",
    "geometry_points",
    "max_line_distance",
    "pair_certificate",
    "revolute_axis",
]

CERT_TARGET = 0.0025  # m: half-cell motion bound per joint (cell widths are chosen for it)
CERT_EPS = 1e-4  # m: extra margin that absorbs floating-point error in the cell-centre test
CERT_MAX_CELLS = 1 << 18  # largest table: cell counts are halved until the product fits
CERT_EAGER_CELLS = 4096  # tables this small are filled at once (a pair proven free everywhere is then skipped)
CERT_NEAR = 0.05  # m: pairs never this close at sampled joint angles are left to the broad phase
_TWO_PI = 2.0 * math.pi
_CERTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # RobotModel -> {(name_a, name_b): cert}


def geometry_points(g: pin.GeometryObject) -> tuple[np.ndarray, float]:
    """Points (k, 3) in the geometry's joint frame and a radius (m) such that the geometry lies within
    ``radius`` of their convex hull (vertices for meshes and convex shapes, a bounding sphere otherwise)."""
    geo = g.geometry
    M = g.placement
    if isinstance(geo, coal.BVHModelBase):
        pts, rad = np.array(geo.vertices(), dtype=float), 0.0
    elif isinstance(geo, coal.ConvexBase):
        pts, rad = np.array(geo.points(), dtype=float), 0.0
    else:
        c, rad = bounding_sphere(describe_coal_geometry(geo, g.name))
        pts = c[None]
    return pts @ M.rotation.T + M.translation, rad


def max_line_distance(pts: np.ndarray, rad: float, origin: np.ndarray, axis: np.ndarray) -> float:
    """Largest distance (m) of the points (k, 3), grown by ``rad``, to the line through ``origin`` along ``axis``."""
    rel = pts - origin
    perp = rel - np.outer(rel @ axis, axis)
    return float(np.max(np.linalg.norm(perp, axis=1)) + rad)


def _max_point_distance(pts: np.ndarray, rad: float, origin: np.ndarray) -> float:
    """Largest distance (m) of the points (k, 3), grown by ``rad``, to the point ``origin`` (3,)."""
    return float(np.max(np.linalg.norm(pts - origin, axis=1)) + rad)


def revolute_axis(model: pin.Model, j: int) -> np.ndarray | None:
    """Unit axis (3,) of joint j in its own frame when it is a 1-dof rotation about an axis through the
    joint frame's origin (periodic in 2 pi), else None."""
    jm = model.joints[j]
    if jm.nq != 1 or jm.nv != 1:
        return None
    data = model.createData()
    q = pin.neutral(model)
    mats = []
    for angle in (0.0, 0.7, 0.7 + _TWO_PI):
        q[jm.idx_q] = angle
        pin.forwardKinematics(model, data, q)
        mats.append(model.jointPlacements[j].inverse() * data.liMi[j])
    if any(np.linalg.norm(M.translation) > 1e-9 for M in mats) or not mats[1].isApprox(mats[2], 1e-9):
        return None
    w = pin.log3(mats[1].rotation @ mats[0].rotation.T)
    if abs(np.linalg.norm(w) - 0.7) > 1e-6:
        return None
    return w / np.linalg.norm(w)


class PairCertificate:
    """Lazily filled table of joint-angle cells in which one robot self pair is proven collision-free.

    Args:
        robot: the arm.
        ga: the upstream geometry of the pair.
        gb: the downstream geometry, ``chain`` joints below ``ga``'s joint.
        chain: the one or two revolute joints between them, upstream first (see ``_chain``).

    Attributes:
        cols: configuration index of each chain joint.
        n: number of cells along each chain joint.
        h: cell width along each chain joint (rad).
        delta: the distance (m) the pair must keep at a cell centre for the cell to be proven free.
        table: (prod(n),) int8 per cell: -1 not decided yet, 0 not proven free, 1 proven free.
        filled: number of cells decided so far.
        always_free: every cell is proven free (the pair then needs no check at all).
    """

    def __init__(self, robot: RobotModel, ga: pin.GeometryObject, gb: pin.GeometryObject, chain: list[int]):
        model = robot.model
        self.cols = [int(model.joints[j].idx_q) for j in chain]
        pa, ra = geometry_points(ga)  # in the frame of joint ga.parentJoint (upstream)
        pb, rb = geometry_points(gb)  # in the frame of joint gb.parentJoint (downstream)
        radii = []
        for k, j in enumerate(chain):
            axis = revolute_axis(model, j)
            Mj = model.jointPlacements[j]
            if len(chain) == 1:
                r_a = max_line_distance(pa, ra, Mj.translation, Mj.rotation @ axis)
                r_b = max_line_distance(pb, rb, np.zeros(3), axis)
            elif k == 0:  # axis fixed to A; B is one more joint away
                r_a = max_line_distance(pa, ra, Mj.translation, Mj.rotation @ axis)
                off = float(np.linalg.norm(model.jointPlacements[chain[1]].translation))
                r_b = _max_point_distance(pb, rb, np.zeros(3)) + off
            else:  # axis fixed to B; A is one more joint away
                r_b = max_line_distance(pb, rb, np.zeros(3), axis)
                r_a = _max_point_distance(pa, ra, model.jointPlacements[chain[0]].translation) + float(
                    np.linalg.norm(Mj.translation)
                )
            radii.append(max(min(r_a, r_b), 1e-6))
        self.n = [max(1, math.ceil(math.pi * r / CERT_TARGET)) for r in radii]
        while math.prod(self.n) > CERT_MAX_CELLS:
            self.n = [max(1, x // 2) for x in self.n]
        self.h = [_TWO_PI / x for x in self.n]
        self.delta = float(sum(r * h / 2 for r, h in zip(radii, self.h, strict=True)))
        self.table = np.full(math.prod(self.n), -1, dtype=np.int8)  # -1 unknown, 0 not proven, 1 free
        self._c0, self._n0, self._inv0 = self.cols[0], self.n[0], 1.0 / self.h[0]
        two = len(self.cols) == 2
        self._c1 = self.cols[1] if two else -1
        self._n1 = self.n[1] if two else 1
        self._inv1 = 1.0 / self.h[1] if two else 0.0
        self._model = model
        self._data = model.createData()
        self._q = pin.neutral(model)
        gm = pin.GeometryModel()
        for g in (ga, gb):
            gm.addGeometryObject(pin.GeometryObject(g.name, g.parentJoint, g.parentFrame, g.placement, g.geometry))
        gm.addCollisionPair(pin.CollisionPair(0, 1))
        self._gm, self._gd = gm, pin.GeometryData(gm)
        self._req = coal.CollisionRequest()
        self._req.security_margin = self.delta + CERT_EPS
        self._req.num_max_contacts = 1
        self.filled = 0
        self.always_free = False  # set when every cell is proven free

    def cell(self, q: list[float]) -> int:
        """Cell index of configuration ``q`` (a list of floats, rad)."""
        i = int((q[self._c0] % _TWO_PI) * self._inv0)
        if i >= self._n0:
            i = self._n0 - 1
        if self._c1 < 0:
            return i
        j = int((q[self._c1] % _TWO_PI) * self._inv1)
        return i * self._n1 + (j if j < self._n1 else self._n1 - 1)

    def fill_all(self) -> bool:
        """Decide every cell; True when the pair is proven collision-free for every joint angle."""
        for c in np.flatnonzero(self.table < 0):
            self.table[c] = self.fill(int(c))
        return bool(np.all(self.table == 1))

    def fill(self, c: int) -> int:
        """Decide cell ``c``: 1 when the pair is farther than ``delta + CERT_EPS`` apart at its centre."""
        idx = []
        for n in reversed(self.n):
            idx.append(c % n)
            c //= n
        for col, i, h in zip(self.cols, reversed(idx), self.h, strict=True):
            self._q[col] = (i + 0.5) * h
        pin.forwardKinematics(self._model, self._data, self._q)
        pin.updateGeometryPlacements(self._model, self._data, self._gm, self._gd)
        free = not pin.computeCollision(self._gm, self._gd, 0, self._req)
        self.filled += 1
        return int(free)

    def usually_near(self, distance: float = CERT_NEAR, samples: int = 16) -> bool:
        """True when the pair comes within ``distance`` (m) at half or more of ``samples`` seeded random joint
        angles: only such pairs are worth certifying (the broad phase skips pairs that are far apart for free)."""
        rng = np.random.default_rng(0)
        req = coal.CollisionRequest()
        req.security_margin = distance
        req.num_max_contacts = 1
        near = 0
        for _ in range(samples):
            for col in self.cols:
                self._q[col] = rng.uniform(0.0, _TWO_PI)
            pin.forwardKinematics(self._model, self._data, self._q)
            pin.updateGeometryPlacements(self._model, self._data, self._gm, self._gd)
            near += bool(pin.computeCollision(self._gm, self._gd, 0, req))
        return 2 * near >= samples


def _chain(model: pin.Model, ja: int, jb: int) -> list[int] | None:
    """Joints from ja (exclusive) down to jb (inclusive) when jb descends from ja through at most 2 joints."""
    out = []
    j = jb
    while j != ja:
        if j == 0 or len(out) >= 2:
            return None
        out.append(j)
        j = model.parents[j]
    return out[::-1]


def pair_certificate(robot: RobotModel, ga: pin.GeometryObject, gb: pin.GeometryObject) -> PairCertificate | None:
    """The shared certificate of a robot self pair (geometries ordered upstream first), or None."""
    if ga.parentJoint > gb.parentJoint:
        ga, gb = gb, ga
    per_robot = _CERTS.setdefault(robot, {})
    key = (ga.name, gb.name)
    if key not in per_robot:
        chain = _chain(robot.model, ga.parentJoint, gb.parentJoint)
        # primitive pairs cost about as much to check as a table look-up: only pairs with a mesh are certified
        mesh = isinstance(ga.geometry, coal.BVHModelBase) or isinstance(gb.geometry, coal.BVHModelBase)
        ok = mesh and bool(chain) and all(revolute_axis(robot.model, j) is not None for j in chain)
        cert = PairCertificate(robot, ga, gb, chain) if ok else None
        if cert is not None and not cert.usually_near():
            cert = None
        if cert is not None and cert.table.size <= CERT_EAGER_CELLS:
            cert.always_free = cert.fill_all()
        per_robot[key] = cert
    return per_robot[key]


def certify_self_pairs(robot: RobotModel, model: CollisionModel) -> list[tuple[int, PairCertificate]]:
    """The certificates of the robot self pairs of ``model`` that have one (shared per robot, see ``pair_certificate``).

    Returns:
        ``(k, certificate)`` with k the index of the pair in ``model.pairs``, in pair order.
    """
    certs: list[tuple[int, PairCertificate]] = []
    geoms = model.geometry.geometryObjects
    for k, (i, j) in enumerate(model.pairs):
        if model.kinds[i] == "robot" and model.kinds[j] == "robot":
            cert = pair_certificate(robot, geoms[i], geoms[j])
            if cert is not None:
                certs.append((k, cert))
    return certs
