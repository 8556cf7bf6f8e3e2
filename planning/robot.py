"""Robot model: URDF (+ SRDF) -> pinocchio model of the arm, FK, Jacobians, limits, sigma_min.

Joints that are not arm joints (gripper fingers, for example) are locked at a
reference value with ``pinocchio.buildReducedModel``, so the model's
configuration is exactly the arm's joint vector (shape ``(n,)``). Frames of the
locked links are kept, and the collision geometry is reduced the same way.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from planning.errors import PlanningError

log = logging.getLogger(__name__)

DEFAULT_ACCELERATION = 5.0  # rad/s^2: the ROS placeholder for UR arms (the maker publishes none)


@dataclass(frozen=True)
class SrdfInfo:
    """What megapick reads from an SRDF: the arm group, named states and disabled pairs."""

    groups: dict[str, list[str]] = field(default_factory=dict)
    states: dict[str, dict[str, float]] = field(default_factory=dict)
    disabled_pairs: list[tuple[str, str]] = field(default_factory=list)

    @classmethod
    def read(cls, path: str | Path) -> SrdfInfo:
        path = Path(path)
        if not path.is_file():
            raise PlanningError(f"SRDF file not found: {path}")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise PlanningError(f"{path}: not valid XML ({exc})") from exc
        groups: dict[str, list[str]] = {}
        for g in root.findall("group"):
            groups[g.get("name", "")] = [j.get("name", "") for j in g.findall("joint")]
        states: dict[str, dict[str, float]] = {}
        for s in root.findall("group_state"):
            states[s.get("name", "")] = {j.get("name", ""): float(j.get("value", "0")) for j in s.findall("joint")}
        pairs = [(d.get("link1", ""), d.get("link2", "")) for d in root.findall("disable_collisions")]
        return cls(groups=groups, states=states, disabled_pairs=pairs)


class RobotModel:
    """A serial arm loaded from URDF (+ optional SRDF), reduced to its arm joints.

    Args:
        urdf: path to the URDF file.
        srdf: optional SRDF path (disabled collision pairs, the ``arm`` group, named states).
        arm_joints: names of the joints to keep; default: the SRDF group ``arm_group``, else
            every revolute/prismatic joint of the URDF.
        arm_group: SRDF group to take the arm joints from when ``arm_joints`` is not given.
        tool_frame: frame used by ``fk``/``jacobian`` when none is named.
        locked: values (m or rad) for the locked non-arm joints; default 0 (clamped into limits).
        package_dirs: folders that hold the ``package://`` roots of mesh paths.
        acceleration: per-joint acceleration limits (rad/s^2), scalar or shape ``(n,)``.
        load_geometry: also build the collision geometry model (needs the meshes).
    """

    def __init__(
        self,
        urdf: str | Path,
        srdf: str | Path | None = None,
        *,
        arm_joints: Sequence[str] | None = None,
        arm_group: str = "arm",
        tool_frame: str | None = None,
        locked: Mapping[str, float] | None = None,
        package_dirs: Sequence[str | Path] | None = None,
        acceleration: float | Sequence[float] = DEFAULT_ACCELERATION,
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

        movable = [full.names[i] for i in range(1, full.njoints) if full.joints[i].nq == 1]
        if arm_joints is None:
            arm_joints = self.srdf.groups.get(arm_group) or movable
        unknown = [j for j in arm_joints if not full.existJointName(j)]
        if unknown:
            raise PlanningError(f"unknown arm joint(s) {unknown}; the URDF has {movable}")
        self.joint_names: list[str] = list(arm_joints)

        q_ref = pin.neutral(full)
        lock_ids = []
        locked = dict(locked or {})
        for name in movable:
            if name in self.joint_names:
                continue
            jid = full.getJointId(name)
            idx = full.idx_qs[jid]
            val = float(locked.pop(name, 0.0))
            q_ref[idx] = float(np.clip(val, full.lowerPositionLimit[idx], full.upperPositionLimit[idx]))
            lock_ids.append(jid)
        if locked:
            raise PlanningError(f"locked joint(s) {sorted(locked)} are not non-arm joints of {self.urdf_path.name}")
        self.locked_values = {full.names[j]: float(q_ref[full.idx_qs[j]]) for j in lock_ids}
        if full_geom is not None:
            self.model, geoms = pin.buildReducedModel(full, [full_geom], lock_ids, q_ref)
            self.geom_model = geoms[0]
        else:
            self.model = pin.buildReducedModel(full, lock_ids, q_ref)
            self.geom_model = None
        # joint order of the reduced model must be the order the user asked for
        order = [self.model.names[i] for i in range(1, self.model.njoints)]
        if order != self.joint_names:
            # pinocchio orders joints by tree depth; keep its order (a serial arm is unambiguous)
            self.joint_names = order
        self.data = self.model.createData()
        self.n = self.model.nq
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.velocity = self.model.velocityLimit.copy()
        acc = np.broadcast_to(np.asarray(acceleration, dtype=float), (self.n,)).copy()
        if np.any(~np.isfinite(acc)) or np.any(acc <= 0):
            raise PlanningError(f"acceleration limits must be positive and finite, got {acc}")
        self.acceleration = acc

        if tool_frame is None:
            tool_frame = self.model.frames[len(self.model.frames) - 1].name
        self.tool_frame = tool_frame
        self.tool_frame_id = self.frame_id(tool_frame)
        state = self.srdf.states.get("home")
        self.home = (
            np.array([state.get(j, 0.0) for j in self.joint_names])
            if state
            else np.clip(np.zeros(self.n), self.lower, self.upper)
        )
        log.debug("loaded %s: %d arm joints, tool frame %s", self.urdf_path.name, self.n, tool_frame)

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

    # --- limits -------------------------------------------------------------------------------
    def within_limits(self, q, tol: float = 1e-9) -> bool:
        q = self._q(q)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform sample inside the joint limits."""
        return rng.uniform(self.lower, self.upper)
