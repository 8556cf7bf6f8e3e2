"""Collision world and checker: robot self-collision, robot vs obstacles, objects held by the tool.

A :class:`CollisionWorld` is a plain list of named shapes with world poses. A :class:`CollisionChecker`
joins it with a :class:`planning.robot.RobotModel`'s collision geometry and answers, for a joint
configuration ``q`` (rad, shape ``(n,)``): in collision or not, which pairs collide, the minimum distance.

Two backends answer the same questions:

- ``"coal"`` (default, the faster one measured, see ``docs/planning-benchmarks.md``): the shapes are added
  to a copy of the robot's pinocchio ``GeometryModel`` and checked with ``pinocchio.computeCollisions``
  (stop at the first collision) through a ``BroadPhaseManager_DynamicAABBTree``.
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
import time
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


class CollisionChecker:
    """Collision queries for a robot among obstacles, with attached objects.

    Args:
        robot: the arm (its ``geom_model`` must be loaded).
        world: obstacles; later changes to it are picked up on the next query.
        backend: "coal" (pinocchio + coal, broad phase) or "fcl" (python-fcl).
        padding: safety margin (m) on pairs involving an obstacle, >= 0.
        broadphase: use pinocchio's dynamic AABB tree (coal backend only; exact, 3-5x faster).
    """

    def __init__(
        self,
        robot: RobotModel,
        world: CollisionWorld | None = None,
        backend: str = "coal",
        padding: float = 0.0,
        *,
        broadphase: bool = True,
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
        gd = pin.GeometryData(gm)
        world_pair = np.array([kinds[i] == "world" or kinds[j] == "world" for i, j in pairs], dtype=bool)
        if self.padding > 0:
            for k, wp in enumerate(world_pair):
                if wp:
                    gd.collisionRequests[k].security_margin = self.padding
        for k in range(len(pairs)):
            gd.collisionRequests[k].num_max_contacts = 1
        self._gm, self._gd, self._owners, self._kinds, self._pairs = gm, gd, owners, kinds, pairs
        self._world_pair = world_pair
        self._shapes = shapes
        self._manager = None
        if self.backend == "coal" and self.broadphase and self.padding == 0.0:
            self._manager = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(robot.model, gm, gd)
        if self.backend == "fcl":
            self._build_fcl()
        self._world_version = self.world.version
        self._dirty = False
        log.debug("collision model: %d geometries, %d pairs (%s)", ng, len(pairs), self.backend)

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
            return pin.computeCollisions(self.robot.model, self.robot.data, self._manager, q, True)
        return pin.computeCollisions(self.robot.model, self.robot.data, self._gm, self._gd, q, True)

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

    def pair_names(self) -> list[tuple[str, str]]:
        """The checked pairs by owner name (duplicates removed)."""
        self._ensure()
        return sorted({(self._owners[i], self._owners[j]) for i, j in self._pairs})
