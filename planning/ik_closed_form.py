"""Closed-form inverse kinematics of six-joint arms with a UR-type geometry.

The class covered is recognised from the kinematic model itself (joint names play no part): a serial
chain of six revolute joints whose axes 2, 3 and 4 are parallel and whose axes 5 and 6 intersect, with
axis 1 not parallel to axis 2 and axis 5 not parallel to axis 2. The Universal Robots arms (UR3, UR5,
UR10 and their e-series) are of this type, whatever their URDF's frames, zero angles or axis signs.

The solution works on the product-of-exponentials form of the model, read from pinocchio at ``q = 0``:
``T(q) = g1(q1) ... g6(q6) M``, where ``g_i`` rotates about the world line of joint ``i`` (direction
``w_i`` through the point ``p_i``) and ``M`` is the frame's pose at ``q = 0``. With ``G = T_target M^-1``:

1. ``q1``: rotations about lines parallel to ``u = w2`` keep a point's coordinate along ``u``. The point
   ``c`` where axes 5 and 6 meet is moved by joints 1 to 4 only, so ``(R1(q1) u) . (G c - p1)`` must equal
   ``u . (c - p1)``: two angles (shoulder left and right).
2. ``q5``: the tool's axis 6 ends at ``R_G w6``; its component along ``R1 u`` depends on ``q5`` alone:
   two angles (wrist up and down).
3. ``q6``: ``R6(q6)`` turns ``R_G^T R1 u`` onto ``R5(q5)^T u`` (free at the wrist singularity, where 0 is taken).
4. ``q2 + q3 + q4``: the angle of the rotation ``R1^T R_G R6^T R5^T`` about ``u``.
5. ``q2``, ``q3``: joint 2 and 3 form a planar two-link arm that must bring the point ``p4`` of axis 4
   to ``g1^-1 G g6^-1 g5^-1 p4``: two angles of ``q3`` (elbow up and down), then ``q2``; ``q4`` is the rest.

Each step is one scalar equation ``a . R(k, theta) b = d``, so up to 2 x 2 x 2 = 8 solutions come out,
each exact to round-off on an arm whose axes meet the conditions exactly. They are meant as seeds of
the numerical solver (:class:`planning.ik.IKSolver`), which checks and polishes them.

Example:
    >>> closed = ClosedFormIK.detect(robot, "tcp")    # None for an arm of another type
    >>> Q = closed.solutions(T_target)                # (k, 6) rad, k <= 8, wrapped to (-pi, pi]
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from planning.robot import RobotModel

log = logging.getLogger(__name__)

__all__ = ["ClosedFormIK", "UrTypeAxes", "ur_type_mismatch"]

AXIS_TOLERANCE = 1e-6  # rad (parallel axes) and m (intersecting axes): how exactly the geometry must hold
_CLAMP = 1e-9  # a cosine up to this far beyond +-1 is taken as +-1 (a double root at a singularity)
_DEGENERATE = 1e-12  # below this amplitude an angle does not change the equation (it is free)


@dataclass(frozen=True)
class UrTypeAxes:
    """The zero-configuration joint axes of a UR-type arm, in world coordinates.

    Attributes:
        directions: unit axis directions ``w_i``, shape ``(6, 3)``.
        points: one point on each axis ``p_i`` (m), shape ``(6, 3)``.
        wrist_point: where axes 5 and 6 meet at ``q = 0`` (m), shape ``(3,)``.
        home_pose: the frame's world pose ``M`` at ``q = 0``, shape ``(4, 4)``.
        signs: ``+1`` or ``-1`` per joint: whether axis ``i`` points along axis 2 (joints 3 and 4; 1 elsewhere),
            shape ``(6,)``.
    """

    directions: np.ndarray
    points: np.ndarray
    wrist_point: np.ndarray
    home_pose: np.ndarray
    signs: np.ndarray


def _skew(k: np.ndarray) -> np.ndarray:
    """Cross-product matrix (3, 3) of the vector ``k`` (3,)."""
    return np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])


def _rotation(k: np.ndarray, theta: ca.SX) -> ca.SX:
    """Rotation matrix (3, 3) of ``theta`` (rad) about the constant unit axis ``k`` (3,) (Rodrigues)."""
    K = _skew(k)
    return ca.DM.eye(3) + ca.sin(theta) * ca.DM(K) + (1.0 - ca.cos(theta)) * ca.DM(K @ K)


def _screw(k: np.ndarray, p: np.ndarray, theta: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Rotation (3, 3) and translation (3, 1) of the rotation by ``theta`` (rad) about the line ``p`` + s ``k``."""
    R = _rotation(k, theta)
    return R, ca.DM(p) - ca.mtimes(R, ca.DM(p))


def _angles_for_projection(a: ca.SX, k: np.ndarray, b: ca.SX, d: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The two ``theta`` (rad) with ``a . R(k, theta) b = d``, and whether they exist.

    Args:
        a: vector (3, 1).
        k: constant unit rotation axis (3,).
        b: vector (3, 1) that is rotated.
        d: the required projection (scalar).

    Returns:
        ``(theta_plus, theta_minus, exists)``; the two angles are equal at a double root (a singularity);
        ``exists`` is 0 when the projection cannot reach ``d`` or when the angle does not change it (a
        degenerate pose, left to the numerical solver).
    """
    kd = ca.DM(k)
    ak, kb = ca.dot(a, kd), ca.dot(kd, b)
    A = ca.dot(a, b) - ak * kb
    B = ca.dot(a, ca.cross(kd, b))
    r = ca.sqrt(A * A + B * B)
    c = (d - ak * kb) / ca.fmax(r, _DEGENERATE)
    exists = ca.logic_and(r >= _DEGENERATE, ca.fabs(c) <= 1.0 + _CLAMP)
    phi = ca.atan2(B, A)
    delta = ca.acos(ca.fmin(ca.fmax(c, -1.0), 1.0))
    return phi + delta, phi - delta, exists


def _angle_onto(x: ca.SX, y: ca.SX, k: np.ndarray) -> ca.SX:
    """The angle (rad) of the rotation about the constant unit ``k`` (3,) that turns ``x`` (3, 1) towards ``y`` (3, 1).

    Only the components perpendicular to ``k`` count; when either is zero the angle is free and 0 is taken.
    """
    kd = ca.DM(k)
    xp, yp = x - ca.dot(x, kd) * kd, y - ca.dot(y, kd) * kd
    free = ca.logic_or(ca.norm_2(xp) < _DEGENERATE, ca.norm_2(yp) < _DEGENERATE)
    return ca.if_else(free, 0.0, ca.atan2(ca.dot(kd, ca.cross(xp, yp)), ca.dot(xp, yp)))


def _closest_points(p1: np.ndarray, w1: np.ndarray, p2: np.ndarray, w2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closest points (3,) of two non-parallel lines ``p1 + s w1`` and ``p2 + t w2`` (unit directions)."""
    c = float(w1 @ w2)
    r = p2 - p1
    den = 1.0 - c * c
    s = (float(r @ w1) - c * float(r @ w2)) / den
    t = (c * float(r @ w1) - float(r @ w2)) / den
    return p1 + s * w1, p2 + t * w2


def _zero_configuration_axes(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """World axis directions ``(n, 3)`` and axis points ``(n, 3)`` (m) of the revolute joints at ``q = 0``.

    The directions are the angular rows of pinocchio's world-frame joint Jacobian, the points the joint origins.
    """
    model = robot.model
    data = model.createData()
    J = pin.computeJointJacobians(model, data, np.zeros(model.nq))  # runs the forward kinematics too
    directions = J[3:6, :].T / np.linalg.norm(J[3:6, :], axis=0)[:, None]
    points = np.array([data.oMi[i].translation for i in range(1, model.njoints)])
    return directions, points


def ur_type_mismatch(robot: RobotModel, frame: str) -> str:
    """Why the closed form does not apply to ``frame`` of ``robot``, or ``""`` when it does.

    Args:
        robot: the robot model.
        frame: the frame to place (usually the tool frame).

    Returns:
        A sentence naming the first condition that fails, or an empty string.
    """
    model = robot.model
    if model.njoints - 1 != 6 or model.nq != 6:
        return f"the arm has {model.nq} coordinates in {model.njoints - 1} joints, not 6 revolute joints"
    revolute = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
    for i in range(1, 7):
        if model.joints[i].shortname() not in revolute:
            return f"joint '{model.names[i]}' is a {model.joints[i].shortname()}, not revolute"
        if model.parents[i] != i - 1:
            return f"joint '{model.names[i]}' does not follow joint {i - 1} in a serial chain"
    if model.frames[robot.frame_id(frame)].parentJoint != 6:
        return f"frame '{frame}' is not carried by the last joint '{model.names[6]}'"
    w, p = _zero_configuration_axes(robot)
    for i in (2, 3):
        if np.linalg.norm(np.cross(w[1], w[i])) > AXIS_TOLERANCE:
            return f"axis {i + 1} ('{model.names[i + 1]}') is not parallel to axis 2 ('{model.names[2]}')"
    for i in (0, 4):
        if np.linalg.norm(np.cross(w[1], w[i])) < 1e-3:
            return f"axis {i + 1} ('{model.names[i + 1]}') is parallel to axis 2: the closed form needs it oblique"
    if np.linalg.norm(np.cross(w[4], w[5])) < 1e-3:
        return "axes 5 and 6 are parallel, they do not meet in a point"
    a, b = _closest_points(p[4], w[4], p[5], w[5])
    if np.linalg.norm(a - b) > AXIS_TOLERANCE:
        return f"axes 5 and 6 miss each other by {np.linalg.norm(a - b):.3g} m"
    return ""


class ClosedFormIK:
    """All closed-form IK solutions of a UR-type arm (see the module docstring).

    Build it with :meth:`detect`, which checks the geometry; the constructor takes axes already checked
    and builds the solution as one CasADi function of the target pose (all eight branches in one call).

    Args:
        axes: the arm's zero-configuration axes.
    """

    def __init__(self, axes: UrTypeAxes) -> None:
        self.axes = axes
        self._function = self._build()

    @classmethod
    def detect(cls, robot: RobotModel, frame: str | None = None) -> ClosedFormIK | None:
        """The closed form of ``frame`` of ``robot``, or None when the arm is not of the UR type.

        Args:
            robot: the robot model.
            frame: the frame to place; default the robot's tool frame.
        """
        frame = robot.tool_frame if frame is None else frame
        mismatch = ur_type_mismatch(robot, frame)
        if mismatch:
            log.debug("no closed-form IK for %s: %s", robot.urdf_path.name, mismatch)
            return None
        w, p = _zero_configuration_axes(robot)
        a, b = _closest_points(p[4], w[4], p[5], w[5])
        signs = np.ones(6)
        signs[2:4] = np.sign(w[2:4] @ w[1])
        axes = UrTypeAxes(
            directions=w,
            points=p,
            wrist_point=0.5 * (a + b),
            home_pose=robot.fk(np.zeros(6), frame),
            signs=signs,
        )
        log.debug("closed-form IK for %s, frame %s", robot.urdf_path.name, frame)
        return cls(axes)

    def _build(self) -> ca.Function:
        """``T (4, 4) -> (7, 8)``: every branch in a column (rows 0-5), and whether it exists (row 6: 1 or 0)."""
        w, p, signs = self.axes.directions, self.axes.points, self.axes.signs
        u = ca.DM(w[1])
        T = ca.SX.sym("T", 4, 4)
        G = ca.mtimes(T, ca.DM(np.linalg.inv(self.axes.home_pose)))
        RG, pG = G[:3, :3], G[:3, 3]
        c = self.axes.wrist_point
        wrist = ca.mtimes(RG, ca.DM(c)) + pG
        e = ca.DM(np.cross(w[1], w[0]))  # a vector perpendicular to u (axis 1 is oblique to it)
        perp = ca.DM(np.eye(3) - np.outer(w[1], w[1]))
        r = ca.mtimes(perp, ca.DM(p[3] - p[2]))
        s = ca.mtimes(perp, ca.DM(p[2] - p[1]))
        columns, flags = [], []
        q1s = _angles_for_projection(wrist - ca.DM(p[0]), w[0], u, float(w[1] @ (c - p[0])))
        for q1 in q1s[:2]:
            R1, t1 = _screw(w[0], p[0], q1)
            u1 = ca.mtimes(R1, u)
            q5s = _angles_for_projection(u, w[4], ca.DM(w[5]), ca.dot(u1, ca.mtimes(RG, ca.DM(w[5]))))
            for q5 in q5s[:2]:
                R5, t5 = _screw(w[4], p[4], q5)
                q6 = _angle_onto(ca.mtimes(RG.T, u1), ca.mtimes(R5.T, u), w[5])
                R6, t6 = _screw(w[5], p[5], q6)
                R234 = ca.mtimes([R1.T, RG, R6.T, R5.T])
                q234 = _angle_onto(e, ca.mtimes(R234, e), w[1])
                # joints 2 and 3 bring the point p4 of axis 4 to y = g1^-1 G g6^-1 g5^-1 p4; in the plane
                # perpendicular to u, relative to p2: R(u, q2) (R(u, a3) r + s) = yp
                x5 = ca.mtimes(R5.T, ca.DM(p[3]) - t5)
                x6 = ca.mtimes(R6.T, x5 - t6)
                y = ca.mtimes(R1.T, ca.mtimes(RG, x6) + pG - t1)
                yp = ca.mtimes(perp, y - ca.DM(p[1]))
                half = 0.5 * (ca.dot(yp, yp) - ca.dot(r, r) - ca.dot(s, s))
                a3s = _angles_for_projection(s, w[1], r, half)
                for a3 in a3s[:2]:
                    v = ca.mtimes(_rotation(w[1], a3), r) + s
                    q2 = _angle_onto(v, yp, w[1])
                    q4 = signs[3] * (q234 - q2 - a3)
                    columns.append(ca.vertcat(q1, q2, signs[2] * a3, q4, q5, q6))
                    flags.append(ca.logic_and(ca.logic_and(q1s[2], q5s[2]), a3s[2]))
        branches = ca.vertcat(ca.horzcat(*columns), ca.horzcat(*flags))
        return ca.Function("ur_type_ik", [T], [branches], ["T"], ["branches"])

    def solutions(self, T_target: np.ndarray) -> np.ndarray:
        """The joint configurations that place the frame at ``T_target``, without regard to the joint limits.

        Args:
            T_target: world pose (4, 4) of the frame.

        Returns:
            Configurations ``(k, 6)`` (rad, each joint wrapped to (-pi, pi]), ``0 <= k <= 8``; none when the
            pose is out of reach or degenerate (the wrist point on axis 1). A double root (at a singularity)
            comes twice.
        """
        branches = self._function(np.asarray(T_target, dtype=float)).full()
        Q = branches[:6, branches[6] > 0.5].T
        return np.pi - (np.pi - Q) % (2.0 * np.pi)
