"""The pybullet work cell: table, ledge, back wall, the UR5 with its gripper, blocks and the camera.

Everything is placed from the facts in ``megapick.model.workcell`` (the robot's mount pose is in
its URDF). pybullet runs headless (DIRECT) unless ``gui=True``; 240 Hz steps with gravity.
Quaternions are pybullet's (x, y, z, w) only inside this module: its API gives positions
(3,) and rotation matrices (3, 3).
"""

from __future__ import annotations

import logging
import math
import os
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p

from megapick import ARM_JOINTS, FINGER_JOINTS, ROBOT_URDF, TCP_FRAME
from megapick.errors import AssetError, MegapickError
from megapick.model import workcell
from megapick.model.catalog import CATALOG
from megapick.model.scenario import BlockPlacement, Scenario
from megapick.sim.block_bodies import reset_block_pose, spawn_block
from megapick.sim.camera import (
    CameraSpec,
    Frame,
    SimCamera,
    attach_renderer,
    default_spec,
    look_at,
    quiet,
    release_client,
)
from megapick.sim.gripper import Gripper, GripperWait
from perception.camera import CameraModel

log = logging.getLogger(__name__)

GRAVITY = 9.81
PAD_FRICTION = 1.0
BLOCK_FRICTION = 0.8
ARM_POSITION_GAIN = 0.3  # pybullet POSITION_CONTROL gains (tuned: tracking error ~0.01 rad at 3 rad/s)
ARM_VELOCITY_GAIN = 1.0
SETTLE_SPEED = 1e-3  # m/s (and rad/s): a block slower than this is at rest
#: pybullet friction anchors on the finger pads and the blocks. Without them a held block creeps in the
#: fingers while the arm moves fast (3-5 mm over one transfer on assignment 2): the contact points are
#: regenerated every step and drift. An anchor keeps a static-friction contact where it started.
FRICTION_ANCHORS = True
COLORS = {
    "table": (0.72, 0.53, 0.34, 1.0),  # wood
    "ledge": (0.55, 0.56, 0.58, 1.0),  # grey electronics box
    "wall": (0.95, 0.95, 0.94, 1.0),  # white
    "floor": (0.35, 0.36, 0.38, 1.0),
}
FLOOR = workcell.Box("floor", (0.5, 0.4, -0.01), (6.0, 6.0, 0.02))
#: The overview camera (``Cell.overview_camera``, the run video): in front of the table and high above
#: it, a little to the target side, looking down so that the table, its blocks, the target area and the
#: arm fill a 16:9 frame (eye and target points in m, horizontal field of view in rad).
OVERVIEW_EYE = (0.75, 1.75, 2.05)
OVERVIEW_TARGET = (0.52, 0.42, 1.02)
OVERVIEW_HFOV = math.radians(55.0)


@dataclass(frozen=True)
class CellBlock:
    """A block in the cell: its scenario id, class, pybullet body and the placement it was spawned from."""

    id: str
    cls: str
    body: int
    placement: BlockPlacement


def _rotation(quat: tuple[float, ...]) -> np.ndarray:
    return np.asarray(p.getMatrixFromQuaternion(quat), dtype=float).reshape(3, 3)


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (3, 3)."""
    R = np.asarray(R, dtype=float)
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0
    y = np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0
    z = np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([x, y, z, w])
    return tuple(float(v) for v in q / np.linalg.norm(q))


class Cell:
    """The simulated work cell.

    Args:
        gui: open pybullet's viewer (real-time pacing of ``step``) instead of running headless.
        time_step: physics step (s).
        camera: the RGB-D camera's spec (default: the ZED2 at the reference pose, table region).
        seed: seed of the camera noise.
        friction_anchors: friction anchors on the pads and blocks (see ``FRICTION_ANCHORS``).
        stud_fit: the stud fit of every block of the cell (``spawn_block``'s ``stud_fit``): True, stacked
            bricks interlock (studs in the hollow undersides); False, the model without stud fit, bricks
            rest flat on each other held by friction only (to show what the fit does, docs/physics.md).

    Attributes:
        client: pybullet physics client id.
        robot: body id of the UR5 + gripper.
        arm_joints: pybullet joint indices of ``ARM_JOINTS``, in that order.
        finger_joints: pybullet joint indices of ``FINGER_JOINTS``.
        tcp_link: link index of the ``tcp`` frame.
        gripper: the gripper.
        camera: the RGB-D camera.
        statics: body ids of "table", "ledge", "wall", "floor" and "camera" (the ZED2 housing, visual only).
        blocks: scenario id -> CellBlock.
    """

    def __init__(
        self,
        *,
        gui: bool = False,
        time_step: float = 1.0 / 240.0,
        camera: CameraSpec | None = None,
        seed: int = 0,
        friction_anchors: bool = FRICTION_ANCHORS,
        stud_fit: bool = True,
    ) -> None:
        if not 0 < time_step <= 0.01:
            raise MegapickError(f"time_step must be in (0, 0.01] s, got {time_step}")
        self.gui = bool(gui)
        if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise MegapickError("--gui needs a display (DISPLAY is not set); run headless without it")
        try:
            self.client = p.connect(p.GUI if gui else p.DIRECT)
        except p.error as exc:  # GUI without a display
            raise MegapickError(
                f"pybullet could not open its {'viewer' if gui else 'DIRECT'} connection: {exc}"
            ) from exc
        if self.client < 0:
            raise MegapickError(
                "pybullet could not connect (GUI needs a display)" if gui else "pybullet could not connect"
            )
        self.time_step = float(time_step)
        self.sim_time = 0.0
        self.friction_anchors = bool(friction_anchors)
        self.stud_fit = bool(stud_fit)
        self.rng = np.random.default_rng(seed)
        c = self.client
        # the EGL plugin only sees visual shapes created after it loads: attach it first
        attach_renderer(c, camera.renderer if camera is not None else "auto")
        p.setGravity(0, 0, -GRAVITY, physicsClientId=c)
        p.setTimeStep(self.time_step, physicsClientId=c)
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=c)
            p.resetDebugVisualizerCamera(1.6, 140, -30, [0.5, 0.4, 1.0], physicsClientId=c)

        self.statics: dict[str, int] = {}
        for box in (*workcell.STATIC_BOXES, FLOOR):
            self.statics[box.name] = self._static_box(box)

        self.statics["camera"] = self._camera_body(camera)

        if not ROBOT_URDF.is_file():
            raise AssetError(f"robot URDF not found: {ROBOT_URDF}")
        self.robot = p.loadURDF(
            str(ROBOT_URDF), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c
        )
        names = {}
        self._efforts = {}
        for j in range(p.getNumJoints(self.robot, physicsClientId=c)):
            info = p.getJointInfo(self.robot, j, physicsClientId=c)
            names[info[1].decode()] = j
            names["link:" + info[12].decode()] = j
            self._efforts[j] = float(info[10])
        try:
            self.arm_joints = [names[n] for n in ARM_JOINTS]
            self.finger_joints = [names[n] for n in FINGER_JOINTS]
            self.tcp_link = names["link:" + TCP_FRAME]
        except KeyError as exc:
            raise AssetError(f"{ROBOT_URDF.name} lacks joint/link {exc}") from exc
        self.arm_efforts = [self._efforts[j] for j in self.arm_joints]
        for j in self.finger_joints:
            p.changeDynamics(
                self.robot,
                j,
                lateralFriction=PAD_FRICTION,
                frictionAnchor=int(self.friction_anchors),
                physicsClientId=c,
            )
        self.gripper = Gripper(c, self.robot, *self.finger_joints)
        self.gripper.reset(0.07)
        self.reset_arm(np.asarray(workcell.HOME_Q))

        self.camera = SimCamera(c, camera, self.rng, clock=lambda: self.sim_time)
        self._overview: SimCamera | None = None
        self.blocks: dict[str, CellBlock] = {}
        log.debug("cell ready: client %d, robot %d, camera %s", c, self.robot, self.camera.region)

    # --- construction -----------------------------------------------------------------------------
    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario,
        seed: int | None = None,
        gui: bool = False,
        settle_steps: int = 300,
        camera: CameraSpec | None = None,
        friction_anchors: bool = FRICTION_ANCHORS,
        stud_fit: bool = True,
    ) -> Cell:
        """A cell with the scenario's camera and its blocks (``scenario.layout(seed)``), settled.

        Args:
            scenario: a ``megapick.model.scenario.Scenario``.
            seed: layout and noise seed; ``None`` uses the scenario's seed.
            gui: open the viewer.
            settle_steps: steps to let the blocks come to rest (at most; stops early when all rest).
            camera: a camera spec to use instead of ``scenario.camera``.
            friction_anchors: see ``Cell``.
            stud_fit: see ``Cell``.
        """
        seed = scenario.seed if seed is None else int(seed)
        cell = cls(
            gui=gui,
            camera=scenario.camera if camera is None else camera,
            seed=seed,
            friction_anchors=friction_anchors,
            stud_fit=stud_fit,
        )
        try:
            for placement in scenario.layout(seed):
                cell.add_block(placement)
            cell.settle(settle_steps)
        except BaseException:
            cell.close()
            raise
        return cell

    def _static_box(self, box: workcell.Box) -> int:
        c = self.client
        half = [s / 2 for s in box.size]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(COLORS[box.name]), physicsClientId=c)
        return p.createMultiBody(0, col, vis, basePosition=list(box.center), physicsClientId=c)

    def _camera_body(self, spec: CameraSpec | None) -> int:
        """A visual-only ZED2 housing (175 x 30 x 33 mm) behind the left optical centre, for overviews.

        It lies wholly behind the optical centre, so the camera's own near plane clips it.
        """
        c = self.client
        spec = spec if spec is not None else default_spec()
        pos = np.asarray(spec.position, dtype=float)
        R = np.asarray(spec.rotation, dtype=float)
        center = pos + R @ np.array([0.06, 0.0, -0.02])  # left lens: 6 cm left of the housing's centre
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.0875, 0.0165, 0.015], rgbaColor=[0.1, 0.1, 0.1, 1.0], physicsClientId=c
        )
        return p.createMultiBody(
            0, -1, vis, basePosition=center.tolist(), baseOrientation=_quaternion(R), physicsClientId=c
        )

    def add_block(self, placement: BlockPlacement) -> int:
        """Spawn a block from a ``BlockPlacement`` (id, cls, position, rotation, color); returns its body id.

        The block gets the cell's ``stud_fit``.
        """
        if placement.id in self.blocks:
            raise MegapickError(f"a block with id {placement.id!r} is already in the cell")
        if placement.cls not in CATALOG:
            raise MegapickError(f"unknown block class {placement.cls!r}; known: {', '.join(CATALOG)}")
        cls = CATALOG[placement.cls]
        pos = np.asarray(placement.position, dtype=float)
        R = np.asarray(placement.rotation, dtype=float)
        if pos.shape != (3,) or R.shape != (3, 3):
            raise MegapickError(
                f"block {placement.id!r}: position (3,) and rotation (3, 3) needed, got {pos.shape}, {R.shape}"
            )
        color = tuple(placement.color) if placement.color is not None else (0.8, 0.2, 0.2, 1.0)
        body = spawn_block(
            self.client,
            cls,
            pos,
            R,
            color=color,
            friction=BLOCK_FRICTION,
            friction_anchor=self.friction_anchors,
            stud_fit=self.stud_fit,
        )
        self.blocks[placement.id] = CellBlock(placement.id, cls.name, body, placement)
        return body

    def remove_block(self, block_id: str) -> None:
        blk = self._block(block_id)
        p.removeBody(blk.body, physicsClientId=self.client)
        del self.blocks[block_id]

    def remove_body(self, body: int) -> None:
        """Remove a body this cell does not track (one spawned with ``spawn_block(cell.client, ...)``)."""
        p.removeBody(body, physicsClientId=self.client)

    def load_texture(self, path: str | os.PathLike) -> int:
        """Load an image file as a texture; its id for :meth:`restyle_static`."""
        return p.loadTexture(str(path), physicsClientId=self.client)

    def restyle_static(self, name: str, rgba: Sequence[float], texture: int | None = None) -> None:
        """Recolour the static box ``name`` (``statics``), with a texture id or none."""
        p.changeVisualShape(
            self.statics[name],
            -1,
            rgbaColor=list(rgba),
            textureUniqueId=-1 if texture is None else int(texture),
            physicsClientId=self.client,
        )

    def _block(self, block_id: str) -> CellBlock:
        try:
            return self.blocks[block_id]
        except KeyError:
            raise MegapickError(f"no block {block_id!r} in the cell; blocks: {sorted(self.blocks)}") from None

    # --- arm ----------------------------------------------------------------------------------------
    def _arm_q(self, q: Any, name: str) -> np.ndarray:
        a = np.asarray(q, dtype=float)
        if a.shape != (len(self.arm_joints),) or not np.all(np.isfinite(a)):
            raise MegapickError(f"{name} must be a finite array of shape ({len(self.arm_joints)},), got {q!r}")
        return a

    def reset_arm(self, q: np.ndarray) -> None:
        """Teleport the arm to ``q`` (6,) at rest and hold it there (set-up only: no physics)."""
        q = self._arm_q(q, "q")
        for j, v in zip(self.arm_joints, q, strict=True):
            p.resetJointState(self.robot, j, float(v), 0.0, physicsClientId=self.client)
        self.command_arm(q, np.zeros_like(q))

    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Arm joint positions (6,) (rad) and velocities (6,) (rad/s)."""
        st = p.getJointStates(self.robot, self.arm_joints, physicsClientId=self.client)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def command_arm(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Position control towards ``q`` (6,) with velocity feed-forward ``qd`` (6,), URDF efforts as limits.

        Call once per simulation step, before ``step()``, with the trajectory's sample at the time
        the step ends (``sim_time + time_step``): after the step the arm is at ``q``. pybullet's
        motor integrates the feed-forward velocity over the step, so the position target handed
        to it is ``q - qd * time_step``. Measured: 0.3 mrad worst error on a 1 rad min-jerk move
        of every joint in 0.8 s (2.3 rad/s peak), free arm.
        """
        q = self._arm_q(q, "q")
        qd = self._arm_q(qd, "qd")
        n = len(self.arm_joints)
        p.setJointMotorControlArray(
            self.robot,
            self.arm_joints,
            p.POSITION_CONTROL,
            targetPositions=(q - qd * self.time_step).tolist(),
            targetVelocities=qd.tolist(),
            forces=self.arm_efforts,
            positionGains=[ARM_POSITION_GAIN] * n,
            velocityGains=[ARM_VELOCITY_GAIN] * n,
            physicsClientId=self.client,
        )

    def tcp_pose(self) -> np.ndarray:
        """World pose (4, 4) of the ``tcp`` frame."""
        return self.link_pose(self.tcp_link)

    def link_pose(self, link: int) -> np.ndarray:
        """World pose (4, 4) of a robot link frame."""
        st = p.getLinkState(self.robot, link, computeForwardKinematics=True, physicsClientId=self.client)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = _rotation(st[5]), st[4]
        return T

    def link_name(self, link: int) -> str:
        """Name of a robot link by pybullet link index (``-1``: ``"base"``)."""
        if link < 0:
            return "base"
        return p.getJointInfo(self.robot, link, physicsClientId=self.client)[12].decode()

    # --- simulation ---------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance the simulation ``n`` steps (paced to real time in the GUI)."""
        for _ in range(int(n)):
            t0 = _time.perf_counter()
            p.stepSimulation(physicsClientId=self.client)
            self.sim_time += self.time_step
            if self.gui:
                rest = self.time_step - (_time.perf_counter() - t0)
                if rest > 0:
                    _time.sleep(rest)

    def pad_contact_bodies(self) -> list[int]:
        """Bodies touching a finger link (pybullet body ids, sorted)."""
        out: set[int] = set()
        for j in self.finger_joints:
            for cp in p.getContactPoints(bodyA=self.robot, linkIndexA=j, physicsClientId=self.client):
                out.add(int(cp[2]))
        out.discard(self.robot)
        return sorted(out)

    def refresh_pad_contacts(self, bodies: list[int] | None = None) -> list[int]:
        """Drop the contact points Bullet keeps between the finger pads and ``bodies`` (default: all touching).

        Bullet keeps a contact point from step to step (an anchored one as long as its friction stays in
        the cone, the others until the bodies drift 20 mm apart) and never updates its world normal. When a
        held block turns with the tool (a transfer yaws it by up to ~180 deg) the kept normals stay where
        they were in the world, tilted or reversed in the block's frame, and opening the fingers then drags
        the block with a pad (6 mm, and a block lifted with the retreat, on assignment 2 seed 6). Call this
        before opening: one physics step with those pairs' collisions off empties their contact caches;
        the next step makes fresh points with the current normals. The block falls freely for that one
        step (0.1 mm) and the squeezing fingers close by about 0.4 mm onto it again.

        Returns:
            the bodies refreshed.
        """
        c = self.client
        bodies = self.pad_contact_bodies() if bodies is None else [int(b) for b in bodies]
        if not bodies:
            return []
        pairs = [(b, j) for b in bodies for j in self.finger_joints]
        for b, j in pairs:
            p.setCollisionFilterPair(self.robot, b, j, -1, 0, physicsClientId=c)
        self.step()
        for b, j in pairs:
            p.setCollisionFilterPair(self.robot, b, j, -1, 1, physicsClientId=c)
        self.step()
        return bodies

    def settle(self, max_steps: int = 300, min_steps: int = 24) -> int:
        """Step until every block is at rest (or ``max_steps``); returns the steps taken."""
        for i in range(1, int(max_steps) + 1):
            self.step()
            if i >= min_steps and i % 12 == 0 and self._blocks_at_rest():
                return i
        return int(max_steps)

    def jolt(
        self,
        velocity: Sequence[float] | np.ndarray,
        bodies: Sequence[int] | None = None,
        settle_s: float = 1.0,
        on_step: Callable[[Cell], None] | None = None,
    ) -> int:
        """A sideways jolt of the table: its velocity changes by ``velocity`` at once, then the cell runs on.

        The table is static in pybullet, so the jolt is modelled in the table's frame: a sudden change
        ``v`` of the table's velocity is, seen from the table (an inertial frame again once the change
        is over), every body resting on it getting ``-v`` at that instant, its angular velocity kept.
        The bodies then slide and are stopped by friction, contacts and, for stacked bricks, the stud
        fit; the cell steps ``settle_s`` seconds with :meth:`step` (``sim_time`` advances). The arm is
        not jolted (its mount is taken to move with the table: the simulation's world frame is the
        table's) and keeps its last command; by default a block held in the fingers is jolted too
        (leave it out of ``bodies`` to have it move with the arm). A body fixed to the table (mass 0,
        e.g. a course on a baseplate) moves with it and is never jolted.

        Args:
            velocity: the table's velocity change, world frame, (3,) or (2,) (x, y; z = 0), m/s.
            bodies: the pybullet bodies that get ``-velocity`` (default: every block of the cell but
                those of mass 0, which are fixed to the table and move with it); not the static boxes,
                the robot or a body of mass 0.
            settle_s: seconds to simulate after the jolt (>= 0).
            on_step: called with the cell after every step (e.g. a video recorder's ``on_step``).

        Returns:
            the number of steps taken.

        Raises:
            MegapickError: a velocity that is not a finite (2,) or (3,) vector, a bad ``settle_s``, or a
                body that is not a loose body of this cell (each names the value).
        """
        v = self._vector(velocity, "jolt velocity")
        steps = self._steps(settle_s, "jolt settle_s")
        targets = self._loose_bodies(bodies, "jolt")
        c = self.client
        for body in targets:
            lin, ang = p.getBaseVelocity(body, physicsClientId=c)
            p.resetBaseVelocity(body, (np.asarray(lin) - v).tolist(), list(ang), physicsClientId=c)
        log.debug("jolt of %s m/s on bodies %s, %d steps", v.tolist(), targets, steps)
        for _ in range(steps):
            self.step()
            if on_step is not None:
                on_step(self)
        return steps

    def block_friction(self, block_id: str) -> float:
        """A block's lateral friction coefficient."""
        return float(p.getDynamicsInfo(self._block(block_id).body, -1, physicsClientId=self.client)[1])

    def set_block_friction(self, block_id: str, friction: float) -> None:
        """Set a block's lateral friction coefficient (0: it slides out of any grasp; a fault injected into a run)."""
        p.changeDynamics(self._block(block_id).body, -1, lateralFriction=float(friction), physicsClientId=self.client)

    def shift_block(self, block_id: str, offset: Sequence[float] | np.ndarray) -> None:
        """Move a block by ``offset`` ((2,) or (3,), world, m) at once, its orientation kept and at rest: a block
        pushed aside (a fault injected into a run)."""
        pos, R = self.block_pose(block_id)
        d = np.zeros(3)
        d[: len(offset)] = np.asarray(offset, dtype=float)
        self.move_block(block_id, pos + d, R)

    def move_block(self, block_id: str, position: Sequence[float] | np.ndarray, rotation: np.ndarray) -> None:
        """Put a block's frame at ``position`` (3,) with ``rotation`` (3, 3, world <- block) at once, at rest: a
        block knocked over (a fault injected into a run). Physics lets it settle from there."""
        reset_block_pose(self.client, self._block(block_id).body, np.asarray(position, dtype=float), rotation)

    def push(
        self,
        body: int,
        force: Sequence[float] | np.ndarray,
        duration: float,
        on_step: Callable[[Cell], None] | None = None,
    ) -> int:
        """Push a body with a steady external force at its centre of mass for ``duration`` seconds.

        pybullet clears external forces after every step, so the force is applied again before each one
        (world frame, at the centre of mass: no torque of its own).

        Args:
            body: a loose pybullet body of this cell (a block, or a body spawned into ``client``).
            force: world-frame force, (3,) or (2,) (x, y; z = 0), N.
            duration: seconds to push (>= 0), rounded to whole steps.
            on_step: called with the cell after every step.

        Returns:
            the number of steps taken.

        Raises:
            MegapickError: a force that is not a finite (2,) or (3,) vector, a bad duration, or a body that
                is not a loose body of this cell.
        """
        f = self._vector(force, "push force").tolist()
        steps = self._steps(duration, "push duration")
        (target,) = self._loose_bodies([body], "push")
        c = self.client
        for _ in range(steps):
            com, _ = p.getBasePositionAndOrientation(target, physicsClientId=c)
            p.applyExternalForce(target, -1, f, list(com), p.WORLD_FRAME, physicsClientId=c)
            self.step()
            if on_step is not None:
                on_step(self)
        return steps

    @staticmethod
    def _vector(value: Any, name: str) -> np.ndarray:
        """A finite world-frame vector (3,) from (3,) or (2,) (z = 0)."""
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise MegapickError(f"{name} must be a finite (3,) or (2,) vector, got {value!r}") from None
        if a.shape not in ((2,), (3,)) or not np.all(np.isfinite(a)):
            raise MegapickError(f"{name} must be a finite (3,) or (2,) vector, got {value!r}")
        return np.r_[a, 0.0] if a.shape == (2,) else a

    def _steps(self, seconds: Any, name: str) -> int:
        try:
            t = float(seconds)
        except (TypeError, ValueError):
            raise MegapickError(f"{name} must be a number of seconds >= 0, got {seconds!r}") from None
        if not math.isfinite(t) or t < 0:
            raise MegapickError(f"{name} must be a finite number of seconds >= 0, got {seconds!r}")
        return int(round(t / self.time_step))

    def _loose_bodies(self, bodies: Sequence[int] | None, name: str) -> list[int]:
        """Body ids that a jolt or a push may move: default every block that is not fixed (mass 0).

        A body of mass 0 is fixed to the world, i.e. to the table (pybullet would move it kinematically
        at a velocity set on it), so it is left out of the default and refused when named, as are the
        static boxes and the robot.
        """
        c = self.client
        if bodies is None:
            return [b.body for b in self.blocks.values() if p.getDynamicsInfo(b.body, -1, physicsClientId=c)[0] > 0]
        if isinstance(bodies, (str, bytes)) or not isinstance(bodies, Sequence | np.ndarray):
            raise MegapickError(f"{name}: bodies must be a sequence of pybullet body ids, got {bodies!r}")
        present = {p.getBodyUniqueId(i, physicsClientId=c) for i in range(p.getNumBodies(physicsClientId=c))}
        fixed = {*self.statics.values(), self.robot}
        out = []
        for b in bodies:
            if isinstance(b, bool) or not isinstance(b, int | np.integer) or int(b) not in present:
                raise MegapickError(f"{name}: {b!r} is not a pybullet body of this cell")
            if int(b) in fixed:
                raise MegapickError(f"{name}: body {b!r} is a static box or the robot, not a loose body")
            if p.getDynamicsInfo(int(b), -1, physicsClientId=c)[0] <= 0:
                raise MegapickError(f"{name}: body {b!r} has mass 0 (fixed to the table), not a loose body")
            out.append(int(b))
        return out

    def _blocks_at_rest(self) -> bool:
        for blk in self.blocks.values():
            v, w = p.getBaseVelocity(blk.body, physicsClientId=self.client)
            if max(np.abs(v).max(), np.abs(w).max()) > SETTLE_SPEED:
                return False
        return True

    def wait_gripper(self, timeout: float = 1.5) -> GripperWait:
        """Step (holding the arm's last command) until the fingers stop; see ``Gripper.wait``."""
        return self.gripper.wait(self.step, timeout, self.time_step)

    # --- queries ------------------------------------------------------------------------------------
    def block_pose(self, block_id: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) of the block frame (bottom-face centre) and rotation (3, 3) world <- block."""
        return self.body_pose(self._block(block_id).body)

    def body_pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation (3, 3) of a body's frame (its inertial offset undone)."""
        c = self.client
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
        info = p.getDynamicsInfo(body, -1, physicsClientId=c)
        R_com = _rotation(orn)
        R_loc = _rotation(info[4])
        R = R_com @ R_loc.T
        t = np.asarray(pos) - R @ np.asarray(info[3])
        return t, R

    def contacts(self, a: int, b: int | None = None) -> list:
        """pybullet contact points of body ``a`` (with body ``b`` if given)."""
        if b is None:
            return list(p.getContactPoints(bodyA=a, physicsClientId=self.client))
        return list(p.getContactPoints(bodyA=a, bodyB=b, physicsClientId=self.client))

    def static_boxes(self) -> tuple[workcell.Box, ...]:
        """Table, ledge and wall, for the planning collision world."""
        return workcell.STATIC_BOXES

    def capture(self, noise: bool = True) -> Frame:
        """A frame of the RGB-D camera at the current simulation time."""
        return self.camera.capture(noise=noise)

    def overview_camera(self, width: int = 1280, height: int = 720) -> SimCamera:
        """A noise-free camera in front of the table framed on the table, the blocks and the arm
        (``OVERVIEW_EYE``, ``OVERVIEW_TARGET``, ``OVERVIEW_HFOV``)."""
        if self._overview is None or self._overview.model.width != width or self._overview.model.height != height:
            model = CameraModel.from_fov(width, height, OVERVIEW_HFOV, look_at(OVERVIEW_EYE, OVERVIEW_TARGET))
            self._overview = SimCamera(
                self.client, self.camera.spec, self.rng, model=model, clock=lambda: self.sim_time
            )
        return self._overview

    def close(self) -> None:
        """Disconnect from pybullet (idempotent)."""
        if self.client is not None and self.client >= 0 and p.isConnected(self.client):
            release_client(self.client)
            client = self.client
            quiet(lambda: p.disconnect(physicsClientId=client))  # the EGL plugin says goodbye on stdout
        self.client = -1

    def __enter__(self) -> Cell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
