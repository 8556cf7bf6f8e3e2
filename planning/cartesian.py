"""Straight tool-space segments (approach, descent, lift, retreat) solved by IK at fine steps.

The tool position moves on the straight line from the current pose to the goal and the rotation
follows the geodesic (slerp) between the two orientations, both with the same path parameter
``s`` in ``[0, 1]``. Each waypoint is solved by :meth:`planning.ik.IKSolver.refine` warm-started
from the previous waypoint's solution, so the arm stays on one IK branch. The segment fails
with a status and a reason, instead of returning a bad path, when

- a waypoint does not converge (``IK_FAILED``: out of reach, or the branch runs into a limit),
- two consecutive waypoints are more than ``max_joint_step`` apart on some joint
  (``DISCONTINUITY``: a branch flip or a near-singular jump),
- the Jacobian's ``sigma_min`` drops below the margin (``SINGULAR``).

Example:
    >>> res = straight_line(robot, ik, q, T_above_block, step=0.005)
    >>> if res.ok: path = res.path      # (k, n), first row q
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import Enum

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from planning.errors import PlanningError
from planning.ik import IKSolver, IKStatus
from planning.robot import RobotModel

log = logging.getLogger(__name__)

__all__ = ["CartesianResult", "CartesianStatus", "interpolate_poses", "straight_line"]


class CartesianStatus(Enum):
    """Outcome of a Cartesian segment."""

    OK = "ok"
    IK_FAILED = "ik_failed"
    DISCONTINUITY = "discontinuity"
    SINGULAR = "singular"


@dataclass(frozen=True)
class CartesianResult:
    """A joint path that moves the tool on a straight line, or why there is none.

    Attributes:
        status: see :class:`CartesianStatus`.
        path: joint waypoints ``(k, n)`` (rad), first row ``q_start``; on failure the part solved so far.
        reason: a sentence; names the waypoint, the joint and the value on failure.
        min_sigma: smallest sigma_min over the solved waypoints.
        poses: the target tool poses ``(k, 4, 4)`` of the waypoints (world).
        max_joint_step: largest change of any joint between consecutive waypoints (rad).
        length: length of the tool line (m).
    """

    status: CartesianStatus
    path: np.ndarray
    reason: str
    min_sigma: float
    poses: np.ndarray
    max_joint_step: float
    length: float

    @property
    def ok(self) -> bool:
        """True when the status is OK."""
        return self.status is CartesianStatus.OK


def interpolate_poses(T_start: np.ndarray, T_goal: np.ndarray, step: float, rot_step: float) -> np.ndarray:
    """Poses ``(k, 4, 4)`` from ``T_start`` to ``T_goal`` (both included): position linear, rotation slerp.

    The count is chosen so that consecutive poses are at most ``step`` (m) and ``rot_step`` (rad) apart.
    """
    p0, p1 = T_start[:3, 3], T_goal[:3, 3]
    rots = Rotation.from_matrix(np.stack([T_start[:3, :3], T_goal[:3, :3]]))
    angle = float((rots[0].inv() * rots[1]).magnitude())
    k = max(1, int(np.ceil(np.linalg.norm(p1 - p0) / step - 1e-9)), int(np.ceil(angle / rot_step - 1e-9)))
    s = np.linspace(0.0, 1.0, k + 1)
    out = np.tile(np.eye(4), (k + 1, 1, 1))
    out[:, :3, 3] = p0 + s[:, None] * (p1 - p0)
    out[:, :3, :3] = Slerp([0.0, 1.0], rots)(s).as_matrix()
    out[0], out[-1] = T_start, T_goal  # exact end points
    return out


def straight_line(
    robot: RobotModel,
    ik: IKSolver,
    q_start: np.ndarray,
    T_goal: np.ndarray,
    *,
    step: float = 0.005,
    rot_step: float = 0.02,
    sigma_min_margin: float = 0.02,
    max_joint_step: float = 0.1,
) -> CartesianResult:
    """Joint path that moves the IK frame on a straight line from its pose at ``q_start`` to ``T_goal``.

    Args:
        robot: the robot model.
        ik: the IK solver (its frame is the one moved; its tolerances apply at every waypoint).
        q_start: start configuration ``(n,)`` (rad).
        T_goal: goal pose ``(4, 4)`` of the frame (world).
        step: largest tool translation between waypoints (m).
        rot_step: largest tool rotation between waypoints (rad).
        sigma_min_margin: smallest acceptable sigma_min along the line.
        max_joint_step: largest joint change between consecutive waypoints (rad); more is a branch flip.

    Returns:
        A :class:`CartesianResult`.

    Raises:
        PlanningError: bad shapes, NaN, or non-positive step sizes.
    """
    q_start = np.asarray(q_start, dtype=float)
    if q_start.shape != (robot.n,) or not np.all(np.isfinite(q_start)):
        raise PlanningError(f"q_start must be a finite ({robot.n},) array, got {q_start}")
    T_goal = np.asarray(T_goal, dtype=float)
    if T_goal.shape != (4, 4) or not np.all(np.isfinite(T_goal)):
        raise PlanningError(f"T_goal must be a finite (4, 4) pose, got {T_goal}")
    for name, v in (("step", step), ("rot_step", rot_step), ("max_joint_step", max_joint_step)):
        if not (np.isfinite(v) and v > 0):
            raise PlanningError(f"{name} must be positive, got {v}")
    T_start = robot.fk(q_start, ik.frame_id)
    poses = interpolate_poses(T_start, T_goal, step, rot_step)
    length = float(np.linalg.norm(T_goal[:3, 3] - T_start[:3, 3]))
    path = [q_start]
    min_sigma = robot.sigma_min(q_start, ik.frame_id)
    max_step = 0.0

    def result(status: CartesianStatus, reason: str) -> CartesianResult:
        return CartesianResult(status, np.array(path), reason, min_sigma, poses, max_step, length)

    if min_sigma < sigma_min_margin:
        return result(
            CartesianStatus.SINGULAR, f"start configuration has sigma_min {min_sigma:.3g} < {sigma_min_margin}"
        )
    for i in range(1, len(poses)):
        where = f"waypoint {i}/{len(poses) - 1} at {np.round(poses[i][:3, 3], 4).tolist()}"
        res = ik.refine(poses[i], path[-1])
        if res.q is None or res.status is IKStatus.UNREACHABLE:
            return result(CartesianStatus.IK_FAILED, f"IK failed at {where}: {res.reason}")
        dq = np.abs(res.q - path[-1])
        j = int(np.argmax(dq))
        if dq[j] > max_joint_step:
            return result(
                CartesianStatus.DISCONTINUITY,
                f"{robot.joint_names[j]} jumps {dq[j]:.3f} rad (> {max_joint_step}) at {where}: "
                "branch flip or singularity",
            )
        max_step = max(max_step, float(dq[j]))
        sig = robot.sigma_min(res.q, ik.frame_id)
        min_sigma = min(min_sigma, sig)
        path.append(res.q)
        if sig < sigma_min_margin:
            return result(CartesianStatus.SINGULAR, f"sigma_min {sig:.3g} < margin {sigma_min_margin} at {where}")
    return result(CartesianStatus.OK, f"{len(poses)} waypoints over {length:.3f} m, min sigma_min {min_sigma:.3g}")
