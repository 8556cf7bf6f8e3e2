"""Runs timed trajectories in the pybullet cell, drives the gripper, and verifies every step.

The arm tracks a ``planning.trajectory.Trajectory`` at the cell's step rate (240 Hz): one
``cell.command_arm(q, qd)`` (position control with velocity feed-forward) per simulation step.
The gripper is closed with a set force and the executor waits until the fingers stop. Nothing
is attached magically: the block is held by friction, and the executor checks it in the
simulator (the block rose with the tcp and its pose relative to the tcp stayed put), and that it
ended at its target after release. Contacts between robot links and anything other than the
block being handled are counted as collisions. Traces (t, q, qd, sigma_min, phase events) are
recorded for the report.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from megapick.model.geometry import yaw_error, yaw_of
from megapick.run.traces import TraceRecorder
from megapick.sim.cell import Cell
from planning.robot import RobotModel
from planning.timing import Limits, stop
from planning.trajectory import Trajectory

log = logging.getLogger(__name__)


CONTACT_DISTANCE = 1e-4  # m: pybullet contact points farther apart than this are not contacts


class StepStatus(Enum):
    """Outcome of one executed or verified step."""

    OK = "ok"
    NOT_HELD = "not_held"
    SLIPPED = "slipped"
    MISPLACED = "misplaced"
    GRIPPER_TIMEOUT = "gripper_timeout"
    TRACKING = "tracking"
    STOPPED = "stopped"  # a watch saw a fault during the motion; the arm was stopped (Ruckig)


@dataclass(frozen=True)
class ExecutorConfig:
    """Executor settings.

    Attributes:
        settle_time: time held still after a trajectory ends (s).
        gripper_timeout: longest wait for the fingers to stop (s).
        gripper_still: the fingers count as stopped when the opening changes less than this per step (m).
        gripper_still_steps: ... for this many consecutive steps.
        hold_rise_tolerance: after a lift the block must have risen with the tcp to within this (m).
        hold_drift_tolerance: the block's position relative to the tcp may drift at most this during a lift (m).
        release_settle_time: time waited after opening, before the retreat (s).
        trace_every: record a trace sample every this many steps.
        tracking_tolerance: worst joint tracking error (rad) tolerated before a step is flagged.
        relax_force: finger force (N) held for ``relax_time`` (s) before opening at a release (0 s: open at once).
            Off by default: on assignment 2 (10 seeds) relaxing for 0.05 s left more blocks stuck to a pad
            (3 of 50 instead of 1 of 50).
        refresh_contacts: drop the pads' cached contact points before opening (``Cell.refresh_pad_contacts``).
        stop_on_contact: an unexpected contact of the robot (a counted collision) during a trajectory stops the
            arm at once with a jerk-limited stop (:meth:`Executor.stop`); the step then ends STOPPED and the run
            looks again and re-plans.
        path_stop_time: the shortest brake of a stop along the path (:meth:`Executor.stop_on_path`, s).
    """

    settle_time: float = 0.02
    gripper_timeout: float = 1.5
    gripper_still: float = 2e-5
    gripper_still_steps: int = 6
    hold_rise_tolerance: float = 0.01
    hold_drift_tolerance: float = 0.004
    release_settle_time: float = 0.1
    trace_every: int = 4
    tracking_tolerance: float = 0.1
    relax_force: float = 2.0
    relax_time: float = 0.0
    refresh_contacts: bool = True
    stop_on_contact: bool = True
    path_stop_time: float = 0.3


@dataclass(frozen=True)
class StepResult:
    """What one step did: status, reason, simulated duration (s), collisions counted, measurements."""

    status: StepStatus
    duration: float = 0.0
    collisions: int = 0
    reason: str = ""
    details: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status is StepStatus.OK


@dataclass(frozen=True)
class Placement:
    """A measured block placement: errors against the target."""

    position_error: float  # m, xy distance of the bottom-face centre from the target
    z_error: float  # m, signed height error of the bottom face
    yaw_error: float  # rad, modulo the class symmetry
    position: np.ndarray
    yaw: float


class Executor:
    """Executes trajectories and gripper actions in a ``megapick.sim.cell.Cell``.

    Args:
        cell: the pybullet work cell.
        robot: ``planning.robot.RobotModel`` (for ``sigma_min`` in the traces).
        config: executor settings.
        recorder: trace recorder (a new one if ``None``).
        on_step: called after every simulation step with the cell (for video frames).
        stop_limits: the limits of a stop (``planning.timing.stop``) when a watch interrupts a motion; None:
            the arm holds where it is at once.
    """

    def __init__(
        self,
        cell: Cell,
        robot: RobotModel,
        config: ExecutorConfig | None = None,
        recorder: TraceRecorder | None = None,
        on_step: Callable[[Cell], None] | None = None,
        stop_limits: Limits | None = None,
    ) -> None:
        self.cell = cell
        self.stop_limits = stop_limits
        self.robot = robot
        self.config = config or ExecutorConfig()
        self.recorder = recorder if recorder is not None else TraceRecorder()
        self.on_step = on_step
        self.allowed_bodies: set[int] = set()  # bodies the robot may touch (the block being handled)
        self._touching: set[tuple[int, int, int]] = set()
        self.collision_log: list[tuple[float, str, str]] = []  # (sim time, robot link, other body) per contact onset
        self._steps = 0

    # --- stepping -----------------------------------------------------------------------------
    def event(self, block_id: str, phase: str) -> None:
        """Record a phase event at the current sim time."""
        self.recorder.events.append((float(self.cell.sim_time), block_id, phase))

    def _step(self, q_cmd: np.ndarray, qd_cmd: np.ndarray) -> int:
        """One simulation step with an arm command; returns new collisions seen at this step."""
        self.cell.command_arm(q_cmd, qd_cmd)
        self.cell.step()
        self._steps += 1
        if self.on_step is not None:
            self.on_step(self.cell)
        if self._steps % self.config.trace_every == 0:
            q, qd = self.cell.arm_state()
            self.recorder.t.append(float(self.cell.sim_time))
            self.recorder.q.append(np.asarray(q, dtype=float).copy())
            self.recorder.qd.append(np.asarray(qd, dtype=float).copy())
            self.recorder.sigma.append(float(self.robot.sigma_min(np.asarray(q, dtype=float))))
        return self._count_collisions()

    def _count_collisions(self) -> int:
        """New robot contacts (onsets) with anything but the allowed bodies."""
        robot = self.cell.robot
        now = set()
        for c in self.cell.contacts(robot):
            if c[8] > CONTACT_DISTANCE:
                continue  # a manifold point within pybullet's contact threshold, not touching
            a, b, la, lb = c[1], c[2], c[3], c[4]
            other, link = (b, la) if a == robot else (a, lb)
            if other == robot or other in self.allowed_bodies:
                continue
            now.add((link, other, 0))
        new = now - self._touching
        self._touching = now
        for link, other, _ in sorted(new):
            entry = (float(self.cell.sim_time), self.cell.link_name(link), self._body_name(other))
            self.collision_log.append(entry)
            log.debug("robot contact onset at %.3f s: %s - %s", *entry)
        return len(new)

    def _body_name(self, body: int) -> str:
        for name, b in self.cell.statics.items():
            if b == body:
                return name
        for bid, blk in self.cell.blocks.items():
            if blk.body == body:
                return bid
        return f"body{body}"

    def hold(self, duration: float, q: np.ndarray | None = None) -> int:
        """Hold the arm at ``q`` (current if None) for ``duration`` s; returns collisions."""
        if q is None:
            q = self.cell.arm_state()[0]
        n = max(0, int(round(duration / self.cell.time_step)))
        zero = np.zeros(len(q))
        return sum(self._step(q, zero) for _ in range(n))

    def run(
        self,
        trajectory: Trajectory,
        settle: bool = True,
        watch: Callable[[float], str | None] | None = None,
        contact_stops: bool = True,
        watch_stops_on_path: bool = False,
    ) -> StepResult:
        """Track ``trajectory`` from its start, then (``settle``) hold still at its end for ``config.settle_time``.

        With ``settle=False`` the trajectory ends in motion and the next one continues it without a stop.
        ``watch(t)`` (``t`` the time into the trajectory, s) is asked every 8 steps; a reason it returns stops
        the arm from its current state with a jerk-limited stop (:meth:`stop`), or, with ``watch_stops_on_path``,
        slows it to rest along the trajectory's own path (:meth:`stop_on_path`: a free move stays on the path
        that was proven clear). With ``config.stop_on_contact`` (and ``contact_stops``) an unexpected contact
        stops it with :meth:`stop`, at the step it begins.

        Returns:
            OK with the simulated duration and collisions, TRACKING when the worst joint error exceeded
            ``config.tracking_tolerance``, or STOPPED with the watch's reason or the contact.
        """
        dt = self.cell.time_step
        t_start = self.cell.sim_time
        n = int(math.ceil(trajectory.duration / dt))
        collisions = 0
        worst = 0.0
        for i in range(1, n + 1):
            q, qd, _ = trajectory.sample(min(i * dt, trajectory.duration))
            new = self._step(q, qd)
            collisions += new
            if new and contact_stops and self.config.stop_on_contact:
                _, link, other = self.collision_log[-1]
                stopped = self.stop(f"unexpected contact of {link} with {other}")
                dur = self.cell.sim_time - t_start
                return StepResult(
                    StepStatus.STOPPED, dur, collisions + stopped.collisions, stopped.reason, stopped.details
                )
            if i % 8 == 0 or i == n:
                worst = max(worst, float(np.max(np.abs(self.cell.arm_state()[0] - q))))
                why = watch(i * dt) if watch is not None else None
                if why is not None:
                    stopped = self.stop_on_path(trajectory, i * dt, why) if watch_stops_on_path else self.stop(why)
                    dur = self.cell.sim_time - t_start
                    return StepResult(
                        StepStatus.STOPPED, dur, collisions + stopped.collisions, stopped.reason, stopped.details
                    )
        q_end = trajectory.sample(trajectory.duration)[0]
        if settle:
            collisions += self.hold(self.config.settle_time, q_end)
            worst = max(worst, float(np.max(np.abs(self.cell.arm_state()[0] - q_end))))
        dur = self.cell.sim_time - t_start
        if worst > self.config.tracking_tolerance:
            return StepResult(
                StepStatus.TRACKING, dur, collisions, f"joint tracking error {worst:.3f} rad", {"tracking_error": worst}
            )
        return StepResult(StepStatus.OK, dur, collisions, details={"tracking_error": worst})

    def stop(self, why: str) -> StepResult:
        """Bring the arm to rest from its current state, jerk-limited within ``stop_limits`` (Ruckig), and hold it."""
        q, qd = self.cell.arm_state()
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        t0 = self.cell.sim_time
        res = stop(q, qd, self.stop_limits) if self.stop_limits is not None else None
        if res is not None and res.ok and res.trajectory is not None:
            collisions = self.run(res.trajectory, contact_stops=False).collisions  # tracked, then held still
            how = f"the arm stopped in {res.duration:.2f} s (Ruckig, from {float(np.max(np.abs(qd))):.2f} rad/s)"
        else:
            collisions = self.hold(self.config.settle_time, q)
            how = "the arm held where it was" + (f" (no stop trajectory: {res.reason})" if res is not None else "")
        return StepResult(
            StepStatus.STOPPED,
            self.cell.sim_time - t0,
            collisions,
            f"{why}; {how}",
            {"stop_s": self.cell.sim_time - t0},
        )

    def stop_on_path(self, trajectory: Trajectory, t: float, why: str) -> StepResult:
        """Slow the arm to rest along ``trajectory``'s path from its time ``t`` (s), and hold it.

        The time along the path runs at rate ``1 - 3u^2 + 2u^3`` (``u`` from 0 to 1 over the brake time ``T``): it
        starts and ends without a jump in acceleration, and the arm comes to rest ``T / 2`` of path time further
        on. ``T`` is the time to brake the fastest joint at its acceleration limit (``stop_limits``; 1.5 times the
        speed over the limit, the profile's peak), at least ``config.path_stop_time``, and no longer than the path
        left allows (a brake that reaches the path's end stops there)."""
        q0, qd0 = self.cell.arm_state()
        t0 = self.cell.sim_time
        t = float(t)
        left = max(0.0, trajectory.duration - t)
        T = float(self.config.path_stop_time)
        if self.stop_limits is not None:
            T = max(T, float(np.max(1.5 * np.abs(qd0) / np.asarray(self.stop_limits.acceleration, dtype=float))))
        T = min(T, 2.0 * left)
        dt = self.cell.time_step
        collisions = 0
        q_end = np.asarray(q0, dtype=float)
        steps = int(math.ceil(T / dt)) if dt < T else 0
        for k in range(1, steps + 1):
            u = min(1.0, k * dt / T)
            tau = min(trajectory.duration, t + T * (u - u**3 + 0.5 * u**4))
            q, qd, _ = trajectory.sample(tau)
            q_end = q
            collisions += self._step(q, qd * (1.0 - 3.0 * u * u + 2.0 * u**3))
        collisions += self.hold(self.config.settle_time, q_end)
        how = f"the arm stopped on its path in {T:.2f} s (from {float(np.max(np.abs(qd0))):.2f} rad/s)"
        return StepResult(StepStatus.STOPPED, self.cell.sim_time - t0, collisions, f"{why}; {how}", {"stop_s": T})

    # --- gripper --------------------------------------------------------------------------------
    def _wait_gripper(self) -> tuple[float, int, bool]:
        """Hold the arm and step until the fingers stop; returns (sim s, collisions, stopped)."""
        t0 = self.cell.sim_time
        q = self.cell.arm_state()[0]
        zero = np.zeros(len(q))
        collisions = 0
        last = self.cell.gripper.width()
        still = 0
        n_max = int(self.config.gripper_timeout / self.cell.time_step)
        for _ in range(n_max):
            collisions += self._step(q, zero)
            w = self.cell.gripper.width()
            still = still + 1 if abs(w - last) < self.config.gripper_still else 0
            last = w
            if still >= self.config.gripper_still_steps:
                return self.cell.sim_time - t0, collisions, True
        return self.cell.sim_time - t0, collisions, False

    def open_gripper(self, width: float) -> StepResult:
        """Open the fingers to ``width`` (m) and wait until they stop."""
        self.cell.gripper.open(width)
        dur, col, stopped = self._wait_gripper()
        if not stopped:
            return StepResult(StepStatus.GRIPPER_TIMEOUT, dur, col, f"fingers still moving after {dur:.2f} s")
        return StepResult(StepStatus.OK, dur, col, details={"width": self.cell.gripper.width()})

    def release(self, width: float) -> StepResult:
        """Let go of a held block: refresh the pads' contacts, (optionally) relax the grip, then open.

        The contact points Bullet keeps between a pad and a block that turned in the hand have stale
        normals (``Cell.refresh_pad_contacts``); opening over them dragged the block with a pad (5-6 mm) or
        lifted it with the retreat. They are dropped first (two physics steps). Relaxing the grip before
        opening (``config.relax_time``) does not help (measured; off by default).
        """
        t0 = self.cell.sim_time
        col = 0
        if self.config.refresh_contacts:
            self.cell.refresh_pad_contacts()
        if self.config.relax_time > 0:
            self.cell.gripper.close(self.config.relax_force)
            col += self.hold(self.config.relax_time)
        res = self.open_gripper(width)
        return StepResult(res.status, self.cell.sim_time - t0, col + res.collisions, res.reason, res.details)

    def close_gripper(self, force: float, expected_width: float | None = None) -> StepResult:
        """Close the fingers with ``force`` (N) and wait until they stop.

        Args:
            force: finger force (N).
            expected_width: block width (m); the step fails when the fingers end more than 5 mm narrower
                (they missed the block).
        """
        self.cell.gripper.close(force)
        dur, col, stopped = self._wait_gripper()
        w = float(self.cell.gripper.width())
        if not stopped:
            return StepResult(
                StepStatus.GRIPPER_TIMEOUT, dur, col, f"fingers still moving after {dur:.2f} s", {"width": w}
            )
        if expected_width is not None and w < expected_width - 0.005:
            return StepResult(
                StepStatus.NOT_HELD,
                dur,
                col,
                f"fingers closed to {w * 1000:.1f} mm: missed the block ({expected_width * 1000:.1f} mm)",
                {"width": w},
            )
        return StepResult(StepStatus.OK, dur, col, details={"width": w})

    # --- verification ---------------------------------------------------------------------------
    def block_in_tcp(self, block_id: str) -> np.ndarray:
        """Pose (4, 4) of the block in the tcp frame, measured in the simulator."""
        p, R = self.cell.block_pose(block_id)
        T_wb = np.eye(4)
        T_wb[:3, :3] = R
        T_wb[:3, 3] = p
        return np.linalg.inv(self.cell.tcp_pose()) @ T_wb

    def verify_held(
        self, block_id: str, z_before: float, tcp_z_before: float, T_tcp_block_before: np.ndarray
    ) -> StepResult:
        """After a lift: the block rose with the tcp and did not move in the fingers.

        Args:
            block_id: the block.
            z_before: block z before the lift (m).
            tcp_z_before: tcp z before the lift (m).
            T_tcp_block_before: (4, 4) block pose in the tcp frame right after closing.
        """
        p, _ = self.cell.block_pose(block_id)
        rise_tcp = float(self.cell.tcp_pose()[2, 3] - tcp_z_before)
        rise_block = float(p[2] - z_before)
        drift = float(np.linalg.norm(self.block_in_tcp(block_id)[:3, 3] - T_tcp_block_before[:3, 3]))
        d = {"rise_tcp": rise_tcp, "rise_block": rise_block, "drift": drift}
        if abs(rise_block - rise_tcp) > self.config.hold_rise_tolerance:
            return StepResult(
                StepStatus.NOT_HELD,
                reason=f"block rose {rise_block * 1000:.1f} mm, tcp {rise_tcp * 1000:.1f} mm: not held",
                details=d,
            )
        if drift > self.config.hold_drift_tolerance:
            return StepResult(
                StepStatus.SLIPPED, reason=f"block slipped {drift * 1000:.1f} mm in the fingers", details=d
            )
        return StepResult(StepStatus.OK, details=d)

    def measure_placement(self, block_id: str, target: np.ndarray, target_yaw: float, symmetry: float) -> Placement:
        """Errors of the block against its target (bottom-face centre in xy, height, yaw modulo symmetry)."""
        p, R = self.cell.block_pose(block_id)
        p = np.asarray(p, dtype=float)
        yaw = yaw_of(R)
        return Placement(
            position_error=float(np.linalg.norm(p[:2] - np.asarray(target)[:2])),
            z_error=float(p[2] - target[2]),
            yaw_error=yaw_error(yaw, target_yaw, symmetry),
            position=p.copy(),
            yaw=yaw,
        )

    def verify_placed(
        self,
        block_id: str,
        target: np.ndarray,
        target_yaw: float,
        symmetry: float,
        position_tol: float,
        yaw_tol: float,
        z_tol: float = 0.01,
    ) -> tuple[StepResult, Placement]:
        """After release: the block lies at its target within tolerance (and upright); ``z_tol`` bounds the
        height error (a brick of a construction not seated on the studs below stands higher)."""
        m = self.measure_placement(block_id, target, target_yaw, symmetry)
        _, R = self.cell.block_pose(block_id)
        d = {"position_error": m.position_error, "yaw_error": m.yaw_error, "z_error": m.z_error}
        if R[2, 2] < math.cos(math.radians(10)):
            return StepResult(StepStatus.MISPLACED, reason="block is not upright at the target", details=d), m
        if m.position_error > position_tol or m.yaw_error > yaw_tol or abs(m.z_error) > z_tol:
            return (
                StepResult(
                    StepStatus.MISPLACED,
                    reason=(
                        f"block off target: {m.position_error * 1000:.1f} mm, yaw {math.degrees(m.yaw_error):.1f} deg, "
                        f"height {m.z_error * 1000:.1f} mm"
                    ),
                    details=d,
                ),
                m,
            )
        return StepResult(StepStatus.OK, details=d), m
