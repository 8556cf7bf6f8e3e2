"""Smooth clearances for optimisers: moving geometry covered by spheres, distances to obstacles as CasADi.

The checker's collision model (every pair it checks: robot links and held objects against obstacles, robot
self pairs, held objects against the links they may not touch) is turned into one CasADi function
``q -> distances``, one entry per *item*: a covering sphere of a moving geometry against an obstacle
(box, cylinder or sphere exactly; a mesh or convex obstacle by its axis-aligned bounding box), or two
covering spheres of a self pair. Covering spheres enclose their geometry (a box is cut into near-cubic
cells, each enclosed by a sphere; a cylinder or capsule by spheres along its axis, spaced at most one
radius apart), so an item's distance never exceeds the true distance of its pair: a clearance the
optimiser keeps on every item is kept, at least, by the real geometry.

Distances are signed (negative inside) and smooth away from the obstacle surface's edges, which is what
an interior-point solver needs. The non-differentiable checker (coal) remains the judge: an optimised
trajectory is re-measured with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from planning.collision.checker import CollisionChecker
from planning.collision.shapes import ShapeDescription, describe_coal_geometry
from planning.errors import PlanningError
from planning.symbolic import SymbolicKinematics

__all__ = ["ClearanceModel", "ClearanceItem", "covering_spheres"]

_EPS = 1e-12  # inside square roots, so that their gradient stays finite at zero


def covering_spheres(shape: ShapeDescription) -> tuple[np.ndarray, np.ndarray]:
    """Spheres whose union encloses ``shape``, in the shape's frame.

    Args:
        shape: a box, cylinder, capsule or sphere; a mesh or convex shape is covered as its bounding box.

    Returns:
        ``(centres (m, 3), radii (m,))`` in metres.
    """
    kind, size = shape.kind, shape.size
    if kind == "sphere":
        return np.zeros((1, 3)), np.array([float(size[0])])
    if kind in ("cylinder", "capsule"):
        radius = float(size[0])
        length = float(size[1]) + (2 * radius if kind == "capsule" else 0.0)
        count = max(1, int(np.ceil(length / radius)))
        step = length / count
        z = -length / 2 + step * (np.arange(count) + 0.5)
        centres = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
        return centres, np.full(count, float(np.hypot(radius, step / 2)))
    if kind == "box":
        half = np.asarray(size, dtype=float) / 2
        centre = np.zeros(3)
    else:
        v = np.asarray(shape.vertices, dtype=float)
        lo, hi = v.min(axis=0), v.max(axis=0)
        half, centre = (hi - lo) / 2, (hi + lo) / 2
    cell = 2 * max(float(half.min()), 1e-4)
    counts = np.maximum(1, np.ceil(2 * half / cell - 1e-9)).astype(int)
    cell_half = half / counts
    axes = [centre[i] - half[i] + cell_half[i] * (2 * np.arange(counts[i]) + 1) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid, np.full(len(grid), float(np.linalg.norm(cell_half)))


@dataclass(frozen=True)
class ClearanceItem:
    """One entry of the distance vector.

    Attributes:
        pair: the checked pair's owner names (robot link, held object or obstacle).
        world: True when the item involves an obstacle (its distance is a clearance to the world).
    """

    pair: tuple[str, str]
    world: bool


def _point_distance(c, shape: ShapeDescription, pose: np.ndarray, lib):
    """Signed distance (m) from points ``c`` to an obstacle of ``shape`` at world ``pose`` (4, 4).

    With ``lib`` numpy, ``c`` is (k, 3) and the result (k,); with ``lib`` casadi, ``c`` is an SX (3, 1).
    """
    R, t = pose[:3, :3], pose[:3, 3]
    kind = shape.kind
    if kind in ("mesh", "convex"):
        v = np.asarray(shape.vertices, dtype=float)
        lo, hi = v.min(axis=0), v.max(axis=0)
        t, kind, size = R @ ((lo + hi) / 2) + t, "box", tuple(hi - lo)
    else:
        size = shape.size
    if lib is np:
        p = (c - t) @ R
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        sqrt, fabs, fmax, fmin = np.sqrt, np.abs, np.maximum, np.minimum
    else:
        p = ca.mtimes(ca.DM(R.T), c - ca.DM(t.reshape(3, 1)))
        x, y, z = p[0], p[1], p[2]
        sqrt, fabs, fmax, fmin = ca.sqrt, ca.fabs, ca.fmax, ca.fmin
    if kind == "sphere":
        return sqrt(x * x + y * y + z * z + _EPS) - float(size[0])
    if kind == "box":
        d = [fabs(x) - size[0] / 2, fabs(y) - size[1] / 2, fabs(z) - size[2] / 2]
    else:  # cylinder, capsule: radial and axial
        radius = 0.0 if kind == "capsule" else float(size[0])
        d = [sqrt(x * x + y * y + _EPS) - radius, fabs(z) - float(size[1]) / 2]
    outside = sqrt(sum(fmax(e, 0) ** 2 for e in d) + _EPS)
    inside = d[0]
    for e in d[1:]:
        inside = fmax(inside, e)
    out = outside + fmin(inside, 0)
    return out - float(size[0]) if kind == "capsule" else out


class ClearanceModel:
    """The distance items of a checker's pairs: numeric (numpy, for every item) and symbolic (CasADi, for
    the items asked for).

    Built for the checker's current world and attachments (build a new one after they change).

    Args:
        checker: the collision checker whose pairs are covered.
        kinematics: symbolic kinematics of the checker's robot, or of a model with the same joints (the
            geometry, a gripper's opening say, is the checker's).

    Attributes:
        items: what each distance measures, ``len(self)`` entries.
    """

    def __init__(self, checker: CollisionChecker, kinematics: SymbolicKinematics) -> None:
        if list(kinematics.robot.model.names) != list(checker.robot.model.names):
            raise PlanningError(
                "the kinematics and the checker must be of one kinematic chain (the same joints); got "
                f"{list(kinematics.robot.model.names)} and {list(checker.robot.model.names)}"
            )
        model = checker.collision_model()
        gm = model.geometry
        self.robot = checker.robot
        self.kinematics = kinematics
        # covering spheres of every moving geometry: joint, centre in the joint frame, radius
        counts: dict[int, tuple[int, int]] = {}  # geometry -> its spheres' index range
        joints, local, radii = [], [], []
        for i, g in enumerate(gm.geometryObjects):
            if model.kinds[i] == "world":
                continue
            shape = model.shapes[i] if model.shapes[i] is not None else describe_coal_geometry(g.geometry, g.name)
            c, r = covering_spheres(shape)
            M = g.placement
            counts[i] = (len(radii), len(radii) + len(r))
            joints += [g.parentJoint] * len(r)
            local += list(c @ np.asarray(M.rotation).T + np.asarray(M.translation))
            radii += list(r)
        self._joint = np.asarray(joints, dtype=int)
        self._local = np.asarray(local, dtype=float).reshape(-1, 3)
        self._radius = np.asarray(radii, dtype=float)
        self._obstacles: list[tuple[ShapeDescription, np.ndarray]] = []
        obstacle_of: dict[int, int] = {}
        items: list[ClearanceItem] = []
        world_a, world_b, self_a, self_b = [], [], [], []
        for (i, j), world in zip(model.pairs, model.world_pair, strict=True):
            pair = (model.owners[i], model.owners[j])
            if world:
                w, m = (i, j) if model.kinds[i] == "world" else (j, i)
                if w not in obstacle_of:
                    obstacle_of[w] = len(self._obstacles)
                    self._obstacles.append((model.shapes[w], gm.geometryObjects[w].placement.homogeneous.copy()))
                lo, hi = counts[m]
                world_a += list(range(lo, hi))
                world_b += [obstacle_of[w]] * (hi - lo)
                items += [ClearanceItem(pair=pair, world=True)] * (hi - lo)
        for (i, j), world in zip(model.pairs, model.world_pair, strict=True):
            if world:
                continue
            pair = (model.owners[i], model.owners[j])
            (li, hi_), (lj, hj) = counts[i], counts[j]
            a, b = np.meshgrid(np.arange(li, hi_), np.arange(lj, hj), indexing="ij")
            self_a += list(a.ravel())
            self_b += list(b.ravel())
            items += [ClearanceItem(pair=pair, world=False)] * a.size
        self._world = (np.asarray(world_a, dtype=int), np.asarray(world_b, dtype=int))
        self._self = (np.asarray(self_a, dtype=int), np.asarray(self_b, dtype=int))
        self.items = tuple(items)

    def __len__(self) -> int:
        return len(self.items)

    @property
    def world_items(self) -> np.ndarray:
        """Bool (len,): True where the item involves an obstacle."""
        return np.array([it.world for it in self.items], dtype=bool)

    def _centres(self, q: np.ndarray) -> np.ndarray:
        import pinocchio as pin

        model, data = self.robot.model, self.robot.data
        pin.forwardKinematics(model, data, q)
        R = np.stack([np.asarray(data.oMi[j].rotation) for j in range(model.njoints)])
        p = np.stack([np.asarray(data.oMi[j].translation) for j in range(model.njoints)])
        return np.einsum("kij,kj->ki", R[self._joint], self._local) + p[self._joint]

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Every item's distance (m) at configuration(s) ``q`` of shape (n,) or (k, n); shape (len,) or (k, len)."""
        qa = np.atleast_2d(np.asarray(q, dtype=float))
        wa, wb = self._world
        sa, sb = self._self
        out = np.empty((qa.shape[0], len(self)))
        for row, qq in enumerate(qa):
            c = self._centres(qq)
            d_world = np.empty(len(wa))
            for o, (shape, pose) in enumerate(self._obstacles):
                sel = wb == o
                d_world[sel] = _point_distance(c[wa[sel]], shape, pose, np) - self._radius[wa[sel]]
            d_self = np.linalg.norm(c[sa] - c[sb], axis=1) - self._radius[sa] - self._radius[sb]
            out[row] = np.concatenate([d_world, d_self])
        return out[0] if np.ndim(q) == 1 else out

    def function(self, index: np.ndarray) -> ca.Function:
        """A CasADi function q (n,) -> the distances (m) of the items ``index``, in that order."""
        kin = self.kinematics
        wa, wb = self._world
        sa, sb = self._self
        centres: dict[int, ca.SX] = {}

        def centre(s: int) -> ca.SX:
            if s not in centres:
                R_j, p_j = kin.joint_placement(int(self._joint[s]))
                centres[s] = p_j + ca.mtimes(R_j, ca.DM(self._local[s].reshape(3, 1)))
            return centres[s]

        exprs = []
        for k in (int(v) for v in np.asarray(index, dtype=int).ravel()):
            if not 0 <= k < len(self):
                raise PlanningError(f"clearance item {k} out of range 0..{len(self) - 1}")
            if k < len(wa):
                shape, pose = self._obstacles[int(wb[k])]
                exprs.append(_point_distance(centre(int(wa[k])), shape, pose, ca) - self._radius[wa[k]])
            else:
                a, b = int(sa[k - len(wa)]), int(sb[k - len(wa)])
                exprs.append(ca.sqrt(ca.sumsqr(centre(a) - centre(b)) + _EPS) - self._radius[a] - self._radius[b])
        out = ca.vertcat(*exprs) if exprs else ca.SX.zeros(0, 1)
        return ca.Function("clearance", [kin.q], [out], ["q"], ["d"])
