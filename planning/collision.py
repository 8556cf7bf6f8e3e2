"""Collision world and checker: robot self-collision, robot vs obstacles, objects held by the tool.

A :class:`CollisionWorld` is a plain list of named shapes with world poses. A :class:`CollisionChecker`
joins it with a :class:`planning.robot.RobotModel`'s collision geometry and answers, for a joint
configuration ``q`` (rad, shape ``(n,)``): in collision or not, which pairs collide, the minimum distance.

Two backends answer the same questions:

- ``"coal"`` (default, the faster one measured, see ``docs/planning-benchmarks.md``): the shapes are added
  to a copy of the robot's pinocchio ``GeometryModel`` and checked with ``pinocchio.computeCollisions``
  (stop at the first collision) behind a broad phase (pinocchio's ``BroadPhaseManager_NaiveCollisionManager``:
  every pair of world AABBs is compared, which for the 20-30 geometries here is cheaper than maintaining coal's
  dynamic AABB tree; see ``docs/planning-benchmarks.md``).
- ``"fcl"``: python-fcl objects built from the same shapes (robot meshes re-read from their files), posed
  from pinocchio's forward kinematics, checked pair by pair behind a dynamic AABB tree.

Pairs checked: every robot geometry against every obstacle; robot self-pairs between geometries on
different joints minus the SRDF's disabled link pairs (geometries on the same joint never move relative to
each other, so pairs among them are constant and skipped: note ``addAllCollisionPairs`` is not used
because it silently drops every pair of geometries on one joint, including obstacles on the universe joint
vs the robot base); attached objects against obstacles and against robot links not on the tool's joint.
``allow(a, b)`` removes any pair by link, obstacle or attached-object name.

Padding (m) is a safety margin on every pair that involves an obstacle: a robot or attached geometry closer
than ``padding`` to an obstacle counts as a collision (coal's ``security_margin``; fcl: a distance query).

Example:
    >>> world = CollisionWorld()
    >>> world.add_box("table", (1.0, 1.0, 0.05), np.eye(4))
    >>> checker = CollisionChecker(robot, world)
    >>> checker.is_valid(robot.home)
"""

from __future__ import annotations

import logging
import math
import time
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull

from planning.errors import PlanningError
from planning.robot import RobotModel

log = logging.getLogger(__name__)

__all__ = ["BACKENDS", "AttachedShape", "CollisionChecker", "CollisionWorld", "PathCheck", "WorldObject", "densify"]

BACKENDS = ("coal", "fcl")
KINDS = ("box", "cylinder", "sphere", "mesh", "convex")


def _pose(pose: np.ndarray | None, what: str) -> np.ndarray:
    T = np.eye(4) if pose is None else np.asarray(pose, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise PlanningError(f"{what}: pose must be a finite (4, 4) matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise PlanningError(f"{what}: pose rotation is not a rotation matrix: {R.tolist()}")
    return T


@dataclass(frozen=True)
class WorldObject:
    """One obstacle shape.

    Attributes:
        name: unique name (reported in colliding pairs).
        kind: "box" | "cylinder" | "sphere" | "mesh" | "convex".
        size: box (x, y, z) full sizes; cylinder (radius, length) along its z; sphere (radius,); () otherwise (m).
        pose: (4, 4) world <- shape (shape centre).
        vertices: (k, 3) for mesh / convex, in the shape frame.
        faces: (m, 3) triangle indices for mesh.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    pose: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


def _check_size(kind: str, size: Sequence[float], what: str) -> tuple[float, ...]:
    s = tuple(float(x) for x in size)
    expected = {"box": 3, "cylinder": 2, "sphere": 1, "mesh": 0, "convex": 0}
    if kind not in expected:
        raise PlanningError(f"{what}: unknown shape kind '{kind}'; known: {KINDS}")
    if len(s) != expected[kind] or not all(np.isfinite(x) and x > 0 for x in s):
        raise PlanningError(f"{what}: {kind} needs {expected[kind]} positive sizes, got {size}")
    return s


class CollisionWorld:
    """Named obstacle shapes with world poses (metres)."""

    def __init__(self) -> None:
        self._objects: dict[str, WorldObject] = {}
        self.version = 0  # bumped on every change; checkers rebuild when it moves

    def _add(self, obj: WorldObject) -> None:
        if not obj.name:
            raise PlanningError("obstacle name must not be empty")
        if obj.name in self._objects:
            raise PlanningError(f"obstacle '{obj.name}' already exists")
        self._objects[obj.name] = obj
        self.version += 1

    def add_box(self, name: str, size: Sequence[float], pose: np.ndarray | None = None) -> None:
        """A box of full sizes ``size`` (3,) (m) centred at ``pose`` (4, 4)."""
        self._add(WorldObject(name, "box", _check_size("box", size, name), _pose(pose, name)))

    def add_cylinder(self, name: str, radius: float, length: float, pose: np.ndarray | None = None) -> None:
        """A cylinder of ``radius`` and ``length`` (m) along the z of ``pose``, centred at its origin."""
        self._add(WorldObject(name, "cylinder", _check_size("cylinder", (radius, length), name), _pose(pose, name)))

    def add_sphere(self, name: str, radius: float, pose: np.ndarray | None = None) -> None:
        """A sphere of ``radius`` (m) centred at ``pose``."""
        self._add(WorldObject(name, "sphere", _check_size("sphere", (radius,), name), _pose(pose, name)))

    def add_mesh(self, name: str, vertices: np.ndarray, faces: np.ndarray, pose: np.ndarray | None = None) -> None:
        """A triangle mesh: ``vertices`` (k, 3) in the mesh frame, ``faces`` (m, 3) indices."""
        v = np.asarray(vertices, dtype=float)
        f = np.asarray(faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise PlanningError(f"{name}: vertices must be a finite (k >= 3, 3) array, got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1 or f.min() < 0 or f.max() >= v.shape[0]:
            raise PlanningError(f"{name}: faces must be (m, 3) indices into {v.shape[0]} vertices, got {f.shape}")
        self._add(WorldObject(name, "mesh", (), _pose(pose, name), v.copy(), f.copy()))

    def add_convex(self, name: str, vertices: np.ndarray, pose: np.ndarray | None = None) -> None:
        """The convex hull of ``vertices`` (k >= 4, 3) given in the shape frame."""
        v = np.asarray(vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
            raise PlanningError(f"{name}: convex vertices must be a finite (k >= 4, 3) array, got {v.shape}")
        self._add(WorldObject(name, "convex", (), _pose(pose, name), v.copy()))

    def remove(self, name: str) -> None:
        if name not in self._objects:
            raise PlanningError(f"no obstacle '{name}'; known: {sorted(self._objects)}")
        del self._objects[name]
        self.version += 1

    def names(self) -> list[str]:
        return list(self._objects)

    def objects(self) -> list[WorldObject]:
        return list(self._objects.values())

    def __len__(self) -> int:
        return len(self._objects)

    def __contains__(self, name: object) -> bool:
        return name in self._objects


@dataclass(frozen=True)
class AttachedShape:
    """One shape of an object held by the tool: kind, size (as in WorldObject), pose in the tool frame."""

    kind: str
    size: tuple[float, ...]
    pose: np.ndarray
    vertices: np.ndarray | None = None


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


def _coal_geometry(kind: str, size: tuple[float, ...], vertices: np.ndarray | None, faces: np.ndarray | None):
    if kind == "box":
        return coal.Box(*size)
    if kind == "cylinder":
        return coal.Cylinder(size[0], size[1])
    if kind == "sphere":
        return coal.Sphere(size[0])
    if kind == "convex":
        hull = ConvexHull(vertices)
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(0, 0)
        bvh.addVertices(np.asarray(vertices, dtype=float))
        bvh.addTriangles(np.asarray(hull.simplices, dtype=np.int64))
        bvh.endModel()
        bvh.buildConvexHull(True, "Qt")
        return bvh.convex
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(0, 0)
    bvh.addVertices(np.asarray(vertices, dtype=float))
    bvh.addTriangles(np.asarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def _fcl_geometry(kind: str, size: tuple[float, ...], vertices: np.ndarray | None, faces: np.ndarray | None):
    import fcl

    if kind == "box":
        return fcl.Box(*size)
    if kind == "cylinder":
        return fcl.Cylinder(size[0], size[1])
    if kind == "sphere":
        return fcl.Sphere(size[0])
    if kind == "capsule":
        return fcl.Capsule(size[0], size[1])
    if kind == "convex":
        hull = ConvexHull(vertices)
        v = np.asarray(vertices, dtype=float)[hull.vertices]
        remap = {int(old): i for i, old in enumerate(hull.vertices)}
        tris = [[remap[int(a)] for a in s] for s in hull.simplices]
        flat = np.array([x for t in tris for x in (3, *t)], dtype=np.int32)
        return fcl.Convex(v, len(tris), flat)
    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(faces))
    m.addSubModel(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int32))
    m.endModel()
    return m


def _bounding_sphere(kind: str, size: tuple[float, ...], vertices: np.ndarray | None) -> tuple[np.ndarray, float]:
    """Centre (3,) in the shape frame and radius (m) of a sphere enclosing the shape."""
    if kind == "box":
        return np.zeros(3), float(np.linalg.norm(np.asarray(size) / 2))
    if kind in ("cylinder", "capsule"):
        extra = size[0] if kind == "capsule" else 0.0
        return np.zeros(3), float(np.hypot(size[0], size[1] / 2) + extra)
    if kind == "sphere":
        return np.zeros(3), float(size[0])
    v = np.asarray(vertices, dtype=float)
    c = (v.min(axis=0) + v.max(axis=0)) / 2
    return c, float(np.max(np.linalg.norm(v - c, axis=1)))


def _bounding_sphere_coal(geo) -> tuple[np.ndarray, float]:
    if isinstance(geo, coal.Box):
        return _bounding_sphere("box", tuple(2 * np.asarray(geo.halfSide)), None)
    if isinstance(geo, coal.Cylinder):
        return _bounding_sphere("cylinder", (geo.radius, 2 * geo.halfLength), None)
    if isinstance(geo, coal.Capsule):
        return _bounding_sphere("capsule", (geo.radius, 2 * geo.halfLength), None)
    if isinstance(geo, coal.Sphere):
        return _bounding_sphere("sphere", (geo.radius,), None)
    if isinstance(geo, coal.BVHModelBase):
        return _bounding_sphere("mesh", (), np.array(geo.vertices(), dtype=float))
    if isinstance(geo, coal.ConvexBase):
        return _bounding_sphere("convex", (), np.array(geo.points(), dtype=float))
    raise PlanningError(f"unsupported robot geometry {type(geo).__name__}")


# --- certified self pairs ----------------------------------------------------------------------------
#
# A robot self pair whose two geometries are separated by at most two revolute joints has a relative pose
# that depends only on those (one or two) joint angles, periodically in 2 pi. The joint circle(s) are cut into
# cells of width h; when the pair is farther apart than ``delta = sum_i r_i h_i / 2`` at the centre of a cell,
# it is collision-free everywhere in that cell: turning joint i by at most h_i / 2 moves the points of one
# geometry relative to the other by at most r_i h_i / 2 (r_i: the smaller of the two geometries' largest
# distances to the joint axis, computed conservatively). Cells are decided lazily, once per robot and pair,
# with one coal collision query at the cell centre with ``security_margin = delta + CERT_EPS``; a cell that
# is not proven free falls back to the exact pair check. The answers are identical to the plain check.

CERT_TARGET = 0.0025  # m: half-cell motion bound per joint (cell widths are chosen for it)
CERT_EPS = 1e-4  # m: extra margin that absorbs floating-point error in the cell-centre test
CERT_MAX_CELLS = 1 << 18
CERT_EAGER_CELLS = 4096  # tables this small are filled at once (a pair proven free everywhere is then skipped)
CERT_NEAR = 0.05  # m: pairs never this close at sampled joint angles are left to the broad phase
_TWO_PI = 2.0 * math.pi
_CERTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # RobotModel -> {(name_a, name_b): cert}


def _geometry_points(g: pin.GeometryObject) -> tuple[np.ndarray, float]:
    """Points (k, 3) in the geometry's joint frame and a radius (m) such that the geometry lies within
    ``radius`` of their convex hull (vertices for meshes and convex shapes, a bounding sphere otherwise)."""
    geo = g.geometry
    M = g.placement
    if isinstance(geo, coal.BVHModelBase):
        pts, rad = np.array(geo.vertices(), dtype=float), 0.0
    elif isinstance(geo, coal.ConvexBase):
        pts, rad = np.array(geo.points(), dtype=float), 0.0
    else:
        c, rad = _bounding_sphere_coal(geo)
        pts = c[None]
    return pts @ M.rotation.T + M.translation, rad


def _max_line_distance(pts: np.ndarray, rad: float, origin: np.ndarray, axis: np.ndarray) -> float:
    rel = pts - origin
    perp = rel - np.outer(rel @ axis, axis)
    return float(np.max(np.linalg.norm(perp, axis=1)) + rad)


def _max_point_distance(pts: np.ndarray, rad: float, origin: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(pts - origin, axis=1)) + rad)


def _revolute_axis(model: pin.Model, j: int) -> np.ndarray | None:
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


class _PairCertificate:
    """Lazily filled table of joint-angle cells in which one robot self pair is proven collision-free."""

    def __init__(self, robot: RobotModel, ga: pin.GeometryObject, gb: pin.GeometryObject, chain: list[int]):
        model = robot.model
        self.cols = [int(model.joints[j].idx_q) for j in chain]
        pa, ra = _geometry_points(ga)  # in the frame of joint ga.parentJoint (upstream)
        pb, rb = _geometry_points(gb)  # in the frame of joint gb.parentJoint (downstream)
        radii = []
        for k, j in enumerate(chain):
            axis = _revolute_axis(model, j)
            Mj = model.jointPlacements[j]
            if len(chain) == 1:
                r_a = _max_line_distance(pa, ra, Mj.translation, Mj.rotation @ axis)
                r_b = _max_line_distance(pb, rb, np.zeros(3), axis)
            elif k == 0:  # axis fixed to A; B is one more joint away
                r_a = _max_line_distance(pa, ra, Mj.translation, Mj.rotation @ axis)
                off = float(np.linalg.norm(model.jointPlacements[chain[1]].translation))
                r_b = _max_point_distance(pb, rb, np.zeros(3)) + off
            else:  # axis fixed to B; A is one more joint away
                r_b = _max_line_distance(pb, rb, np.zeros(3), axis)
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


def _certificate(robot: RobotModel, ga: pin.GeometryObject, gb: pin.GeometryObject) -> _PairCertificate | None:
    """The shared certificate of a robot self pair (geometries ordered upstream first), or None."""
    if ga.parentJoint > gb.parentJoint:
        ga, gb = gb, ga
    per_robot = _CERTS.setdefault(robot, {})
    key = (ga.name, gb.name)
    if key not in per_robot:
        chain = _chain(robot.model, ga.parentJoint, gb.parentJoint)
        # primitive pairs cost about as much to check as a table look-up: only pairs with a mesh are certified
        mesh = isinstance(ga.geometry, coal.BVHModelBase) or isinstance(gb.geometry, coal.BVHModelBase)
        ok = mesh and bool(chain) and all(_revolute_axis(robot.model, j) is not None for j in chain)
        cert = _PairCertificate(robot, ga, gb, chain) if ok else None
        if cert is not None and not cert.usually_near():
            cert = None
        if cert is not None and cert.table.size <= CERT_EAGER_CELLS:
            cert.always_free = cert.fill_all()
        per_robot[key] = cert
    return per_robot[key]


class CollisionChecker:
    """Collision queries for a robot among obstacles, with attached objects.

    Args:
        robot: the arm (its ``geom_model`` must be loaded).
        world: obstacles; later changes to it are picked up on the next query.
        backend: "coal" (pinocchio + coal, broad phase) or "fcl" (python-fcl).
        padding: safety margin (m) on pairs involving an obstacle, >= 0.
        broadphase: cull pairs by world AABBs before the narrow phase (coal backend only; exact, 3-5x faster).
        certify: answer robot self pairs separated by at most two revolute joints from lazily filled,
            per-robot tables of joint-angle cells proven collision-free (coal backend only; exact: a cell not
            proven free falls back to the pair's own check; see ``_PairCertificate``).
    """

    def __init__(
        self,
        robot: RobotModel,
        world: CollisionWorld | None = None,
        backend: str = "coal",
        padding: float = 0.0,
        *,
        broadphase: bool = True,
        certify: bool = True,
    ) -> None:
        if backend not in BACKENDS:
            raise PlanningError(f"unknown collision backend '{backend}'; known: {BACKENDS}")
        if robot.geom_model is None:
            raise PlanningError("the robot model was loaded without collision geometry (load_geometry=False)")
        if not (np.isfinite(padding) and padding >= 0):
            raise PlanningError(f"padding must be >= 0 m, got {padding}")
        self.robot = robot
        self.world = world if world is not None else CollisionWorld()
        self.backend = backend
        self.padding = float(padding)
        self.broadphase = bool(broadphase)
        self.certify = bool(certify)
        self.checks = 0
        self.check_time = 0.0
        self._attached: dict[str, tuple[list[AttachedShape], int, set[str]]] = {}
        self._allowed: set[frozenset[str]] = set()
        self._world_version = -1
        self._dirty = True
        gm = robot.geom_model
        self._robot_geoms = list(gm.geometryObjects)
        self._robot_owner = [robot.model.frames[g.parentFrame].name for g in self._robot_geoms]
        self._robot_links = set(self._robot_owner)
        disabled = {frozenset(p) for p in robot.srdf.disabled_pairs}
        self._disabled = disabled
        self._fcl_cache: dict[int, object] = {}

    # --- configuration --------------------------------------------------------------------------
    def attach(
        self,
        name: str,
        shapes: Iterable[tuple[str, Sequence[float], np.ndarray] | AttachedShape],
        frame: str | None = None,
        allowed: Iterable[str] | None = None,
    ) -> None:
        """Attach an object (e.g. the held block) to a robot frame; it moves with it.

        Args:
            name: object name (reported in colliding pairs; usable in ``allow``).
            shapes: ``(kind, size, pose_in_frame (4, 4))`` tuples (kinds as in ``CollisionWorld``; for
                "convex" pass an ``AttachedShape`` with vertices) or ``AttachedShape``s.
            frame: robot frame the poses are given in; default the robot's tool frame.
            allowed: robot link names the object may touch; default every link fixed to the same joint
                as ``frame`` (the gripper and its fingers, which hold it).
        """
        if not name or name in self._attached or name in self.world or name in self._robot_links:
            raise PlanningError(f"attached object name '{name}' is empty or already used")
        fid = self.robot.frame_id(frame) if frame is not None else self.robot.tool_frame_id
        parsed: list[AttachedShape] = []
        for s in shapes:
            if isinstance(s, AttachedShape):
                parsed.append(s)
                continue
            kind, size, pose = s
            if kind == "convex":
                raise PlanningError(f"{name}: pass convex shapes as AttachedShape(kind, (), pose, vertices)")
            parsed.append(AttachedShape(kind, _check_size(kind, size, name), _pose(pose, name)))
        if not parsed:
            raise PlanningError(f"attached object '{name}' has no shapes")
        joint = self.robot.model.frames[fid].parentJoint
        if allowed is None:
            allow = {o for g, o in zip(self._robot_geoms, self._robot_owner, strict=True) if g.parentJoint == joint}
        else:
            allow = set(allowed)
            unknown = allow - self._robot_links
            if unknown:
                raise PlanningError(f"{name}: allowed links {sorted(unknown)} are not robot collision links")
        self._attached[name] = (parsed, fid, allow)
        self._dirty = True

    def detach(self, name: str) -> None:
        if name not in self._attached:
            raise PlanningError(f"no attached object '{name}'; attached: {sorted(self._attached)}")
        del self._attached[name]
        self._dirty = True

    def attached(self) -> list[str]:
        return list(self._attached)

    def allow(self, a: str, b: str) -> None:
        """Ignore collisions between ``a`` and ``b`` (robot link, obstacle or attached-object names)."""
        known = self._robot_links | set(self.world.names()) | set(self._attached)
        for x in (a, b):
            if x not in known:
                raise PlanningError(f"allow: unknown name '{x}'; known: {sorted(known)}")
        self._allowed.add(frozenset((a, b)))
        self._dirty = True

    # --- model building -------------------------------------------------------------------------
    def _rebuild(self) -> None:
        robot = self.robot
        gm = robot.geom_model.copy()
        owners = list(self._robot_owner)
        kinds = ["robot"] * len(owners)
        shapes: list[tuple[str, tuple, np.ndarray | None, np.ndarray | None]] = [("robot", (), None, None)] * len(
            owners
        )
        for obj in self.world.objects():
            geom = _coal_geometry(obj.kind, obj.size, obj.vertices, obj.faces)
            gm.addGeometryObject(pin.GeometryObject(f"world/{obj.name}", 0, 0, pin.SE3(obj.pose), geom))
            owners.append(obj.name)
            kinds.append("world")
            shapes.append((obj.kind, obj.size, obj.vertices, obj.faces))
        for name, (parts, fid, _allow) in self._attached.items():
            frame = robot.model.frames[fid]
            for i, s in enumerate(parts):
                geom = _coal_geometry(s.kind, s.size, s.vertices, None)
                placement = frame.placement * pin.SE3(s.pose)
                go = pin.GeometryObject(f"attached/{name}/{i}", frame.parentJoint, fid, placement, geom)
                gm.addGeometryObject(go)
                owners.append(name)
                kinds.append("attached")
                shapes.append((s.kind, s.size, s.vertices, None))
        pairs: list[tuple[int, int]] = []
        ng = len(owners)
        joints = [g.parentJoint for g in gm.geometryObjects]
        for i in range(ng):
            for j in range(i + 1, ng):
                if self._pair_active(i, j, owners, kinds, joints):
                    pairs.append((i, j))
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        world_pair = np.array([kinds[i] == "world" or kinds[j] == "world" for i, j in pairs], dtype=bool)
        gd = self._geometry_data(gm, world_pair)
        certs: list[tuple[int, _PairCertificate]] = []
        if self.backend == "coal" and self.certify:
            for k, (i, j) in enumerate(pairs):
                if kinds[i] == "robot" and kinds[j] == "robot":
                    cert = _certificate(robot, gm.geometryObjects[i], gm.geometryObjects[j])
                    if cert is not None:
                        certs.append((k, cert))
        # the fast query runs on a second GeometryData in which the certified pairs are switched off
        gd_fast = gd
        if certs:
            gd_fast = self._geometry_data(gm, world_pair)
            for k, _ in certs:
                gd_fast.deactivateCollisionPair(k)
        self._gm, self._gd, self._owners, self._kinds, self._pairs = gm, gd, owners, kinds, pairs
        self._gd_fast, self._certs = gd_fast, certs
        self._certs_open = [(k, c) for k, c in certs if not c.always_free]  # the ones a query must look up
        self._world_pair = world_pair
        self._shapes = shapes
        self._manager = None
        if self.backend == "coal" and self.broadphase and self.padding == 0.0:
            self._manager = pin.BroadPhaseManager_NaiveCollisionManager(robot.model, gm, gd_fast)
        if self.backend == "fcl":
            self._build_fcl()
        self._world_version = self.world.version
        self._dirty = False
        log.debug(
            "collision model: %d geometries, %d pairs (%d certified) (%s)", ng, len(pairs), len(certs), self.backend
        )

    def _geometry_data(self, gm: pin.GeometryModel, world_pair: np.ndarray) -> pin.GeometryData:
        gd = pin.GeometryData(gm)
        for k, wp in enumerate(world_pair):
            gd.collisionRequests[k].num_max_contacts = 1
            if wp and self.padding > 0:
                gd.collisionRequests[k].security_margin = self.padding
        return gd

    def _pair_active(self, i: int, j: int, owners: list[str], kinds: list[str], joints: list[int]) -> bool:
        a, b = owners[i], owners[j]
        ka, kb = kinds[i], kinds[j]
        if ka == "world" and kb == "world":
            return False
        if a == b:
            return False
        if frozenset((a, b)) in self._allowed:
            return False
        if ka == "robot" and kb == "robot":
            return joints[i] != joints[j] and frozenset((a, b)) not in self._disabled
        if "attached" in (ka, kb) and "robot" in (ka, kb):
            att, link = (a, b) if ka == "attached" else (b, a)
            return link not in self._attached[att][2]
        if ka == "attached" and kb == "attached":
            return joints[i] != joints[j]
        return True

    def _ensure(self) -> None:
        if self._dirty or self.world.version != self._world_version:
            self._rebuild()

    # --- fcl backend ------------------------------------------------------------------------------
    def _robot_fcl_geometry(self, g: pin.GeometryObject):
        geo = g.geometry
        if isinstance(geo, coal.Box):
            return _fcl_geometry("box", tuple(2 * np.asarray(geo.halfSide)), None, None)
        if isinstance(geo, coal.Cylinder):
            return _fcl_geometry("cylinder", (geo.radius, 2 * geo.halfLength), None, None)
        if isinstance(geo, coal.Sphere):
            return _fcl_geometry("sphere", (geo.radius,), None, None)
        if isinstance(geo, coal.Capsule):
            return _fcl_geometry("capsule", (geo.radius, 2 * geo.halfLength), None, None)
        if isinstance(geo, coal.BVHModelBase):
            v = np.array(geo.vertices(), dtype=float)
            tris = np.array([[t[0], t[1], t[2]] for t in (geo.tri_indices(k) for k in range(geo.num_tris))])
            return _fcl_geometry("mesh", (), v, tris)
        if isinstance(geo, coal.ConvexBase):
            return _fcl_geometry("convex", (), np.array(geo.points(), dtype=float), None)
        raise PlanningError(f"fcl backend: unsupported robot geometry {type(geo).__name__} in {g.name}")

    def _build_fcl(self) -> None:
        import fcl

        objs = []
        centres, radii = [], []
        for k, g in enumerate(self._gm.geometryObjects):
            if self._kinds[k] == "robot":
                if k not in self._fcl_cache:
                    self._fcl_cache[k] = (self._robot_fcl_geometry(g), _bounding_sphere_coal(g.geometry))
                geom, (c, r) = self._fcl_cache[k]
            else:
                kind, size, verts, faces = self._shapes[k]
                geom = _fcl_geometry(kind, size, verts, faces)
                c, r = _bounding_sphere(kind, size, verts)
            objs.append(fcl.CollisionObject(geom, fcl.Transform()))
            centres.append(c)
            radii.append(r)
        self._fcl_objs = objs
        self._fcl_centres = np.array(centres, dtype=float).reshape(-1, 3)
        pairs = np.array(self._pairs, dtype=int).reshape(-1, 2)
        self._fcl_pi, self._fcl_pj = pairs[:, 0], pairs[:, 1]
        r = np.array(radii, dtype=float)
        # a pair needs a narrow-phase test only when the bounding spheres (plus padding) overlap
        self._fcl_reach = r[self._fcl_pi] + r[self._fcl_pj] + np.where(self._world_pair, self.padding, 0.0) + 1e-9
        self._fcl_req = fcl.CollisionRequest(num_max_contacts=1)
        self._fcl_dreq = fcl.DistanceRequest()

    def _fcl_update(self, q: np.ndarray) -> np.ndarray:
        """Pose every fcl object from pinocchio's FK; returns world centres of the bounding spheres (g, 3)."""
        import fcl

        pin.updateGeometryPlacements(self.robot.model, self.robot.data, self._gm, self._gd, q)
        centres = np.empty_like(self._fcl_centres)
        for k, o in enumerate(self._fcl_objs):
            M = self._gd.oMg[k]
            R, p = M.rotation, M.translation
            o.setTransform(fcl.Transform(R, p))
            centres[k] = R @ self._fcl_centres[k] + p
        return centres

    def _fcl_pair_collides(self, i: int, j: int, world_pair: bool) -> bool:
        import fcl

        o1, o2 = self._fcl_objs[i], self._fcl_objs[j]
        if world_pair and self.padding > 0:
            d = fcl.distance(o1, o2, self._fcl_dreq, fcl.DistanceResult())
            return d < self.padding
        return fcl.collide(o1, o2, self._fcl_req, fcl.CollisionResult()) > 0

    def _fcl_colliding(self, q: np.ndarray, first: bool) -> list[tuple[int, int]]:
        centres = self._fcl_update(q)
        d = np.linalg.norm(centres[self._fcl_pi] - centres[self._fcl_pj], axis=1)
        found: list[tuple[int, int]] = []
        for k in np.flatnonzero(d <= self._fcl_reach):
            i, j = int(self._fcl_pi[k]), int(self._fcl_pj[k])
            if self._fcl_pair_collides(i, j, bool(self._world_pair[k])):
                found.append((i, j))
                if first:
                    break
        return found

    # --- queries ----------------------------------------------------------------------------------
    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.n,) or not np.all(np.isfinite(q)):
            raise PlanningError(f"configuration must be a finite array of shape ({self.robot.n},), got {q!r}")
        return q

    def _collides(self, q: np.ndarray) -> bool:
        """Fast path: q already validated, model up to date."""
        self.checks += 1
        if self.backend == "fcl":
            return bool(self._fcl_colliding(q, True))
        if self._manager is not None:
            hit = pin.computeCollisions(self.robot.model, self.robot.data, self._manager, q, True)
        else:
            hit = pin.computeCollisions(self.robot.model, self.robot.data, self._gm, self._gd_fast, q, True)
        if hit:
            return True
        # certified self pairs (the placements in _gd_fast are those of q now)
        if not self._certs_open:
            return False
        ql = q.tolist()
        for k, cert in self._certs_open:
            c = cert.cell(ql)
            s = cert.table[c]
            if s < 0:
                s = cert.table[c] = cert.fill(c)
            if s == 0 and pin.computeCollision(self._gm, self._gd_fast, k):
                return True
        return False

    def in_collision(self, q) -> bool:
        """True when any checked pair collides (or is closer than ``padding`` to an obstacle)."""
        q = self._q(q)
        self._ensure()
        t = time.perf_counter()
        out = self._collides(q)
        self.check_time += time.perf_counter() - t
        return out

    def is_valid(self, q) -> bool:
        """Within the joint limits and collision-free."""
        q = self._q(q)
        if not self.robot.within_limits(q):
            return False
        self._ensure()
        return not self._collides(q)

    def validity_function(self, check_limits: bool = True):
        """A fast ``f(q: np.ndarray) -> bool`` for planners (no shape checks).

        Args:
            check_limits: also reject states outside the joint limits (a sampler bounded by the limits,
                like OMPL's, can skip this).
        """
        self._ensure()
        lower, upper = self.robot.lower - 1e-9, self.robot.upper + 1e-9
        collides = self._collides
        if not check_limits:

            def free(q: np.ndarray) -> bool:
                return not collides(q)

            return free

        def valid(q: np.ndarray) -> bool:
            if np.any(q < lower) or np.any(q > upper):
                return False
            return not collides(q)

        return valid

    def colliding_pairs(self, q) -> list[tuple[str, str]]:
        """All colliding pairs at ``q`` as (name, name): robot link, obstacle or attached-object names."""
        q = self._q(q)
        self._ensure()
        self.checks += 1
        if self.backend == "fcl":
            idx = self._fcl_colliding(q, False)
        else:
            pin.computeCollisions(self.robot.model, self.robot.data, self._gm, self._gd, q, False)
            idx = [self._pairs[k] for k, r in enumerate(self._gd.collisionResults) if r.isCollision()]
        names = sorted({(self._owners[i], self._owners[j]) for i, j in idx})
        return names

    def min_distance(self, q, world_only: bool = False) -> float:
        """Smallest distance (m) over the checked pairs (0 or negative when in collision; inf if none).

        Args:
            q: (n,) configuration.
            world_only: only pairs that involve an obstacle (ignore self and robot-vs-attached pairs).
        """
        q = self._q(q)
        self._ensure()
        sel = [k for k in range(len(self._pairs)) if self._world_pair[k] or not world_only]
        if not sel:
            return float("inf")
        if self.backend == "fcl":
            import fcl

            self._fcl_update(q)
            best = float("inf")  # exact distance over every selected pair (no sphere culling)
            for k in sel:
                i, j = self._pairs[k]
                d = fcl.distance(self._fcl_objs[i], self._fcl_objs[j], self._fcl_dreq, fcl.DistanceResult())
                best = min(best, float(d))
            return best
        pin.computeDistances(self.robot.model, self.robot.data, self._gm, self._gd, q)
        res = self._gd.distanceResults
        return float(min(res[k].min_distance for k in sel))

    def check_path(self, path: np.ndarray, resolution: float = 0.01) -> PathCheck:
        """Dense re-check: interpolate linearly with steps of at most ``resolution`` rad (L-inf norm,
        i.e. no joint moves more than ``resolution`` between checked states) and check every state.

        Args:
            path: (k, n) waypoints.
            resolution: step bound (rad).
        """
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != self.robot.n or not np.all(np.isfinite(path)):
            raise PlanningError(f"path must be a finite (k, {self.robot.n}) array, got shape {path.shape}")
        states, seg = densify(path, resolution)
        valid = self.validity_function()
        for k, q in enumerate(states):
            if not valid(q):
                pairs = self.colliding_pairs(q) if self.robot.within_limits(q) else []
                return PathCheck(False, int(seg[k]), q.copy(), k + 1, pairs)
        return PathCheck(True, -1, None, len(states))

    @property
    def num_pairs(self) -> int:
        self._ensure()
        return len(self._pairs)

    def certified_pairs(self) -> list[tuple[str, str]]:
        """Robot self pairs answered from the per-robot tables of proven-free joint-angle cells (see ``certify``)."""
        self._ensure()
        return sorted({(self._owners[self._pairs[k][0]], self._owners[self._pairs[k][1]]) for k, _ in self._certs})

    def pair_names(self) -> list[tuple[str, str]]:
        """The checked pairs by owner name (duplicates removed)."""
        self._ensure()
        return sorted({(self._owners[i], self._owners[j]) for i, j in self._pairs})
