"""Robot model: URDF (+ SRDF) -> pinocchio model of a serial arm, FK, Jacobians, limits, sigma_min.

Which joints are the arm:

- ``arm_joints=[...]`` when given;
- else the SRDF group ``arm_group`` (default ``"arm"``), in any of the SRDF's forms: ``<joint>`` entries,
  ``<chain base_link tip_link>`` (the joints that move between the two links; MoveIt also counts the joint
  above the base link, fixed on the usual arm), ``<link>`` entries (the joint that moves the link) and nested
  ``<group>`` entries, all together. Fixed joints an SRDF lists are skipped (they have no value). A group that
  is missing or yields no joint is an error naming the file and its groups;
- else, with no SRDF at all, every joint of the URDF that moves.

An arm joint is revolute with limits or prismatic: one coordinate each. A continuous joint (pinocchio stores
it as the cosine and sine of its angle) is refused as an arm joint; it can be locked.

Joint order: ``q`` (shape ``(n,)``) follows the kinematic tree, the order in which pinocchio numbers the
joints (base to tip for a serial arm), which is also the order of ``robot.model``'s configuration that the
collision checker, the symbolic kinematics and the IK use directly. A group gives its joints in that order;
``arm_joints`` in another order is refused with a message naming the order to use, instead of silently
giving ``q`` in an order other than the one asked for.

Joints that are not arm joints (gripper fingers, for example) are locked with ``pinocchio.buildReducedModel``
at the values of ``locked`` (m or rad), each inside its joint's limits (a value outside is refused, not
clamped); a joint not named there stays at 0, or at its nearest limit when 0 lies outside them. Frames of
the locked links are kept, and the collision geometry is reduced the same way. ``locked`` naming a fixed
joint is refused: a fixed joint has no value to lock, so the name is most likely a mistake.

Limits: position and velocity limits come from the URDF (``velocity=`` replaces the latter); a URDF has no
acceleration or jerk limits, so those come from the ``acceleration=`` and ``jerk=`` arguments. Asking for
an acceleration limit that was not given raises ``PlanningError``; there is no default for any robot.

Home: ``robot.home`` is the configuration ``home=`` when given, else the SRDF state ``home_state``, else the
SRDF's state named "home", else the first state written for the arm group, else the first state that gives
a value to every arm joint. With none of them, asking for ``robot.home`` raises ``PlanningError``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from planning.errors import PlanningError
from planning.srdf import SrdfInfo

log = logging.getLogger(__name__)

__all__ = ["RobotModel", "SrdfInfo"]

DEFAULT_ARM_GROUP = "arm"
DEFAULT_HOME_STATE = "home"


def _body_frame(full: pin.Model, link: str, where: str) -> pin.Frame:
    """The frame of a URDF link; raises ``PlanningError`` (``where`` says which entry named it)."""
    if not full.existFrame(link, pin.FrameType.BODY):
        links = [f.name for f in full.frames if f.type == pin.FrameType.BODY]
        raise PlanningError(f"{where}: unknown link '{link}'; the URDF's links are {links}")
    return full.frames[full.getFrameId(link, pin.FrameType.BODY)]


def _chain_joints(full: pin.Model, base: str, tip: str, where: str) -> list[int]:
    """Ids of the joints that move between link ``base`` and link ``tip`` (below it), base to tip."""
    stop = _body_frame(full, base, where).parentJoint
    joint = _body_frame(full, tip, where).parentJoint
    chain = []
    while joint != stop:
        if joint == 0:
            raise PlanningError(f"{where}: the chain's tip link '{tip}' does not lie below its base link '{base}'")
        chain.append(joint)
        joint = full.parents[joint]
    return chain[::-1]


def _link_joint(full: pin.Model, link: str, where: str) -> list[int]:
    """The id of the joint that moves ``link`` (none when the link hangs on a fixed joint)."""
    previous = full.frames[_body_frame(full, link, where).parentFrame]
    return [previous.parentJoint] if previous.type == pin.FrameType.JOINT else []


def _group_joints(full: pin.Model, srdf: SrdfInfo, name: str, visiting: tuple[str, ...] = ()) -> set[int]:
    """Ids of the moving joints of SRDF group ``name``, its nested groups included."""
    if name in visiting:
        raise PlanningError(f"{srdf.path}: groups nest in a cycle: {' -> '.join([*visiting, name])}")
    if name not in srdf.groups:
        where = f"group '{visiting[-1]}'" if visiting else "arm_group"
        raise PlanningError(
            f"{srdf.path}: {where} names group '{name}', which the file lacks; its groups are {sorted(srdf.groups)}"
        )
    group = srdf.groups[name]
    where = f"{srdf.path}: group '{name}'"
    ids: set[int] = set()
    for joint in group.joints:
        if full.existJointName(joint):
            ids.add(full.getJointId(joint))
        elif not full.existFrame(joint, pin.FrameType.FIXED_JOINT):
            raise PlanningError(
                f"{where}: unknown joint '{joint}'; the URDF's moving joints are {list(full.names)[1:]}"
            )
    for base, tip in group.chains:
        ids.update(_chain_joints(full, base, tip, where))
    for link in group.links:
        ids.update(_link_joint(full, link, where))
    for sub in group.subgroups:
        ids |= _group_joints(full, srdf, sub, (*visiting, name))
    return ids


def _per_joint(name: str, value: float | Sequence[float], joints: Sequence[str], unit: str) -> np.ndarray:
    """A limit given as a scalar or one value per joint, as an array (n,) of positive finite values."""
    x = np.asarray(value, dtype=float)
    if x.ndim > 1 or (x.ndim == 1 and x.shape[0] != len(joints)):
        raise PlanningError(
            f"{name} limits must be a scalar or shape ({len(joints)},) for {list(joints)}, got shape {x.shape}"
        )
    x = np.broadcast_to(x, (len(joints),)).copy()
    if not (np.all(np.isfinite(x)) and np.all(x > 0)):
        raise PlanningError(f"{name} limits ({unit}) must be positive and finite, got {x}")
    return x


class RobotModel:
    """A serial arm loaded from URDF (+ optional SRDF), reduced to its arm joints (see the module's notes).

    Args:
        urdf: path to the URDF file.
        srdf: optional SRDF path (the arm group, named states, disabled collision pairs).
        arm_joints: names of the arm joints, in the order of the kinematic tree (another order is refused).
        arm_group: SRDF group of the arm joints when ``arm_joints`` is not given; default "arm". Needs ``srdf``.
        tool_frame: frame used by ``fk``/``jacobian`` when none is named; default the model's last frame.
        locked: values (m or rad) for the locked non-arm joints, each within its joint's limits.
        home_state: the SRDF state that is ``home``; default "home", else the arm group's first state.
        home: the home configuration (shape ``(n,)``, rad or m) instead of an SRDF state.
        package_dirs: folders that hold the ``package://`` roots of mesh paths.
        velocity: per-joint velocity limits (rad/s or m/s), scalar or shape ``(n,)``; default the URDF's.
        acceleration: per-joint acceleration limits (rad/s^2 or m/s^2), scalar or shape ``(n,)``.
        jerk: per-joint jerk limits (rad/s^3 or m/s^3), scalar or shape ``(n,)``.
        load_geometry: also build the collision geometry model (needs the meshes).

    Raises:
        PlanningError: a file is missing or unreadable, the arm's joints cannot be found or ordered as asked,
            a locked value or a home state is outside its limits, a limit is not positive.
    """

    def __init__(
        self,
        urdf: str | Path,
        srdf: str | Path | None = None,
        *,
        arm_joints: Sequence[str] | None = None,
        arm_group: str | None = None,
        tool_frame: str | None = None,
        locked: Mapping[str, float] | None = None,
        home_state: str | None = None,
        home: Sequence[float] | None = None,
        package_dirs: Sequence[str | Path] | None = None,
        velocity: float | Sequence[float] | None = None,
        acceleration: float | Sequence[float] | None = None,
        jerk: float | Sequence[float] | None = None,
        load_geometry: bool = True,
    ) -> None:
        self.urdf_path = Path(urdf)
        if not self.urdf_path.is_file():
            raise PlanningError(f"URDF file not found: {self.urdf_path}")
        self.srdf_path = Path(srdf) if srdf is not None else None
        self.srdf = SrdfInfo.read(self.srdf_path) if self.srdf_path is not None else SrdfInfo()
        try:
            full = pin.buildModelFromUrdf(str(self.urdf_path))
        except (RuntimeError, ValueError) as exc:
            raise PlanningError(f"{self.urdf_path}: pinocchio could not load it ({exc})") from exc
        dirs = [str(p) for p in (package_dirs or [self.urdf_path.parent])]
        full_geom = None
        if load_geometry:
            try:
                full_geom = pin.buildGeomFromUrdf(
                    full, str(self.urdf_path), pin.GeometryType.COLLISION, package_dirs=dirs
                )
            except (RuntimeError, ValueError) as exc:
                raise PlanningError(f"{self.urdf_path}: collision geometry could not be loaded ({exc})") from exc

        arm_ids = self._arm_joint_ids(full, arm_joints, arm_group)
        self.joint_names: list[str] = [full.names[j] for j in arm_ids]
        self.arm_group: str | None = None
        if arm_joints is None and self.srdf_path is not None:
            self.arm_group = arm_group or DEFAULT_ARM_GROUP
        q_ref, lock_ids = self._locked_configuration(full, set(arm_ids), dict(locked or {}))
        self.locked_values = {
            full.names[j]: self._joint_value(full, j, q_ref) for j in lock_ids if full.joints[j].nv == 1
        }
        if full_geom is not None:
            self.model, geoms = pin.buildReducedModel(full, [full_geom], lock_ids, q_ref)
            self.geom_model = geoms[0]
        else:
            self.model = pin.buildReducedModel(full, lock_ids, q_ref)
            self.geom_model = None
        self.data = self.model.createData()
        self.n = self.model.nq
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()

        self._velocity = self.model.velocityLimit.copy()
        if velocity is not None:
            self._velocity = _per_joint("velocity", velocity, self.joint_names, "rad/s or m/s")
        self._no_velocity = [
            j for j, v in zip(self.joint_names, self._velocity, strict=True) if not (np.isfinite(v) and v > 0)
        ]
        self._acceleration: np.ndarray | None = None
        if acceleration is not None:
            self._acceleration = _per_joint("acceleration", acceleration, self.joint_names, "rad/s^2 or m/s^2")
        self.jerk: np.ndarray | None = None
        """Per-joint jerk limits (n,), rad/s^3 or m/s^3; None when not given (a URDF has none)."""
        if jerk is not None:
            self.jerk = _per_joint("jerk", jerk, self.joint_names, "rad/s^3 or m/s^3")

        if tool_frame is None:
            tool_frame = self.model.frames[len(self.model.frames) - 1].name
        self.tool_frame = tool_frame
        self.tool_frame_id = self.frame_id(tool_frame)
        self.home_state, self._home = self._choose_home(home_state, home)
        log.debug("loaded %s: %d arm joints, tool frame %s", self.urdf_path.name, self.n, tool_frame)

    # --- construction ---------------------------------------------------------------------------
    def _arm_joint_ids(self, full: pin.Model, arm_joints: Sequence[str] | None, arm_group: str | None) -> list[int]:
        """Ids (in the full model) of the arm joints, in the kinematic tree's order."""
        moving = list(full.names)[1:]
        if arm_joints is not None:
            if arm_group is not None:
                raise PlanningError(f"give arm_joints or arm_group, not both (arm_group '{arm_group}')")
            ids = []
            for name in arm_joints:
                if full.existFrame(name, pin.FrameType.FIXED_JOINT):
                    raise PlanningError(
                        f"arm joint '{name}' is fixed in {self.urdf_path.name}; its moving joints are {moving}"
                    )
                if not full.existJointName(name):
                    raise PlanningError(f"unknown arm joint '{name}'; {self.urdf_path.name} has {moving}")
                ids.append(full.getJointId(name))
            if len(set(ids)) != len(ids):
                raise PlanningError(f"arm_joints names a joint twice: {list(arm_joints)}")
            if ids != sorted(ids):
                tree_order = [full.names[j] for j in sorted(ids)]
                raise PlanningError(
                    f"arm_joints {list(arm_joints)} are not in the order of the kinematic tree of "
                    f"{self.urdf_path.name}; the configuration follows that order: give {tree_order}"
                )
        elif self.srdf_path is not None:
            group = arm_group or DEFAULT_ARM_GROUP
            if group not in self.srdf.groups:
                raise PlanningError(
                    f"{self.srdf_path}: no group '{group}' for the arm; its groups are {sorted(self.srdf.groups)} "
                    f"(choose one with arm_group=, or name the joints with arm_joints=)"
                )
            ids = sorted(_group_joints(full, self.srdf, group))
            if not ids:
                raise PlanningError(
                    f"{self.srdf_path}: group '{group}' has no joint that moves in "
                    f"{self.urdf_path.name}; its groups are {sorted(self.srdf.groups)}"
                )
        else:
            if arm_group is not None:
                raise PlanningError(f"arm_group '{arm_group}' needs an SRDF (none given)")
            ids = list(range(1, full.njoints))
        for j in ids:
            joint = full.joints[j]
            if joint.nq != 1 or joint.nv != 1:
                raise PlanningError(
                    f"arm joint '{full.names[j]}' ({joint.shortname()}) has {joint.nq} coordinates; an arm joint "
                    f"must be revolute with limits or prismatic (a continuous joint needs limits in the URDF)"
                )
        return ids

    def _locked_configuration(
        self, full: pin.Model, arm: set[int], locked: dict[str, float]
    ) -> tuple[np.ndarray, list[int]]:
        """The full model's configuration (nq,) with the non-arm joints at their locked values, and their ids."""
        for name in locked:
            if full.existFrame(name, pin.FrameType.FIXED_JOINT):
                raise PlanningError(f"locked joint '{name}' is fixed in {self.urdf_path.name}: it has no value to lock")
            if not full.existJointName(name):
                raise PlanningError(f"locked joint '{name}' is not a joint of {self.urdf_path.name}")
            if full.getJointId(name) in arm:
                raise PlanningError(f"locked joint '{name}' is an arm joint; the arm joints are {self.joint_names}")
        q_ref = pin.neutral(full)
        lock_ids = [j for j in range(1, full.njoints) if j not in arm]
        for j in lock_ids:
            joint, name = full.joints[j], full.names[j]
            i = joint.idx_q
            if joint.nq == 1:
                lo, hi = float(full.lowerPositionLimit[i]), float(full.upperPositionLimit[i])
                if name not in locked:
                    q_ref[i] = float(np.clip(0.0, lo, hi))
                    continue
                value = float(locked[name])
                if not lo <= value <= hi:
                    raise PlanningError(f"locked joint '{name}': value {value} is outside its limits [{lo}, {hi}]")
                q_ref[i] = value
            elif name in locked:
                value = float(locked[name])
                if joint.nq != 2 or joint.nv != 1 or not np.isfinite(value):
                    raise PlanningError(f"locked joint '{name}' ({joint.shortname()}) takes no value {value}")
                q_ref[i : i + 2] = np.cos(value), np.sin(value)  # a continuous joint: (cos, sin) of its angle
        return q_ref, lock_ids

    @staticmethod
    def _joint_value(full: pin.Model, joint_id: int, q: np.ndarray) -> float:
        """The value (m or rad) of a one-degree-of-freedom joint in the full configuration ``q`` (nq,)."""
        i = full.joints[joint_id].idx_q
        if full.joints[joint_id].nq == 2:
            return float(np.arctan2(q[i + 1], q[i]))
        return float(q[i])

    def _choose_home(
        self, home_state: str | None, home: Sequence[float] | None
    ) -> tuple[str | None, np.ndarray | None]:
        """The name of the SRDF state that is home (None when given as ``home`` or when there is none) and it."""
        if home is not None:
            if home_state is not None:
                raise PlanningError(f"give home or home_state, not both (home_state '{home_state}')")
            q = self._q(home)
            if not self.within_limits(q):
                raise PlanningError(f"home {q.tolist()} is outside the joint limits")
            return None, q.copy()
        if home_state is not None:
            return home_state, self.named_state(home_state)
        covering = [name for name, values in self.srdf.states.items() if all(j in values for j in self.joint_names)]
        of_arm = [name for name in covering if self.srdf.state_groups[name] == self.arm_group]
        if DEFAULT_HOME_STATE in covering:
            choice = DEFAULT_HOME_STATE
        elif covering:
            choice = (of_arm or covering)[0]
        else:
            return None, None
        return choice, self.named_state(choice)

    # --- named states -----------------------------------------------------------------------------
    def named_state(self, name: str) -> np.ndarray:
        """The arm's configuration (n,) of the SRDF state ``name`` (its values of other joints are ignored).

        Raises:
            PlanningError: the SRDF has no such state, or it lacks an arm joint, or a value is outside its limits.
        """
        if name not in self.srdf.states:
            raise PlanningError(f"{self.srdf_path}: no state '{name}'; its states are {list(self.srdf.states)}")
        values = self.srdf.states[name]
        missing = [j for j in self.joint_names if j not in values]
        if missing:
            raise PlanningError(f"{self.srdf_path}: state '{name}' gives no value for the arm joint(s) {missing}")
        q = np.empty(self.n)
        for k, joint in enumerate(self.joint_names):
            if len(values[joint]) != 1:
                raise PlanningError(
                    f"{self.srdf_path}: state '{name}': joint '{joint}' needs one value, got {values[joint]}"
                )
            q[k] = values[joint][0]
            if not self.lower[k] <= q[k] <= self.upper[k]:
                raise PlanningError(
                    f"{self.srdf_path}: state '{name}': {joint} = {q[k]} is outside its limits "
                    f"[{self.lower[k]}, {self.upper[k]}]"
                )
        return q

    @property
    def home(self) -> np.ndarray:
        """The home configuration (n,), a copy (see the module's notes for where it comes from).

        Raises:
            PlanningError: there is none.
        """
        if self._home is None:
            where = f"{self.srdf_path} names no state that gives every arm joint (states: {list(self.srdf.states)})"
            if self.srdf_path is None:
                where = "no SRDF was given"
            raise PlanningError(
                f"{self.urdf_path.name} has no home configuration: {where}; pass home_state= or home= to RobotModel"
            )
        return self._home.copy()

    # --- frames -------------------------------------------------------------------------------
    def frame_id(self, name: str) -> int:
        """Index of a frame by name; raises ``PlanningError`` naming the known frames."""
        if not self.model.existFrame(name):
            known = [f.name for f in self.model.frames]
            raise PlanningError(f"unknown frame '{name}'; known frames: {known}")
        return self.model.getFrameId(name)

    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise PlanningError(f"configuration must have shape ({self.n},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise PlanningError(f"configuration contains NaN/inf: {q}")
        return q

    def fk(self, q, frame: str | int | None = None) -> np.ndarray:
        """World pose of a frame as a 4x4 homogeneous matrix (metres)."""
        q = self._q(q)
        fid = self.tool_frame_id if frame is None else (frame if isinstance(frame, int) else self.frame_id(frame))
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous.copy()

    def jacobian(self, q, frame: str | int | None = None) -> np.ndarray:
        """Geometric Jacobian (6, n), rows [linear; angular], in the world-aligned frame at the frame origin."""
        q = self._q(q)
        fid = self.tool_frame_id if frame is None else (frame if isinstance(frame, int) else self.frame_id(frame))
        return pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED).copy()

    def sigma_min(self, q, frame: str | int | None = None) -> float:
        """Smallest singular value of the Jacobian: the distance-to-singularity measure."""
        return float(np.linalg.svd(self.jacobian(q, frame), compute_uv=False)[-1])

    # --- limits -----------------------------------------------------------------------------------
    @property
    def velocity(self) -> np.ndarray:
        """Per-joint velocity limits (n,), rad/s or m/s.

        Raises:
            PlanningError: the URDF gives a joint no positive velocity limit and none was given.
        """
        if self._no_velocity:
            raise PlanningError(
                f"{self.urdf_path.name} gives no positive velocity limit for {self._no_velocity}; pass velocity= "
                f"to RobotModel"
            )
        return self._velocity

    @property
    def acceleration(self) -> np.ndarray:
        """Per-joint acceleration limits (n,), rad/s^2 or m/s^2, as given to the constructor.

        Raises:
            PlanningError: none were given (a URDF has no acceleration limits).
        """
        if self._acceleration is None:
            raise PlanningError(
                f"{self.urdf_path.name}: no acceleration limits (a URDF has none); pass acceleration= "
                f"(scalar or shape ({self.n},)) to RobotModel"
            )
        return self._acceleration

    def within_limits(self, q, tol: float = 1e-9) -> bool:
        q = self._q(q)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform sample inside the joint limits."""
        return rng.uniform(self.lower, self.upper)
