"""How far the two geometries of a checked pair can move towards each other when the joints turn.

For a pair (A, B) of a :class:`~planning.collision.model.CollisionModel`, ``bound @ |dq|`` (m) bounds the
largest displacement of any point of one geometry relative to the other when the configuration changes by
``dq`` (n,) (rad or m), whatever the configuration. So when the pair is ``d`` apart at ``q``, it stays free
along any motion from ``q`` whose accumulated ``|dq|`` keeps ``bound @ |dq| < d``: the distance-bound
certificate that :mod:`planning.collision.certified_path` advances along a motion.

The bound per joint: a revolute joint k turning by ``|dq_k|`` moves a point at distance ``r`` from its axis by
at most ``r |dq_k|`` (the chord is shorter than the arc); a prismatic joint moves every point below it by
``|dq_k|``. The distance ``r`` of a geometry below joint k is bounded for every configuration by the lengths
of the joint offsets between joint k and the geometry's joint plus the geometry's own reach from its joint's
origin (its vertices, or bounding sphere, in the joint frame), or, for a geometry on joint k itself, by its
exact largest distance to the axis. A pair's relative displacement is bounded by the joints between their
common ancestor and each of them (joints above the ancestor move both alike); obstacles sit on the universe.
"""

from __future__ import annotations

import weakref

import numpy as np
import pinocchio as pin

from planning.collision.certificates import geometry_points, max_line_distance, revolute_axis
from planning.collision.model import CollisionModel
from planning.errors import PlanningError
from planning.robot import RobotModel

__all__ = ["pair_motion_bounds"]

_RATES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # RobotModel -> {robot geometry index: rates}


def _prismatic_axis(model: pin.Model, j: int) -> bool:
    """Whether joint j is a 1-dof translation (any axis)."""
    jm = model.joints[j]
    return jm.nq == 1 and jm.nv == 1 and jm.shortname().startswith("JointModelP")


def _chain(model: pin.Model, joint: int) -> list[int]:
    """Joints from the first below the universe down to ``joint`` (empty for the universe)."""
    return [int(j) for j in model.supports[joint]][1:]


def _geometry_rates(robot: RobotModel, g: pin.GeometryObject) -> dict[int, float]:
    """Joint index -> bound (m per unit of that joint) of the displacement of ``g``'s points caused by that joint."""
    model = robot.model
    pts, rad = geometry_points(g)  # in the frame of g's joint
    own = g.parentJoint
    reach = float(np.max(np.linalg.norm(pts, axis=1)) + rad) if len(pts) else rad
    chain = _chain(model, own)
    out: dict[int, float] = {}
    for pos, k in enumerate(chain):
        if _prismatic_axis(model, k):
            out[k] = 1.0
            continue
        axis = revolute_axis(model, k)
        if axis is None:
            raise PlanningError(
                f"joint '{model.names[k]}' is neither revolute nor prismatic: paths cannot be certified for it"
            )
        if k == own:
            out[k] = max_line_distance(pts, rad, np.zeros(3), axis)
        else:
            offsets = sum(float(np.linalg.norm(model.jointPlacements[m].translation)) for m in chain[pos + 1 :])
            out[k] = offsets + reach
    return out


def pair_motion_bounds(robot: RobotModel, model: CollisionModel) -> np.ndarray:
    """Per checked pair, the displacement bound per configuration coordinate (see the module docstring).

    Args:
        robot: the arm (``robot.model`` is the model the pairs' joints index).
        model: the collision model whose pairs are bounded.

    Returns:
        (len(model.pairs), robot.n) non-negative bounds (m per rad, or per m for prismatic joints); a row of
        zeros for a pair whose geometries cannot move relative to each other.

    Raises:
        PlanningError: a joint that is neither revolute nor prismatic.
    """
    rm = robot.model
    geoms = model.geometry.geometryObjects
    robot_rates = _RATES.setdefault(robot, {})  # the robot's own geometries come first and never change
    n_robot = len(robot.geom_model.geometryObjects)
    rates: dict[int, dict[int, float]] = {k: v for k, v in robot_rates.items() if k < n_robot}
    bounds = np.zeros((len(model.pairs), robot.n))
    for row, (i, j) in enumerate(model.pairs):
        for g in (i, j):
            if g not in rates:
                rates[g] = _geometry_rates(robot, geoms[g])
                if g < n_robot:
                    robot_rates[g] = rates[g]
        ci, cj = set(_chain(rm, geoms[i].parentJoint)), set(_chain(rm, geoms[j].parentJoint))
        common = ci & cj
        for g, own in ((i, ci), (j, cj)):
            for k in own - common:
                bounds[row, rm.joints[k].idx_q] += rates[g][k]
    return bounds
