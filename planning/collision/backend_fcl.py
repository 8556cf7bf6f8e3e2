"""The python-fcl backend: fcl objects built from the collision model's shapes, posed by pinocchio.

Robot geometry is read back from the robot's coal objects (meshes with all their triangles) once per
checker, obstacles and held objects from their plain descriptions on every rebuild. A query poses every
object from pinocchio's forward kinematics, culls the pairs whose bounding spheres (grown by the padding)
do not overlap, and tests the rest pair by pair (python-fcl's own broad-phase manager hands its callback
fresh wrapper objects that cannot be matched to pairs). Padding: a distance query on the pairs that involve
an obstacle (closer than ``padding`` counts as a collision).
"""

from __future__ import annotations

import fcl
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull

from planning.collision.certificates import PairCertificate
from planning.collision.model import CollisionModel
from planning.collision.shapes import ShapeDescription, bounding_sphere, build_geometry, describe_coal_geometry
from planning.robot import RobotModel

__all__ = ["FclBackend", "fcl_geometry"]


def _fcl_convex(vertices: np.ndarray) -> fcl.Convex:
    hull = ConvexHull(vertices)
    v = np.asarray(vertices, dtype=float)[hull.vertices]
    remap = {int(old): i for i, old in enumerate(hull.vertices)}
    tris = [[remap[int(a)] for a in s] for s in hull.simplices]
    flat = np.array([x for t in tris for x in (3, *t)], dtype=np.int32)
    return fcl.Convex(v, len(tris), flat)


def _fcl_mesh(vertices: np.ndarray, faces: np.ndarray) -> fcl.BVHModel:
    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(faces))
    m.addSubModel(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int32))
    m.endModel()
    return m


def fcl_geometry(shape: ShapeDescription) -> fcl.CollisionGeometry:
    """The python-fcl geometry of ``shape`` (a convex shape becomes the convex hull of its vertices)."""
    return build_geometry(shape, fcl, _fcl_convex, _fcl_mesh)


class FclBackend:
    """Collision queries with python-fcl.

    Args:
        robot: the arm.
        padding: safety margin (m) on pairs involving an obstacle, >= 0.
    """

    def __init__(self, robot: RobotModel, padding: float) -> None:
        self.robot = robot
        self.padding = padding
        self.certificates: list[tuple[int, PairCertificate]] = []  # fcl checks every pair
        # robot geometry index -> (fcl geometry, bounding sphere centre (3,) and radius (m)), kept across rebuilds
        self._robot_geometry: dict[int, tuple[fcl.CollisionGeometry, tuple[np.ndarray, float]]] = {}

    def build(self, model: CollisionModel) -> None:
        """One fcl object per geometry of ``model`` and the bounding-sphere reach of every pair."""
        objs = []
        centres, radii = [], []
        for k, g in enumerate(model.geometry.geometryObjects):
            shape = model.shapes[k]
            if shape is None:  # robot geometry
                if k not in self._robot_geometry:
                    robot_shape = describe_coal_geometry(g.geometry, g.name)
                    self._robot_geometry[k] = (fcl_geometry(robot_shape), bounding_sphere(robot_shape))
                geom, (c, r) = self._robot_geometry[k]
            else:
                geom = fcl_geometry(shape)
                c, r = bounding_sphere(shape)
            objs.append(fcl.CollisionObject(geom, fcl.Transform()))
            centres.append(c)
            radii.append(r)
        self._gm = model.geometry
        self._gd = pin.GeometryData(model.geometry)  # placements only
        self._pairs = model.pairs
        self._world_pair = model.world_pair
        self._objs = objs
        self._centres = np.array(centres, dtype=float).reshape(-1, 3)
        pairs = np.array(model.pairs, dtype=int).reshape(-1, 2)
        self._pi, self._pj = pairs[:, 0], pairs[:, 1]
        r = np.array(radii, dtype=float)
        # a pair needs a narrow-phase test only when the bounding spheres (plus padding) overlap
        self._reach = r[self._pi] + r[self._pj] + np.where(model.world_pair, self.padding, 0.0) + 1e-9
        self._req = fcl.CollisionRequest(num_max_contacts=1)
        self._dreq = fcl.DistanceRequest()

    def _update(self, q: np.ndarray) -> np.ndarray:
        """Pose every fcl object from pinocchio's FK; returns world centres of the bounding spheres (g, 3)."""
        pin.updateGeometryPlacements(self.robot.model, self.robot.data, self._gm, self._gd, q)
        centres = np.empty_like(self._centres)
        for k, o in enumerate(self._objs):
            M = self._gd.oMg[k]
            R, p = M.rotation, M.translation
            o.setTransform(fcl.Transform(R, p))
            centres[k] = R @ self._centres[k] + p
        return centres

    def _pair_collides(self, i: int, j: int, world_pair: bool) -> bool:
        o1, o2 = self._objs[i], self._objs[j]
        if world_pair and self.padding > 0:
            d = fcl.distance(o1, o2, self._dreq, fcl.DistanceResult())
            return d < self.padding
        return fcl.collide(o1, o2, self._req, fcl.CollisionResult()) > 0

    def _colliding(self, q: np.ndarray, first: bool) -> list[tuple[int, int]]:
        centres = self._update(q)
        d = np.linalg.norm(centres[self._pi] - centres[self._pj], axis=1)
        found: list[tuple[int, int]] = []
        for k in np.flatnonzero(d <= self._reach):
            i, j = int(self._pi[k]), int(self._pj[k])
            if self._pair_collides(i, j, bool(self._world_pair[k])):
                found.append((i, j))
                if first:
                    break
        return found

    def collides(self, q: np.ndarray) -> bool:
        """True when any checked pair collides at ``q`` (n,) (rad), or is closer than the padding (m)."""
        return bool(self._colliding(q, True))

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[int, int]]:
        """Every colliding pair at ``q`` (n,) as (i, j) geometry indices."""
        return self._colliding(q, False)

    def min_distance(self, q: np.ndarray, selected: list[int]) -> float:
        """Smallest distance (m) at ``q`` (n,) over the pairs ``selected``: exact, no sphere culling."""
        self._update(q)
        best = float("inf")
        for k in selected:
            i, j = self._pairs[k]
            d = fcl.distance(self._objs[i], self._objs[j], self._dreq, fcl.DistanceResult())
            best = min(best, float(d))
        return best

    def pair_distances(self, q: np.ndarray, selected: np.ndarray) -> np.ndarray:
        """Distance (m) of each pair ``selected`` (k,) at ``q`` (n,) (0 or negative in contact)."""
        self._update(q)
        out = np.empty(len(selected))
        for n, k in enumerate(selected):
            i, j = self._pairs[int(k)]
            out[n] = fcl.distance(self._objs[i], self._objs[j], self._dreq, fcl.DistanceResult())
        return out

    def pair_distance_bounds(self, q: np.ndarray, selected: np.ndarray) -> np.ndarray:
        """The exact distances (this backend has no cheaper bound)."""
        return self.pair_distances(q, selected)
