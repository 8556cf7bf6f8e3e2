"""The coal backend: pinocchio + coal on the collision model's ``GeometryModel``.

Checks call ``pinocchio.computeCollisions`` (stop at the first collision) behind a broad phase (pinocchio's
``BroadPhaseManager_NaiveCollisionManager``: every pair of world AABBs is compared, which for the 20-30
geometries here is cheaper than maintaining coal's dynamic AABB tree; see ``docs/planning-benchmarks.md``).
Distances for certified paths (:meth:`CoalBackend.pair_distance_bounds`) are asked of a copy of the
model whose meshes are replaced by their convex hulls: GJK on hulls takes about a microsecond a pair where
coal's mesh distance takes 0.1-1 ms, and a hull's distance never exceeds its mesh's.
Padding is coal's ``security_margin`` on the pairs that involve an obstacle; with padding the broad phase
is off (it would ignore the margin) and the pairs are checked one by one. Certified robot self pairs (see
:mod:`planning.collision.certificates`) are switched off in the fast query and looked up in their tables.
"""

from __future__ import annotations

import weakref

import coal
import numpy as np
import pinocchio as pin

from planning.collision.certificates import PairCertificate, certify_self_pairs
from planning.collision.model import CollisionModel
from planning.collision.shapes import convex_hull_geometry
from planning.robot import RobotModel

__all__ = ["CoalBackend"]

_HULLS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # RobotModel -> {geometry index: hull}


class CoalBackend:
    """Collision queries with pinocchio and coal.

    Args:
        robot: the arm.
        padding: safety margin (m) on pairs involving an obstacle, >= 0.
        broadphase: cull pairs by world AABBs before the narrow phase (exact; used only without padding).
        certify: answer the robot self pairs that have a pair certificate from its table of proven-free cells.
    """

    def __init__(self, robot: RobotModel, padding: float, *, broadphase: bool, certify: bool) -> None:
        self.robot = robot
        self.padding = padding
        self.broadphase = broadphase
        self.certify = certify
        self.certificates: list[tuple[int, PairCertificate]] = []

    def build(self, model: CollisionModel) -> None:
        """Geometry data (all pairs, and a fast one without the certified pairs) and the broad phase."""
        robot = self.robot
        gm = model.geometry
        gd = self._geometry_data(gm, model.world_pair)
        certs = certify_self_pairs(robot, model) if self.certify else []
        # the fast query runs on a second GeometryData in which the certified pairs are switched off
        gd_fast = gd
        if certs:
            gd_fast = self._geometry_data(gm, model.world_pair)
            for k, _ in certs:
                gd_fast.deactivateCollisionPair(k)
        self._gm, self._gd, self._gd_fast, self._pairs = gm, gd, gd_fast, model.pairs
        self.certificates = certs
        self._certs_open = [(k, c) for k, c in certs if not c.always_free]  # the ones a query must look up
        self._hulls: tuple[pin.GeometryModel, pin.GeometryData] | None = None  # built on the first bound asked
        self._manager = None
        if self.broadphase and self.padding == 0.0:
            self._manager = pin.BroadPhaseManager_NaiveCollisionManager(robot.model, gm, gd_fast)

    def _geometry_data(self, gm: pin.GeometryModel, world_pair: np.ndarray) -> pin.GeometryData:
        gd = pin.GeometryData(gm)
        for k, wp in enumerate(world_pair):
            gd.collisionRequests[k].num_max_contacts = 1
            if wp and self.padding > 0:
                gd.collisionRequests[k].security_margin = self.padding
        return gd

    def collides(self, q: np.ndarray) -> bool:
        """True when any checked pair collides at ``q`` (n,) (rad), or is closer than the padding (m)."""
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

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[int, int]]:
        """Every colliding pair at ``q`` (n,) as (i, j) geometry indices (certified pairs checked too)."""
        pin.computeCollisions(self.robot.model, self.robot.data, self._gm, self._gd, q, False)
        return [self._pairs[k] for k, r in enumerate(self._gd.collisionResults) if r.isCollision()]

    def min_distance(self, q: np.ndarray, selected: list[int]) -> float:
        """Smallest distance (m) at ``q`` (n,) over the pairs ``selected`` (indices into the model's pairs)."""
        return float(self.pair_distances(q, np.asarray(selected, dtype=int)).min())

    def pair_distances(self, q: np.ndarray, selected: np.ndarray) -> np.ndarray:
        """Distance (m) of each pair ``selected`` (k,) at ``q`` (n,) (0 or negative in contact)."""
        gm, gd = self._gm, self._gd
        pin.updateGeometryPlacements(self.robot.model, self.robot.data, gm, gd, q)
        return np.array([pin.computeDistance(gm, gd, int(k)).min_distance for k in selected], dtype=float)

    def pair_distance_bounds(self, q: np.ndarray, selected: np.ndarray) -> np.ndarray:
        """Distances (m) between the convex hulls of each pair ``selected`` (k,) at ``q`` (n,): lower bounds of
        :meth:`pair_distances`."""
        if self._hulls is None:
            gm = self._gm.copy()
            robot_hulls = _HULLS.setdefault(self.robot, {})  # the robot's own meshes: once per robot
            n_robot = len(self.robot.geom_model.geometryObjects)
            for k, go in enumerate(gm.geometryObjects):
                if not isinstance(go.geometry, coal.BVHModelBase):
                    continue
                if k < n_robot and k in robot_hulls:
                    go.geometry = robot_hulls[k]
                    continue
                go.geometry = convex_hull_geometry(np.array(go.geometry.vertices(), dtype=float))
                if k < n_robot:
                    robot_hulls[k] = go.geometry
            self._hulls = (gm, pin.GeometryData(gm))
        gm, gd = self._hulls
        pin.updateGeometryPlacements(self.robot.model, self.robot.data, gm, gd, q)
        return np.array([pin.computeDistance(gm, gd, int(k)).min_distance for k in selected], dtype=float)
