"""The two-finger parallel gripper in pybullet: coupled prismatic fingers under position control.

Each finger joint travels 0 .. 0.0375 m (the opening is the sum of both, 0 .. 75 mm). A
``JOINT_GEAR`` constraint (gear ratio -1 between the two joints, whose axes point away from
each other) keeps the fingers symmetric, so a block that is off-centre is pushed to the
middle instead of sideways. ``close(force)`` drives both fingers towards zero opening with
``force`` (N) per finger as the motor limit: on a block the fingers stall and squeeze it
with that force.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import pybullet as p

from megapick.errors import MegapickError

log = logging.getLogger(__name__)

FINGER_TRAVEL = 0.0375  # m per finger
MAX_OPENING = 2 * FINGER_TRAVEL
FINGER_SPEED = 0.1  # m/s per finger (URDF velocity limit)
OPEN_FORCE = 40.0  # N per finger when opening
GEAR_FORCE = 100.0  # N, the coupling constraint's limit
MOVING_SPEED = 1e-3  # m/s: fingers slower than this have stopped


class GripperStatus(Enum):
    STOPPED = "stopped"  # the fingers reached the command or stalled (on a block)
    TIMEOUT = "timeout"  # still moving when the wait ran out


@dataclass(frozen=True)
class GripperWait:
    """Result of waiting for the fingers to stop.

    Attributes:
        status: STOPPED or TIMEOUT.
        width: opening at the end (m).
        commanded: commanded opening (m).
        steps: simulation steps taken.
        reason: a sentence for logs and reports.
    """

    status: GripperStatus
    width: float
    commanded: float
    steps: int
    reason: str

    @property
    def ok(self) -> bool:
        return self.status is GripperStatus.STOPPED


class Gripper:
    """The gripper of a robot body in a pybullet client.

    Args:
        client: pybullet physics client id.
        robot_id: body id of the robot.
        left_joint, right_joint: pybullet joint indices of the finger joints.
        speed: finger speed limit (m/s per finger).
    """

    def __init__(
        self, client: int, robot_id: int, left_joint: int, right_joint: int, speed: float = FINGER_SPEED
    ) -> None:
        self.client, self.robot, self.left, self.right = client, robot_id, left_joint, right_joint
        self.speed = float(speed)
        self.gear = p.createConstraint(
            robot_id,
            left_joint,
            robot_id,
            right_joint,
            jointType=p.JOINT_GEAR,
            jointAxis=[1, 0, 0],
            parentFramePosition=[0, 0, 0],
            childFramePosition=[0, 0, 0],
            physicsClientId=client,
        )
        p.changeConstraint(self.gear, gearRatio=-1, maxForce=GEAR_FORCE, erp=0.2, physicsClientId=client)
        self._commanded = self.width()
        self._force = OPEN_FORCE

    # --- state -----------------------------------------------------------------------------------
    def _states(self) -> tuple[tuple[float, float], tuple[float, float]]:
        a, b = p.getJointStates(self.robot, [self.left, self.right], physicsClientId=self.client)
        return (a[0], a[1]), (b[0], b[1])

    def width(self) -> float:
        """Current opening between the pads (m): the sum of both finger positions."""
        (ql, _), (qr, _) = self._states()
        return float(ql + qr)

    def finger_positions(self) -> tuple[float, float]:
        (ql, _), (qr, _) = self._states()
        return float(ql), float(qr)

    @property
    def commanded(self) -> float:
        """The last commanded opening (m)."""
        return self._commanded

    @property
    def force(self) -> float:
        """The motor force limit of the last command (N per finger)."""
        return self._force

    def is_moving(self) -> bool:
        """True while a finger moves faster than ``MOVING_SPEED``."""
        (_, vl), (_, vr) = self._states()
        return max(abs(vl), abs(vr)) > MOVING_SPEED

    def holding(self, min_width: float = 0.005) -> bool:
        """After ``close``: the fingers stalled on something at least ``min_width`` wide."""
        return self._commanded == 0.0 and self.width() >= min_width

    # --- commands --------------------------------------------------------------------------------
    def _command(self, width: float, force: float) -> None:
        q = width / 2.0
        for j in (self.left, self.right):
            p.setJointMotorControl2(
                self.robot,
                j,
                p.POSITION_CONTROL,
                targetPosition=q,
                force=force,
                maxVelocity=self.speed,
                positionGain=0.2,
                velocityGain=1.0,
                physicsClientId=self.client,
            )
        self._commanded, self._force = width, force

    def open(self, width: float = 0.07) -> None:
        """Open to ``width`` (m, 0 .. 0.075)."""
        if not 0.0 <= width <= MAX_OPENING + 1e-9:
            raise MegapickError(f"gripper opening must be in [0, {MAX_OPENING}] m, got {width}")
        self._command(float(width), OPEN_FORCE)

    def close(self, force: float = 20.0) -> None:
        """Close towards zero opening with ``force`` (N per finger): squeezes what is between the pads."""
        if not 0.0 < force <= OPEN_FORCE:
            raise MegapickError(f"gripper force must be in (0, {OPEN_FORCE}] N, got {force}")
        self._command(0.0, float(force))

    def reset(self, width: float) -> None:
        """Teleport the fingers to an opening (m) and hold it (no physics; for set-up only)."""
        if not 0.0 <= width <= MAX_OPENING + 1e-9:
            raise MegapickError(f"gripper opening must be in [0, {MAX_OPENING}] m, got {width}")
        for j in (self.left, self.right):
            p.resetJointState(self.robot, j, width / 2.0, 0.0, physicsClientId=self.client)
        self._command(float(width), OPEN_FORCE)

    def wait(self, step: Callable[[], None], timeout: float, time_step: float, min_time: float = 0.05) -> GripperWait:
        """Step the simulation until the fingers stop (reached the command or stalled).

        Args:
            step: advances the simulation by one step (the cell's, so it keeps its clock).
            timeout: give up after this much simulated time (s).
            time_step: simulation step (s).
            min_time: always step at least this long, so a fresh command has started (s).
        """
        n_max = max(1, round(timeout / time_step))
        n_min = max(1, round(min_time / time_step))
        still = 0
        for i in range(1, n_max + 1):
            step()
            still = still + 1 if not self.is_moving() else 0
            if i >= n_min and still >= 5:
                w = self.width()
                return GripperWait(
                    GripperStatus.STOPPED, w, self._commanded, i, f"fingers stopped at {w * 1000:.1f} mm"
                )
        w = self.width()
        log.warning("gripper still moving after %.2f s (width %.4f m, commanded %.4f m)", timeout, w, self._commanded)
        return GripperWait(
            GripperStatus.TIMEOUT,
            w,
            self._commanded,
            n_max,
            f"fingers still moving after {timeout:.2f} s at {w * 1000:.1f} mm",
        )
