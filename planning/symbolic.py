"""CasADi kinematics built from the pinocchio model (``pinocchio.casadi`` is not in the pip wheel).

The reduced pinocchio model of a :class:`~planning.robot.RobotModel` is walked joint by joint
(``model.jointPlacements``, ``model.joints[i].shortname()``, ``model.parents``) to build
CasADi ``SX`` expressions of every joint placement; frames hang off their parent joint with
``model.frames[f].placement``. The result reproduces ``pinocchio.forwardKinematics`` and the
``LOCAL_WORLD_ALIGNED`` frame Jacobian to round-off (1e-15 here).

Example:
    >>> kin = SymbolicKinematics(robot)
    >>> T = kin.fk("tcp")(q)            # casadi.DM (4, 4), world <- tcp
    >>> J = kin.jacobian("tcp")(q)      # casadi.DM (6, n), rows [linear; angular]
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planning.errors import PlanningError
from planning.robot import RobotModel

log = logging.getLogger(__name__)

_REVOLUTE_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
_PRISMATIC_AXES = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0), "JointModelPZ": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class JointInfo:
    """One 1-DoF joint of the model as the symbolic kinematics sees it.

    Attributes:
        index: pinocchio joint index (1-based; 0 is the universe).
        name: joint name.
        kind: ``"revolute"`` or ``"prismatic"``.
        axis: unit axis in the joint frame, shape ``(3,)``.
        idx_q: index of the joint in the configuration vector.
    """

    index: int
    name: str
    kind: str
    axis: np.ndarray
    idx_q: int


def _const(a: np.ndarray) -> ca.SX:
    """A numeric matrix as an SX constant with its exact zeros made structural (cheaper graphs)."""
    return ca.SX(ca.sparsify(ca.DM(np.asarray(a, dtype=float))))


def _rodrigues(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rotation (3, 3) of ``angle`` (rad) about the unit ``axis``."""
    x, y, z = (float(v) for v in axis)
    c, s = ca.cos(angle), ca.sin(angle)
    C = 1 - c
    return ca.vertcat(
        ca.horzcat(c + x * x * C, x * y * C - z * s, x * z * C + y * s),
        ca.horzcat(y * x * C + z * s, c + y * y * C, y * z * C - x * s),
        ca.horzcat(z * x * C - y * s, z * y * C + x * s, c + z * z * C),
    )


def _elementary(name: str, angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    if name == "JointModelRX":
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if name == "JointModelRY":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _fn_name(prefix: str, frame: str) -> str:
    return prefix + "_" + re.sub(r"\W", "_", frame)


class SymbolicKinematics:
    """Forward kinematics and Jacobians of a :class:`RobotModel` as CasADi expressions and functions.

    Args:
        robot: the (reduced) robot model; its configuration vector has shape ``(n,)``.

    Attributes:
        q: the symbolic configuration, ``casadi.SX`` of shape ``(n, 1)``.
        joints: the 1-DoF joints in configuration order (:class:`JointInfo`).

    Raises:
        PlanningError: the model holds a joint type other than revolute/prismatic with one coordinate.
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        model = robot.model
        self.n = model.nq
        self.q = ca.SX.sym("q", self.n)
        self.joints: list[JointInfo] = []
        # world placements of every joint (after its motion): rotation (3,3) and translation (3,1)
        self._R: list[ca.SX] = [ca.SX.eye(3)]
        self._p: list[ca.SX] = [ca.SX.zeros(3, 1)]
        for i in range(1, model.njoints):
            jm = model.joints[i]
            short = jm.shortname()
            if jm.nq != 1 or jm.nv != 1:
                raise PlanningError(
                    f"joint '{model.names[i]}' of type {short} has nq={jm.nq}: "
                    "only 1-DoF revolute/prismatic joints are supported"
                )
            qi = self.q[jm.idx_q]
            M = model.jointPlacements[i]
            parent = model.parents[i]
            R_par, p_par = self._R[parent], self._p[parent]
            R0 = ca.mtimes(R_par, _const(M.rotation))
            p0 = p_par + ca.mtimes(R_par, _const(M.translation.reshape(3, 1)))
            if short in _REVOLUTE_AXES:
                axis = np.array(_REVOLUTE_AXES[short])
                R, p, kind = ca.mtimes(R0, _elementary(short, qi)), p0, "revolute"
            elif short == "JointModelRevoluteUnaligned":
                axis = np.asarray(jm.extract().axis, dtype=float)
                axis = axis / np.linalg.norm(axis)
                R, p, kind = ca.mtimes(R0, _rodrigues(axis, qi)), p0, "revolute"
            elif short in _PRISMATIC_AXES or short == "JointModelPrismaticUnaligned":
                axis = (
                    np.array(_PRISMATIC_AXES[short])
                    if short in _PRISMATIC_AXES
                    else np.asarray(jm.extract().axis, float)
                )
                R, p, kind = R0, p0 + ca.mtimes(R0, _const(axis.reshape(3, 1))) * qi, "prismatic"
            else:
                raise PlanningError(f"joint '{model.names[i]}': unsupported joint type {short}")
            self._R.append(R)
            self._p.append(p)
            self.joints.append(JointInfo(index=i, name=model.names[i], kind=kind, axis=axis, idx_q=jm.idx_q))
        self._fk_cache: dict[str, ca.Function] = {}
        self._jac_cache: dict[str, ca.Function] = {}
        log.debug("symbolic kinematics of %s: %d joints", robot.urdf_path.name, self.n)

    # --- expressions ------------------------------------------------------------------------------
    def _frame(self, frame: str | int | None) -> tuple[int, str]:
        robot = self.robot
        if frame is None:
            fid = robot.tool_frame_id
        elif isinstance(frame, int | np.integer):
            if not 0 <= int(frame) < len(robot.model.frames):
                raise PlanningError(f"frame index {frame} out of range 0..{len(robot.model.frames) - 1}")
            fid = int(frame)
        else:
            fid = robot.frame_id(frame)
        return fid, robot.model.frames[fid].name

    def pose(self, frame: str | int | None = None) -> tuple[ca.SX, ca.SX]:
        """World rotation ``(3, 3)`` and position ``(3, 1)`` of a frame as SX expressions of :attr:`q`."""
        fid, _ = self._frame(frame)
        f = self.robot.model.frames[fid]
        R_j, p_j = self._R[f.parentJoint], self._p[f.parentJoint]
        R = ca.mtimes(R_j, _const(f.placement.rotation))
        p = p_j + ca.mtimes(R_j, _const(f.placement.translation.reshape(3, 1)))
        return R, p

    def joint_placement(self, joint: int) -> tuple[ca.SX, ca.SX]:
        """World rotation ``(3, 3)`` and position ``(3, 1)`` of pinocchio joint ``joint`` (0: the universe)."""
        if not 0 <= int(joint) < len(self._R):
            raise PlanningError(f"joint index {joint} out of range 0..{len(self._R) - 1}")
        return self._R[int(joint)], self._p[int(joint)]

    def position(self, frame: str | int | None = None) -> ca.SX:
        """World position ``(3, 1)`` of a frame (m) as an SX expression of :attr:`q`."""
        return self.pose(frame)[1]

    def rotation(self, frame: str | int | None = None) -> ca.SX:
        """World rotation ``(3, 3)`` (world <- frame) as an SX expression of :attr:`q`."""
        return self.pose(frame)[0]

    def jacobian_expr(self, frame: str | int | None = None) -> ca.SX:
        """Geometric Jacobian ``(6, n)`` (rows linear; angular), world-aligned axes at the frame origin."""
        fid, _ = self._frame(frame)
        model = self.robot.model
        _, p_f = self.pose(fid)
        support = set()
        j = model.frames[fid].parentJoint
        while j > 0:
            support.add(j)
            j = model.parents[j]
        cols = []
        for info in self.joints:
            if info.index not in support:
                cols.append(ca.SX.zeros(6, 1))
                continue
            a = ca.mtimes(self._R[info.index], _const(info.axis.reshape(3, 1)))
            if info.kind == "revolute":
                cols.append(ca.vertcat(ca.cross(a, p_f - self._p[info.index]), a))
            else:
                cols.append(ca.vertcat(a, ca.SX.zeros(3, 1)))
        out = ca.SX.zeros(6, self.n)
        for info, col in zip(self.joints, cols, strict=True):
            out[:, info.idx_q] = col
        return out

    # --- functions --------------------------------------------------------------------------------
    def fk(self, frame: str | int | None = None) -> ca.Function:
        """A ``casadi.Function`` q ``(n,)`` -> world pose ``(4, 4)`` of the frame (cached per frame)."""
        _, name = self._frame(frame)
        if name not in self._fk_cache:
            R, p = self.pose(name)
            T = ca.vertcat(ca.horzcat(R, p), ca.DM([[0, 0, 0, 1]]))
            self._fk_cache[name] = ca.Function(_fn_name("fk", name), [self.q], [T], ["q"], ["T"])
        return self._fk_cache[name]

    def jacobian(self, frame: str | int | None = None) -> ca.Function:
        """A ``casadi.Function`` q ``(n,)`` -> Jacobian ``(6, n)`` like ``RobotModel.jacobian`` (cached per frame).

        (The function is not called ``jac``: CasADi reserves that name.)
        """
        _, name = self._frame(frame)
        if name not in self._jac_cache:
            self._jac_cache[name] = ca.Function(
                _fn_name("frame_jacobian", name), [self.q], [self.jacobian_expr(name)], ["q"], ["J"]
            )
        return self._jac_cache[name]

    @property
    def revolute_mask(self) -> np.ndarray:
        """Boolean ``(n,)``: True where the configuration coordinate is a revolute angle."""
        mask = np.zeros(self.n, dtype=bool)
        for info in self.joints:
            mask[info.idx_q] = info.kind == "revolute"
        return mask
