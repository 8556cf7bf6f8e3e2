"""The main job: one scenario run end to end, with KPIs.

Flow of one block (``../shared/design.md``): capture a camera frame and detect the blocks
(:mod:`megapick.run.perception_step`) -> the task planner picks the next block and its destination
(:mod:`megapick.task.task_planner`) -> grasp and place poses (:mod:`megapick.task.grasps`) -> the motion segments,
planned and timed (:mod:`megapick.task.motion`) -> executed in pybullet and verified
(:mod:`megapick.run.executor`) -> a KPI record (:mod:`megapick.run.kpis`). A failed step is retried from a
fresh camera frame (bounded); a block that cannot be done is recorded as failed with the reason,
and the others are still moved. At the end every block's placement is measured again in the
simulator: the run succeeds only when every block lies at its target.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG
from megapick.model.detected_block import DetectedBlock, resting_from_rotation
from megapick.model.geometry import rot_z
from megapick.model.scenario import Scenario
from megapick.model.scenario.fault_section import KNOCK_RADIUS, NOISE_YAW, FaultSpec
from megapick.model.workcell import TABLE_TOP_Z, table_area
from megapick.run.clearance import free_move_mask, free_move_windows, static_clearance
from megapick.run.detection_boxes import detection_boxes
from megapick.run.executor import Executor, ExecutorConfig, StepResult, StepStatus
from megapick.run.fault_injector import FaultInjector
from megapick.run.knock_over import footprint, knocked_over_pose
from megapick.run.kpis import BlockRecord, RunRecord, trajopt_summary
from megapick.run.perception_step import Perception, SensingResult
from megapick.run.traces import RunTraces, TraceRecorder
from megapick.task.grasps import MAX_OPENING, GraspStatus, yaw_symmetry
from megapick.task.motion import MotionConfig, MotionPlan, MotionPlanner, MotionStatus
from megapick.task.stages import GripperAction, Stage
from megapick.task.task_planner import (
    OFF_TABLE_DROP,
    TargetKind,
    Task,
    TaskPlanner,
    TaskPlannerConfig,
    obstacles_with_memory,
)
from megapick.task.transfer_planners import get_planner

log = logging.getLogger(__name__)

SAME_BLOCK = 0.05  # m: a detection of the block's class this close to where it was planned is taken to be it


@dataclass(frozen=True)
class PipelineConfig:
    """Settings of a run.

    Attributes:
        max_retries: retries per block after a failed step (each from a fresh camera frame).
        look_again: when a frame gives no block to move, this many more frames are taken before the run ends
            (a frame can be lost, a block can be missing from one).
        slip_width: during a transfer, fingers that close this much further than they held the block say the
            block slipped out (m): the arm is stopped (Ruckig), the fingers open and the block is left
            ``drop_settle_time`` (s) to come to rest before it is looked for again (so is a block that came
            loose in a pick that failed at it, before the back-off).
        max_tasks: safety bound on the number of tasks in one run (per block in the layout; a block turned
            upright by regrasps takes one task per carry).
        max_regrasps: most put-downs of one block on free spots; a block that would need more is failed (its
            poses after each put-down were measured, and the sequence keeps failing to be planned).
        regrasp: turn blocks that do not lie upright with regrasps (``TaskPlannerConfig.regrasp``); off: they are
            reported as failed.
        friction_anchors: pybullet friction anchors on the finger pads and the blocks (the cell's setting,
            ``megapick.sim.cell.FRICTION_ANCHORS``).
        video_fps: frame rate of ``--video`` (frames per simulated second).
        video_size: (width, height) of the video (px, multiples of 16).
        retry_clearance: a retry after a pick that failed at the block opens the fingers this much wider than
            the block (m; the grasp settings' 12 mm otherwise): a finger that touched the block on the way down
            (the block's pose a few mm or degrees off, as at the far end of the table) keeps clear of it. When
            no motion can be planned that wide (neighbours), the usual opening is tried.
        back_off_rise: after a pick that failed at the block (the grasp did not close, the block slipped
            on the lift), the fingers open and the tool rises this far straight up before the next frame
            and plan (m): a retry planned from the block itself starts in contact with it and is refused.
        look_at: a fresh camera frame is taken this far into each approach (fraction of its duration); when
            the nearest detection of the block's class lies more than ``look_tolerance`` (m) from where the block
            was planned (it was pushed, it fell), the arm slows to rest along the approach's path (which was
            proven clear; a Ruckig stop from the current state would leave it) and the pick is planned again
            from a new frame. A block not seen in that frame (the arm hides it) is taken as it was.
            None: no look.
        press_depth: a brick of a construction is carried this far below its seated pose (m): once its
            underside meets the studs below, the fingers slip on its faces (the press force is bounded by the
            grip's friction) and press it down onto them.
        seat_position, seat_yaw, seat_height: a brick counts as seated within these of its design pose (m, rad,
            m); one that is not is taken again and re-placed (a retry).
        stand_time: after the build the structure stands this long (s of simulated time) before it is measured.
        jolt_speed: then the table is jolted sideways, along x and then y, by this sudden change of velocity
            (m/s), and the structure is measured again.
        push_force, push_time: last, every brick above the table is pushed along its long side with this force
            (N) for this long (s), and how far it moved is measured: the stud fit holds it, a brick on flat tops
            slides from about 0.63 N (brick-on-brick friction 0.64 x 0.1 kg x g).
        stud_fit: the stud fit of the cell's blocks (``Cell``'s ``stud_fit``); off only to show what it does.
        executor: executor settings.
        motion: motion settings.
    """

    max_retries: int = 2
    look_again: int = 2
    slip_width: float = 0.005
    drop_settle_time: float = 0.5
    retry_clearance: float = 0.022
    back_off_rise: float = 0.08
    look_at: float | None = 0.7
    look_tolerance: float = 0.008
    max_tasks: int = 8
    regrasp: bool = True
    max_regrasps: int = 3
    friction_anchors: bool = True
    video_fps: float = 30.0
    video_size: tuple[int, int] = (1280, 720)
    press_depth: float = 0.001
    seat_position: float = 0.0015
    seat_yaw: float = math.radians(2.0)
    seat_height: float = 0.0015
    stand_time: float = 2.0
    jolt_speed: float = 0.1
    push_force: float = 0.8
    push_time: float = 0.3
    stud_fit: bool = True
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)


@dataclass(frozen=True)
class ProgressEvent:
    """What the pipeline reports to a progress callback (the CLI prints it).

    Attributes:
        block: block id.
        cls: block class.
        phase: ``perceive``, ``plan``, a segment name (``approach`` ... ``retreat``), ``done`` or ``failed``.
        sim_time: simulated time of the run so far (s).
        wall_time: wall time of the run so far (s).
        message: details (the failure reason, a timing).
        record: the block's KPI record on ``done`` / ``failed``.
    """

    block: str
    cls: str
    phase: str
    sim_time: float
    wall_time: float
    message: str = ""
    record: BlockRecord | None = None


@dataclass
class RunCounters:
    """What a run counts beside the per-block records (written to ``kpis.json`` under ``extras``).

    Attributes:
        warm_up_s: wall time of the motion planner's warm-up (s).
        false_detections: detections with no true block behind them that became tasks.
        arm_detections: detections dropped because the arm was there.
        back_offs: back-offs after a pick that failed at the block.
        retry_reasons: block id -> why each of its failed attempts failed, in order.
        video: path of the run video, if one was written.
    """

    warm_up_s: float = 0.0
    false_detections: int = 0
    arm_detections: int = 0
    back_offs: int = 0
    retry_reasons: dict[str, list[str]] = field(default_factory=dict)
    video: str | None = None

    def as_extras(self) -> dict[str, Any]:
        """The ``extras`` of ``kpis.json``: the counts that happened (arm detections, back-offs and retry
        reasons only when there were any)."""
        out: dict[str, Any] = {
            "false_detections": self.false_detections,
            "video": self.video,
            "warm_up_s": self.warm_up_s,
        }
        if self.arm_detections:
            out["arm_detections"] = self.arm_detections
        if self.retry_reasons:
            out["retry_reasons"] = {k: list(v) for k, v in self.retry_reasons.items()}
        if self.back_offs:
            out["back_offs"] = self.back_offs
        return out


@dataclass
class _Attempt:
    ok: bool
    reason: str = ""
    retryable: bool = True
    release_time: float = math.nan  # sim time of the release (s)
    motion_time: float = 0.0  # sim s from the start of the approach to the release (or to the failure)
    collisions: int = 0
    phases: dict[str, float] = field(default_factory=dict)
    at_block: bool = False  # it stopped with the gripper at the block (before the transfer)
    opening: float = math.nan  # the grasp's finger opening (m)
    task: Task | None = None  # the option of the task that was planned and executed
    put_down: str = ""  # a regrasp's put-down: the resting pose measured after the release


def _window_stats(recorder: TraceRecorder, t0: float, t1: float) -> tuple[float, float]:
    """Executed joint path length (rad) and smallest sigma_min between sim times t0 and t1."""
    t = np.asarray(recorder.t)
    if t.size == 0:
        return 0.0, math.nan
    m = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if m.sum() < 2:
        return 0.0, math.nan
    q = np.asarray(recorder.q)[m]
    s = np.asarray(recorder.sigma)[m]
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum()), float(s.min())


class _Run:
    """State of one run (the loop of :func:`run_scenario`)."""

    def __init__(
        self,
        scenario: Scenario,
        planner: str,
        perception: str,
        seed: int,
        out_dir: Path | None,
        gui: bool,
        video: bool,
        progress: Callable[[ProgressEvent], None] | None,
        config: PipelineConfig,
    ) -> None:
        from megapick.sim.cell import Cell

        self.t_wall0 = time.perf_counter()
        self.scenario = scenario
        self.spec = get_planner(planner)
        self.perception_mode = perception
        self.seed = int(seed)
        self.out_dir = out_dir
        self.progress = progress
        self.config = config
        self.cell = Cell.from_scenario(
            scenario, seed=self.seed, gui=gui, friction_anchors=config.friction_anchors, stud_fit=config.stud_fit
        )
        self.video = None
        try:
            if video:
                if out_dir is None:
                    raise MegapickError("--video needs an output folder (--out)")
                from megapick.sim.video import VideoRecorder

                width, height = config.video_size
                self.video = VideoRecorder(
                    self.cell,
                    out_dir / "run.mp4",
                    fps=config.video_fps,
                    width=width,
                    height=height,
                    title=f"{scenario.name} | {self.spec.name} | {perception}",
                )
            self.sensing = Perception(perception, self.cell)
            # with the detector, a block placed behind one placed before it (as the camera sees them) is
            # read as part of it and cannot be retried: the order puts such blocks first
            viewpoint = None
            if perception == "detector":
                viewpoint = tuple(float(c) for c in self.cell.camera.spec.position[:2])
            self.tasks = TaskPlanner(scenario, config=TaskPlannerConfig(viewpoint=viewpoint, regrasp=config.regrasp))
            self.motion = MotionPlanner(
                self.spec, scenario.robot, self.cell.static_boxes(), config.motion, seed=self.seed
            )
            self.recorder = TraceRecorder()
            self.executor = Executor(
                self.cell,
                self.motion.robot,
                config.executor,
                self.recorder,
                self.video.on_step if self.video else None,
                stop_limits=self.motion.limits,
            )
        except BaseException:
            self.close()
            raise
        self.records: dict[str, BlockRecord] = {
            bid: BlockRecord(id=bid, cls=cb.cls, start_resting=self._spawn_resting(bid))
            for bid, cb in self.cell.blocks.items()
        }
        self.done: set[str] = set()
        self.final: dict[str, tuple[np.ndarray, float]] = {}  # id -> (target, target yaw)
        # with the detector: the blocks put down and verified, where they were put (obstacles; see _obstacles)
        self.put_down: list[DetectedBlock] = []
        self.failed: dict[str, str] = {}
        self.counters = RunCounters()
        self.faults = FaultInjector(scenario.faults, self.seed)
        self._attempted: set[str] = set()  # blocks that had a first attempt (faults strike first attempts only)
        self._first = False  # the attempt being executed is its block's first
        self._lose_next_frame = False
        self._hide_next: str | None = None
        self._noisy_next: FaultSpec | None = None
        self.clearance: np.ndarray | None = None  # per trace sample, measured at the end (measure_clearance)

    def _perturbed(self, block: DetectedBlock, noise: FaultSpec) -> DetectedBlock:
        """``block`` as a noisy frame reports it: moved a random ``noise.distance`` in a random direction on the
        table and turned by up to ``NOISE_YAW``."""
        d, a = self.faults.uniform(*noise.distance), self.faults.uniform(0.0, 2.0 * math.pi)
        shift = np.array([d * math.cos(a), d * math.sin(a), 0.0])
        turn = self.faults.uniform(-NOISE_YAW, NOISE_YAW)
        moved = np.asarray(block.position, dtype=float) + shift
        return dataclasses.replace(block, position=moved, yaw=block.yaw + turn)

    def _spawn_resting(self, bid: str) -> str:
        """The resting pose of block ``bid`` as spawned (read from the simulator)."""
        cls = self.cell.blocks[bid].cls
        return resting_from_rotation(cls, self.cell.block_pose(bid)[1])[0]

    # --- reporting ----------------------------------------------------------------------------
    def _emit(self, block: str, cls: str, phase: str, message: str = "", record: BlockRecord | None = None) -> None:
        if self.video is not None:
            rec = self.records.get(block)
            self.video.caption(block, cls, phase, rec.detected_class if rec is not None else None)
        if self.progress is not None:
            self.progress(
                ProgressEvent(
                    block=block,
                    cls=cls,
                    phase=phase,
                    sim_time=float(self.cell.sim_time),
                    wall_time=time.perf_counter() - self.t_wall0,
                    message=message,
                    record=record,
                )
            )

    def _fail(self, bid: str, reason: str) -> None:
        rec = self.records[bid]
        rec.fail(reason)
        self.failed[bid] = reason
        log.info("block %s failed: %s", bid, reason)
        self._emit(bid, rec.cls, "failed", reason, rec)

    # --- the loop -----------------------------------------------------------------------------
    def loop(self) -> None:
        self.counters.warm_up_s = self.motion.warm_up()
        attempts: dict[str, int] = {}
        wide: set[str] = set()  # blocks whose pick failed at the block: their retries open wider
        pending_detection: dict[str, float] = {}
        n_tasks = 0
        looks = 0
        while n_tasks < self.config.max_tasks * max(1, len(self.records)):
            sensed = self.sensing.detect()
            if self._lose_next_frame:  # an injected fault: the frame is lost
                sensed.blocks, self._lose_next_frame = [], False
            if self._hide_next is not None:  # an injected fault: one block is missing from the frame
                sensed.blocks = [b for b in sensed.blocks if b.source_id != self._hide_next]
                self._hide_next = None
            if self._noisy_next is not None:  # an injected fault: every pose of the frame is off
                sensed.blocks = [self._perturbed(b, self._noisy_next) for b in sensed.blocks]
                self._noisy_next = None
            reported = list(sensed.blocks)  # what perception saw, for the video's inset
            if self.perception_mode == "detector":
                sensed.blocks, arm = self._off_the_arm(sensed.blocks)
                if arm:
                    log.info("dropped %d detection(s) where the arm is: %s", len(arm), [b.key for b in arm])
                    self.counters.arm_detections += len(arm)
            for b in sensed.blocks:
                if b.source_id in self.records and b.source_id not in self.done and b.source_id not in self.failed:
                    rec = self.records[b.source_id]
                    if rec.detected_class is None:
                        rec.detected_class = b.cls
            for b, reason in self.tasks.unplaceable(sensed.blocks):
                if b.source_id in self.records and b.source_id not in self.done and b.source_id not in self.failed:
                    self._fail(b.source_id, reason)
            q_now = self.cell.arm_state()[0]
            task = self.tasks.next_task(sensed.blocks, q_now, self.done)
            if self.video is not None:
                self._show_camera(sensed, reported, task.block if task is not None else None)
            if task is None:
                if looks < self.config.look_again:
                    looks += 1
                    continue
                break
            looks = 0
            n_tasks += 1
            block: DetectedBlock = task.block
            bid = block.source_id
            if bid not in self.records:
                # a detection with no true block behind it: nothing to move
                self.counters.false_detections += 1
                self.tasks.mark_failed(block, "false detection (no block there)")
                continue
            if bid in self.done or bid in self.failed:
                self.tasks.mark_failed(block, self.failed.get(bid, "already handled"))
                continue
            rec = self.records[bid]
            first = bid not in self._attempted
            if self.faults.strikes(bid, "drop_frame", first):
                self.faults.record("drop_frame", bid, self.cell.sim_time, "the next camera frame is lost")
                self._lose_next_frame = True
                continue
            if self.faults.strikes(bid, "miss_detection", first):
                self.faults.record(
                    "miss_detection", bid, self.cell.sim_time, "the block is missing from the next frame"
                )
                self._hide_next = bid
                continue
            if noisy := self.faults.strikes(bid, "noisy_frame", first):
                lo, hi = noisy.distance
                detail = f"the next frame's poses are off by {lo * 1000:.0f}-{hi * 1000:.0f} mm and up to 4 deg"
                self.faults.record("noisy_frame", bid, self.cell.sim_time, detail)
                self._noisy_next = noisy
                continue
            self._attempted.add(bid)
            self._first = first
            if rec.regrasps >= self.config.max_regrasps:
                final = [t for t in task.options() if t.kind is not TargetKind.REGRASP]
                if not final:
                    reason = (
                        f"still {block.resting} after {rec.regrasps} regrasps (max_regrasps): no carry to its "
                        f"destination is planned from there; next would be: {task.reason}"
                    )
                    self.tasks.mark_failed(block, reason)
                    self._fail(bid, reason)
                    continue
                task = dataclasses.replace(final[0], alternatives=tuple(final[1:]))
            rec.kpi_1_1_detection_s += sensed.wall_s + pending_detection.pop(bid, 0.0)
            rec.phases["perception_render"] = rec.phases.get("perception_render", 0.0) + sensed.render_s
            self._emit(bid, rec.cls, "perceive", f"{sensed.wall_s * 1000:.1f} ms")
            others = self._obstacles(sensed.blocks, block)
            width = min(self.cell.gripper.width(), MAX_OPENING)  # a finger pushed apart can read past its stroke
            q_now = self.cell.arm_state()[0]
            if any(self.motion.touching(q_now, [block, *others], w) for w in (width, 0.0, MAX_OPENING)):
                # the arm rests against a block or the table (after a stop, a block pushed into the fingers), or
                # its fingers would at the opening the next plan sets (they straddle a block): no plan can start
                # there, so it backs off first
                self._back_off(bid, [block, *others], width)
            attempt = self._attempt(bid, block, others, task, self.config.retry_clearance if bid in wide else None)
            self.faults.respond(bid, "the attempt succeeded" if attempt.ok else f"the attempt failed: {attempt.reason}")
            if attempt.ok and attempt.task is not None and attempt.task.kind is TargetKind.REGRASP:
                # put down for a regrasp: the next frame measures where and how it lies, and the task planner
                # plans the rest of its sequence from there
                self.tasks.record_put_down(attempt.task)
                rec.regrasps += 1
                rec.steps.append(f"{attempt.task.describe()}: measured {attempt.put_down}")
                self._emit(bid, rec.cls, "put down", f"{attempt.put_down}, regrasp {rec.regrasps}")
                continue
            if attempt.ok:
                task = attempt.task if attempt.task is not None else task
                rec.steps.append(f"{task.describe()}: {task.reason}")
                rec.brick = task.brick
                rec.stack_level = int(task.stack_level)
                rec.target_position = tuple(float(v) for v in task.target_position)
                rec.target_yaw = float(task.target_yaw)
                self.done.add(bid)
                self.final[bid] = (np.asarray(task.target_position, dtype=float), float(task.target_yaw))
                if self.perception_mode == "detector":
                    self.put_down.append(
                        DetectedBlock(
                            None,
                            block.cls,
                            self.final[bid][0].copy(),
                            self.final[bid][1],
                            "upright",
                            1.0,
                            source_id=bid,
                        )
                    )
                meas = self.executor.measure_placement(
                    bid, task.target_position, task.target_yaw, yaw_symmetry(CATALOG[rec.cls])
                )
                self.tasks.record_placed(task, meas.position, meas.yaw)
                self._emit(bid, rec.cls, "done", f"{rec.kpi_1_2_move_s:.2f} s", rec)
                continue
            if attempt.at_block:
                self._back_off(bid, [block, *others], attempt.opening)
                wide.add(bid)
            attempts[bid] = attempts.get(bid, 0) + 1
            if not attempt.retryable or attempts[bid] > self.config.max_retries:
                self.tasks.mark_failed(block, attempt.reason)
                self._fail(bid, attempt.reason)
                continue
            rec.retries += 1
            self.counters.retry_reasons.setdefault(bid, []).append(attempt.reason)
            self._emit(bid, rec.cls, "retry", attempt.reason)
            log.info("block %s: retry %d after: %s", bid, rec.retries, attempt.reason)

    def _off_the_arm(self, blocks: list[DetectedBlock]) -> tuple[list[DetectedBlock], list[DetectedBlock]]:
        """``blocks`` split into (those clear of the arm, those where the arm is now): where the arm is, no block
        is, so a detection there is the arm itself (a finger read as a block)."""
        arm = self.motion.under_the_arm(self.cell.arm_state()[0], blocks)
        return [b for b in blocks if all(b is not a for a in arm)], arm

    def _show_camera(self, sensed: SensingResult, reported: list[DetectedBlock], handled: DetectedBlock | None) -> None:
        """Hand the perception step's frame and its blocks (the next one to handle flagged) to the video."""
        frame = sensed.frame
        if frame is None:
            return
        scores = self.perception_mode == "detector"
        boxes = detection_boxes(reported, frame.camera, scores=scores, handled=handled)
        self.video.show_camera(frame.rgb, boxes, frame.time, self.perception_mode)

    def _obstacles(self, detected: list[DetectedBlock], block: DetectedBlock) -> list[DetectedBlock]:
        """The blocks the motion for ``block`` must avoid. With the detector, the blocks put down so far
        are taken where the robot put them, and a detection lying on one of them is dropped: right after
        a place the frame is taken with the gripper over the target area, and it hides the targets' blocks
        or is seen as one (a finger was once read as a lying 1x4, a twin-fillet beside it as upside down
        and 24 mm off, and the next place was refused for colliding with them)."""
        if self.perception_mode != "detector":
            return [b for b in detected if b is not block]
        return obstacles_with_memory(detected, block, self.put_down)

    def _back_off(self, bid: str, blocks: list[DetectedBlock], opening: float) -> None:
        """Open the fingers and rise straight up clear of the block after a pick that failed at it: fully open
        where that is clear (a block wedged between the fingers at ``opening`` (m) came up with them), else at
        ``opening``."""
        rec = self.records[bid]
        ex = self.executor
        t0 = self.cell.sim_time
        body = self.cell.blocks[bid].body
        ex.allowed_bodies.add(body)  # the fingers leave the block they were on: not a collision
        q, now = self.cell.arm_state()[0], min(self.cell.gripper.width(), MAX_OPENING)
        rise = self.config.back_off_rise
        wide, why = self.motion.back_off(q, blocks, MAX_OPENING, rise, current=now)
        seg, why = (wide, why) if wide is not None else self.motion.back_off(q, blocks, opening, rise, current=now)
        opened = ex.release(MAX_OPENING if wide is not None else opening)  # a wedged block's pad contacts go
        ex.hold(self.config.drop_settle_time)  # a block that came loose comes to rest before it is looked for
        if seg is None:
            log.info("block %s: no back-off (%s); the next plan starts where the arm is", bid, why)
        else:
            self._emit(bid, rec.cls, "back off", f"{seg.duration:.2f} s")
            # the back-off leaves contact: a touch on the way out must not stop it where it started
            res = ex.run(seg.trajectory, contact_stops=False)
            rec.collisions += res.collisions
            if not res.ok:
                log.info("block %s: back-off: %s", bid, res.reason)
        ex.allowed_bodies.discard(body)
        if not opened.ok:
            log.info("block %s: back-off: %s", bid, opened.reason)
        dt = self.cell.sim_time - t0
        rec.kpi_1_2_motion_s += dt
        rec.phases["back_off"] = rec.phases.get("back_off", 0.0) + dt
        self.counters.back_offs += 1

    def _attempt(
        self, bid: str, block: DetectedBlock, others: list[DetectedBlock], task: Task, clearance: float | None = None
    ) -> _Attempt:
        """Plan the task (its alternatives in turn while none can be planned) and execute the first plan."""
        rec = self.records[bid]
        q_now = self.cell.arm_state()[0]
        self._emit(bid, rec.cls, "plan")
        first: tuple[Task, MotionPlan] | None = None
        plan = None
        for option in task.options():
            plan = self._plan(bid, q_now, block, others, option, clearance)
            if first is None:
                first = (option, plan)
            if plan.ok:
                task = option
                break
            log.info("block %s: %s cannot be planned (%s)", bid, option.describe(), plan.reason)
        assert plan is not None and first is not None
        if not plan.ok:
            task, plan = first
            retryable = not (
                plan.status is MotionStatus.NO_GRASP
                and plan.grasp is not None
                and plan.grasp.status is GraspStatus.NO_PLACE
                and not task.alternatives
            )
            self._emit(bid, rec.cls, "plan", f"failed: {plan.reason}")
            return _Attempt(False, f"planning failed: {plan.reason}", retryable, task=task)
        self._emit(bid, rec.cls, "plan", f"{plan.planning_s:.2f} s, {plan.motion_time:.2f} s of motion")
        t0 = self.cell.sim_time
        result = self._execute(bid, plan, task)
        result.task = task
        rec.kpi_1_2_motion_s += result.motion_time
        rec.collisions += result.collisions
        for k, v in result.phases.items():
            rec.phases[k] = rec.phases.get(k, 0.0) + v
        length, sig = _window_stats(self.recorder, t0, self.cell.sim_time)
        rec.path_length_rad += length
        if not math.isnan(sig):
            rec.min_sigma = sig if math.isnan(rec.min_sigma) else min(rec.min_sigma, sig)
        return result

    def _held_watch(
        self, bid: str, duration: float, held: float
    ) -> tuple[Callable[[float], str | None], Callable[[], None]]:
        """The watch of a transfer, and what to call after it: fingers that close ``slip_width`` further than
        they held the block say it slipped out. A ``slip`` fault strikes here: 40 % into the transfer the block
        loses its friction (given back once it is out of the fingers, and after the transfer in any case)."""
        cell = self.cell
        slip = self.faults.strikes(bid, "slip", self._first)
        friction = cell.block_friction(bid)
        state = {"slipping": False}

        def watch(t: float) -> str | None:
            if slip is not None and not state["slipping"] and t >= 0.4 * duration:
                cell.set_block_friction(bid, 0.0)
                state["slipping"] = True
                self.faults.record("slip", bid, cell.sim_time, "the block lost its grip on the pads mid-transfer")
            w = cell.gripper.width()
            if w < held - self.config.slip_width:
                restore()
                return f"the held block slipped out (the fingers closed to {w * 1000:.0f} mm from {held * 1000:.0f})"
            return None

        def restore() -> None:
            if state["slipping"]:
                cell.set_block_friction(bid, friction)
                state["slipping"] = False

        return watch, restore

    def _look_watch(
        self, bid: str, block: DetectedBlock, duration: float
    ) -> tuple[Callable[[float], str | None], dict[str, bool]]:
        """The watch of an approach: ``look_at`` into it, one fresh frame; the block's class seen more than
        ``look_tolerance`` from where it was planned slows the arm to rest along the approach's path (the reason
        names the distance). Returns the watch and its state (``seen``: it stopped the arm)."""
        state = {"looked": False, "seen": False}
        at = float(self.config.look_at or 0.0) * duration
        planned = np.asarray(block.position, dtype=float)
        rec = self.records[bid]

        def watch(t: float) -> str | None:
            if state["looked"] or t < at:
                return None
            state["looked"] = True
            sensed = self.sensing.detect()
            rec.kpi_1_1_detection_s += sensed.wall_s
            rec.phases["perception_render"] = rec.phases.get("perception_render", 0.0) + sensed.render_s
            found = [b for b in sensed.blocks if b.cls == block.cls]
            if self.perception_mode == "detector":
                found = self._off_the_arm(found)[0]
            seen = [float(np.linalg.norm(np.asarray(b.position, dtype=float) - planned)) for b in found]
            near = min(seen, default=math.inf)
            if near == math.inf or near > SAME_BLOCK:
                return None  # not seen near there (hidden by the arm, misread): the pick goes on as planned
            if near > self.config.look_tolerance:
                state["seen"] = True
                return f"the block is {near * 1000:.1f} mm from where it was planned (a look during the approach)"
            return None

        return watch, state

    def _plan(
        self,
        bid: str,
        q_now: np.ndarray,
        block: DetectedBlock,
        others: list[DetectedBlock],
        task: Task,
        clearance: float | None,
    ) -> MotionPlan:
        """The motion plan of one task option (with the wider opening first when asked, then the usual one)."""
        rec = self.records[bid]
        args: dict[str, Any] = dict(grasps=task.grasps, target_resting=task.place_resting, target_yaws=task.target_yaws)
        target = np.asarray(task.target_position, dtype=float)
        if task.kind is TargetKind.BRICK:
            # the bricks built so far: the build order's grip clears them; the brick is pressed onto its studs
            args.update(
                axes=task.axes,
                grip_height=task.grip_height,
                place_ignored=[o for o in others if self.tasks.is_placed(o)],
            )
            target = target - np.array([0.0, 0.0, self.config.press_depth])
        plan = self.motion.plan(q_now, block, others, target, task.target_yaw, clearance, **args)
        if not plan.ok and clearance is not None:
            log.info("block %s: no plan with the wider opening (%s); the usual one", bid, plan.reason)
            rec.kpi_1_2_planning_s += plan.planning_s
            plan = self.motion.plan(q_now, block, others, target, task.target_yaw, **args)
        rec.kpi_1_2_planning_s += plan.planning_s
        for k, v in plan.timings.items():
            rec.phases[f"plan_{k}"] = rec.phases.get(f"plan_{k}", 0.0) + v
        return plan

    def _knock_over(self, bid: str) -> None:
        """A ``knock_over`` fault: the nearest block within ``KNOCK_RADIUS`` of ``bid`` that still stands on the
        table tips onto a stable face next to its own, about where it stood (``megapick.run.knock_over``; none:
        nothing happens)."""
        cell = self.cell
        here = cell.block_pose(bid)[0]
        poses = {b: cell.block_pose(b) for b in self.records}
        standing = [
            b
            for b in self.records
            if b != bid
            and b not in self.done
            and b not in self.failed
            and float(poses[b][0][2]) < TABLE_TOP_Z + 0.01
            and float(np.hypot(*(poses[b][0][:2] - here[:2]))) <= KNOCK_RADIUS
        ]
        if not standing:
            return
        b = min(standing, key=lambda o: (float(np.hypot(*(poses[o][0][:2] - here[:2]))), o))
        others = [footprint(self.records[o].cls, *poses[o]) for o in self.records if o != b]
        fell = knocked_over_pose(self.records[b].cls, *poses[b], others, table_area(), TABLE_TOP_Z, self.faults.uniform)
        if fell is None:
            log.info("knock_over: %s has no stable pose a quarter turn away that fits where it stands", b)
            return
        position, rotation, resting = fell
        cell.move_block(b, position, rotation)
        self.faults.record("knock_over", b, cell.sim_time, f"knocked over as the arm approached {bid}: {resting}")

    def _execute(self, bid: str, plan: MotionPlan, task: Task) -> _Attempt:
        """Run the plan's segments in the cell, verifying the grasp and the placement."""
        ex = self.executor
        cell = self.cell
        rec = self.records[bid]
        body = cell.blocks[bid].body
        sym = yaw_symmetry(CATALOG[rec.cls])
        tol = self.scenario.tolerances
        force = float(self.scenario.robot.gripper_force)
        width = plan.grasp.pick.candidate.width
        t_start = cell.sim_time
        out = _Attempt(False, opening=plan.grasp.pick.candidate.opening)
        snap: dict[str, Any] = {}

        def stop(reason: str, retryable: bool = True) -> _Attempt:
            out.ok, out.reason, out.retryable = False, reason, retryable
            out.motion_time = cell.sim_time - t_start if math.isnan(out.release_time) else out.release_time - t_start
            ex.allowed_bodies.discard(body)
            ex.event(bid, "end")
            return out

        for seg in plan.segments:
            phase = seg.stage.value
            ex.event(bid, phase)
            self._emit(bid, rec.cls, phase, f"{seg.duration:.2f} s" if seg.trajectory is not None else "")
            ts = cell.sim_time
            res: StepResult
            look = {"seen": False}  # a look during the approach that stopped the arm
            if seg.stage is Stage.APPROACH and (nudge := self.faults.strikes(bid, "nudge", self._first)):
                d, a = self.faults.uniform(*nudge.distance), self.faults.uniform(0.0, 2.0 * math.pi)
                cell.shift_block(bid, (d * math.cos(a), d * math.sin(a)))
                self.faults.record(
                    "nudge", bid, cell.sim_time, f"pushed {d * 1000:.1f} mm at {math.degrees(a):.0f} deg"
                )
            if seg.stage is Stage.APPROACH and self.faults.strikes(bid, "knock_over", self._first):
                self._knock_over(bid)
            if seg.trajectory is None and seg.gripper is GripperAction.CLOSE:
                ex.allowed_bodies.add(body)
                if weak := self.faults.strikes(bid, "weak_grasp", self._first):  # the fingers stop short
                    detail = f"the fingers stopped {weak.gap * 1000:.1f} mm short of the block"
                    self.faults.record("weak_grasp", bid, cell.sim_time, detail)
                    res = ex.open_gripper(min(width + weak.gap, MAX_OPENING))
                else:
                    res = ex.close_gripper(force, expected_width=width)
                p, _ = cell.block_pose(bid)
                snap = {
                    "z": float(p[2]),
                    "tcp_z": float(cell.tcp_pose()[2, 3]),
                    "T": ex.block_in_tcp(bid),
                    "width": cell.gripper.width(),
                }
            elif seg.trajectory is None and seg.gripper is GripperAction.OPEN:
                res = ex.release(seg.opening)
                out.release_time = cell.sim_time
            else:
                if seg.gripper is GripperAction.OPEN:
                    cell.gripper.open(seg.opening)  # the fingers open while the arm moves
                watch, restore = (None, None)
                if seg.stage is Stage.TRANSFER:
                    watch, restore = self._held_watch(bid, seg.duration, snap["width"])
                elif seg.stage is Stage.APPROACH and self.config.look_at is not None:
                    watch, look = self._look_watch(bid, task.block, seg.duration)
                on_path = seg.stage is Stage.APPROACH  # a look's stop keeps to the approach's proven path
                res = ex.run(seg.trajectory, settle=seg.settle, watch=watch, watch_stops_on_path=on_path)
                if restore is not None:
                    restore()
                if res.status is StepStatus.STOPPED:  # let go of what is left in the fingers, and let it settle
                    ex.open_gripper(plan.grasp.pick.candidate.opening)
                    ex.hold(self.config.drop_settle_time)
            out.phases[phase] = out.phases.get(phase, 0.0) + (cell.sim_time - ts)
            out.collisions += res.collisions
            # after a stop the dropped block may lie right below the fingers: back off before the retry (not
            # after a look that stopped the approach in the air)
            out.at_block = seg.stage.at_block or (res.status is StepStatus.STOPPED and not look["seen"])
            if not res.ok:
                return stop(f"{phase}: {res.reason}")
            if seg.stage is Stage.APPROACH and seg.settle:  # the approach opens the fingers
                wait = ex.open_gripper(seg.opening)  # usually done already
                if not wait.ok:
                    return stop(f"approach: {wait.reason}")
            if seg.stage is Stage.LIFT:
                held = ex.verify_held(bid, snap["z"], snap["tcp_z"], snap["T"])
                if not held.ok:
                    return stop(f"lift: {held.reason}")
                out.at_block = False
        ex.allowed_bodies.discard(body)
        ex.event(bid, "end")
        ex.hold(self.config.executor.release_settle_time)
        out.motion_time = out.release_time - t_start
        if task.kind is TargetKind.REGRASP:
            p, R = cell.block_pose(bid)
            out.put_down = resting_from_rotation(rec.cls, R)[0]
            if float(p[2]) > TABLE_TOP_Z + 0.1:
                return stop("put down: the block came up with the fingers")
            out.ok = True
            return out
        if task.kind is TargetKind.BRICK:
            c = self.config
            placed, meas = ex.verify_placed(
                bid, task.target_position, task.target_yaw, sym, c.seat_position, c.seat_yaw, c.seat_height
            )
        else:
            placed, meas = ex.verify_placed(bid, task.target_position, task.target_yaw, sym, tol.position, tol.yaw)
        rec.placement_error_m = meas.position_error
        rec.yaw_error_rad = meas.yaw_error
        rec.final_position = tuple(float(v) for v in meas.position)
        rec.final_yaw = meas.yaw
        if not placed.ok:
            return stop(f"release: {placed.reason}")
        out.ok = True
        return out

    # --- the end ------------------------------------------------------------------------------
    def finish(self) -> RunRecord:
        sym = {bid: yaw_symmetry(CATALOG[r.cls]) for bid, r in self.records.items()}
        tol = self.scenario.tolerances
        design = self.scenario.construction
        if design is not None:
            self.executor.hold(self.config.stand_time)  # the structure stands before it is measured
        c = self.config
        for bid, rec in self.records.items():
            if bid in self.done:
                target, yaw = self.final[bid]
                m = self.executor.measure_placement(bid, target, yaw, sym[bid])
                rec.placement_error_m, rec.yaw_error_rad = m.position_error, m.yaw_error
                rec.final_position, rec.final_yaw = tuple(float(v) for v in m.position), m.yaw
                if rec.brick is not None:
                    limits = (c.seat_position, c.seat_yaw, c.seat_height)
                else:
                    limits = (tol.position, tol.yaw, 0.01)
                if m.position_error > limits[0] or m.yaw_error > limits[1] or abs(m.z_error) > limits[2]:
                    rec.fail(
                        f"moved after placement: {m.position_error * 1000:.1f} mm, "
                        f"yaw {math.degrees(m.yaw_error):.1f} deg off"
                    )
                else:
                    rec.success = True
            elif bid not in self.failed:
                retried = self.counters.retry_reasons.get(bid)
                if design is not None and not self._needed(rec.cls):
                    rec.spare = True  # the design needs no more bricks of its class: not a failure
                    continue
                if design is not None and self.tasks.next_brick() is not None and not retried:
                    nxt = self.tasks.next_brick()
                    rec.fail(f"not moved: the build stopped before brick {nxt} (no block of its class could build it)")
                    continue
                lost = self.cell.block_pose(bid)[0]
                if float(lost[2]) < TABLE_TOP_Z - OFF_TABLE_DROP:  # what the camera cannot see, the cell knows
                    where = f"({lost[0]:.2f}, {lost[1]:.2f}), {TABLE_TOP_Z - float(lost[2]):.2f} m below its top"
                    after = f" after: {retried[-1]}" if retried else ""
                    reason = f"not detected again: the block fell off the table (it lies at {where}){after}"
                elif rec.detected_class is None:
                    reason = "never detected"
                elif retried:
                    # the retry never came: after the last attempt no task was given for the block (it was
                    # not detected again, or not as a block to move)
                    reason = f"no retry was possible (not detected again as a block to move) after: {retried[-1]}"
                else:
                    reason = "not moved (no task was given for it)"
                rec.fail(reason)
        run = RunRecord(
            scenario=self.scenario.name,
            planner=self.spec.name,
            perception=self.perception_mode,
            seed=self.seed,
            blocks_total=len(self.records) if design is None else len(design),
            sim_time_s=float(self.cell.sim_time),
            wall_time_s=time.perf_counter() - self.t_wall0,
            blocks=list(self.records.values()),
            extras=self.counters.as_extras(),
        )
        if self.scenario.faults:
            run.extras["faults"] = self.faults.finish({bid for bid, r in self.records.items() if r.success})
        if self.spec.optimize:
            run.extras["trajopt"] = trajopt_summary(self.motion.strategy.optimized)
        run.extras["collisions"] = [
            {"t": round(t, 3), "link": link, "with": other} for t, link, other in self.executor.collision_log
        ]
        if design is not None:
            run.construction = self._check_construction()
            if self.out_dir is not None:
                self._picture(run)
        return run

    def measure_clearance(self) -> None:
        """The arm's distance to the table, ledge and wall at every trace sample, and each block's smallest over
        its free moves (see :mod:`megapick.run.clearance`); after :meth:`finish`, on the records it returned."""
        t, q, _, _ = self.recorder.arrays()
        self.clearance = static_clearance(self.motion.robot, self.cell.static_boxes(), q)
        for bid, windows in free_move_windows(self.recorder.events, float(self.cell.sim_time)).items():
            rec = self.records.get(bid)
            if rec is None:
                continue
            inside = free_move_mask(t, windows)
            if inside.any():
                rec.min_clearance_m = float(self.clearance[inside].min())

    def _picture(self, run: RunRecord) -> None:
        """``construction.png`` in the output folder: the design beside the built structure."""
        from megapick.sim.construction_view import render_built, render_design, side_by_side

        design = self.scenario.construction
        assert design is not None and run.construction is not None and self.out_dir is not None
        c = run.construction
        built = render_built(self.cell, design)
        wanted = render_design(design, self.scenario.camera)
        state = "standing" if c["standing"] else "not standing"
        title = f"built: {c['bricks_placed']} / {c['bricks_total']} bricks, {state}"
        footer = (
            f"{self.scenario.name}, seed {self.seed}, {self.perception_mode}, {self.spec.name}; "
            f"{time.strftime('%Y-%m-%d')}"
        )
        image = side_by_side([(wanted, f"design: {design.name}"), (built, title)], footer)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        path = self.out_dir / "construction.png"
        cv2.imwrite(str(path), image[..., ::-1])
        c["picture"] = path.name

    def _needed(self, cls: str) -> bool:
        """Whether the construction still has an unbuilt brick of class ``cls``."""
        design = self.scenario.construction
        assert design is not None
        built = set(self.tasks.built)
        return any(b.cls == cls and b.id not in built for b in design.bricks)

    def _check_construction(self) -> dict[str, Any]:
        """The built structure against its design: every brick's pose error after it stood ``stand_time``, and
        again after a sideways jolt of the table along x and then y (``Cell.jolt``)."""
        design = self.scenario.construction
        assert design is not None
        c = self.config
        block_of = {rec.brick: bid for bid, rec in self.records.items() if rec.brick is not None and bid in self.done}

        def measure(shift: tuple[np.ndarray, float] | None = None) -> dict[str, dict[str, float]]:
            """Pose errors of the built bricks against the design, the design moved by ``shift`` ((2,) xy
            offset about the structure's centre and a turn, rad) when given."""
            out = {}
            for b in design.bricks:
                bid = block_of.get(b.id)
                if bid is None:
                    continue
                pos, yaw = design.pose(b)
                if shift is not None:
                    (centre, offset), turn = shift
                    pos = pos.copy()
                    pos[:2] = centre + offset + rot_z(turn)[:2, :2] @ (pos[:2] - centre)
                    yaw = yaw + turn
                m = self.executor.measure_placement(bid, pos, yaw, yaw_symmetry(CATALOG[b.cls]))
                out[b.id] = {
                    "position_error_m": m.position_error,
                    "yaw_error_rad": m.yaw_error,
                    "z_error_m": m.z_error,
                }
            return out

        def seated(errors: dict[str, dict[str, float]]) -> bool:
            return len(errors) == len(design) and all(
                e["position_error_m"] <= c.seat_position
                and e["yaw_error_rad"] <= c.seat_yaw
                and abs(e["z_error_m"]) <= c.seat_height
                for e in errors.values()
            )

        standing = measure()
        bodies = [self.cell.blocks[bid].body for bid in block_of.values()]
        for direction in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
            if bodies:
                self.cell.jolt(np.asarray(direction) * c.jolt_speed, bodies=bodies)
        # the jolt may slide the structure on the table as a whole (brick on brick grips harder than brick on
        # table): it is judged by each brick's pose against the design moved with the structure (the rigid
        # motion that fits the built bricks best, least squares), and the slide is reported apart
        slide = _rigid_fit(
            np.array([design.pose(design.brick(k))[0][:2] for k in block_of]),
            np.array([self.cell.block_pose(bid)[0][:2] for bid in block_of.values()]),
        )
        jolted = measure(slide)
        pushed: dict[str, float] = {}
        for b in design.bricks:
            bid = block_of.get(b.id)
            if bid is None or b.level == 0:
                continue
            body = self.cell.blocks[bid].body
            start = self.cell.block_pose(bid)[0]
            yaw = design.pose(b)[1]  # along the brick's long side: across a wall one stud thick it would tip over
            along = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
            self.cell.push(body, along * c.push_force, c.push_time)
            self.executor.hold(0.2)
            pushed[b.id] = float(np.linalg.norm(self.cell.block_pose(bid)[0][:2] - start[:2]))
        build = self.tasks.build
        assert build is not None
        rows = []
        for b in design.bricks:
            row: dict[str, Any] = {"id": b.id, "class": b.cls, "level": b.level, "block": block_of.get(b.id)}
            row.update(standing.get(b.id, {"position_error_m": None, "yaw_error_rad": None, "z_error_m": None}))
            row["after_jolt"] = jolted.get(b.id)
            row["push_moved_m"] = pushed.get(b.id)
            rows.append(row)
        complete = len(block_of) == len(design)
        held = complete and all(v <= c.seat_position for v in pushed.values())
        return {
            "ok": complete and seated(standing) and seated(jolted),
            "design": design.name,
            "source": design.source,
            "bricks_total": len(design),
            "bricks_placed": len(block_of),
            "complete": complete,
            "standing": seated(standing),
            "standing_after_jolt": seated(jolted),
            "stand_time_s": c.stand_time,
            "jolt_speed_m_s": c.jolt_speed,
            "jolt_slide_m": float(np.linalg.norm(slide[0][1])),
            "jolt_turn_rad": float(slide[1]),
            "push_force_n": c.push_force,
            "push_worst_m": max(pushed.values(), default=0.0),
            "holds_under_push": held,
            "build_order": [s.brick.id for s in build.steps],
            "build_order_problem": build.problem,
            "build_order_s": build.planning_s,
            "built_order": list(self.tasks.built),
            "bricks": rows,
        }

    def close(self) -> None:
        if self.video is not None:
            try:
                self.counters.video = str(self.video.close())
            except Exception as exc:  # noqa: BLE001 - a broken video must not lose the KPIs
                log.warning("video could not be finished: %s", exc)
            self.video = None
        self.cell.close()


def _rigid_fit(a: np.ndarray, b: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], float]:
    """The planar rigid motion that maps points ``a`` (n, 2) onto ``b`` best (least squares): ((centre of ``a``,
    offset (2,)), turn (rad)), with ``b ~ centre + offset + R(turn) (a - centre)``; no points: no motion."""
    if len(a) == 0:
        return (np.zeros(2), np.zeros(2)), 0.0
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, v = a - ca, b - cb
    turn = math.atan2(float(np.sum(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])), float(np.sum(u * v))) if len(a) > 1 else 0.0
    return (ca, cb - ca), turn


def run_traced(
    scenario: Scenario,
    *,
    planner: str | None = None,
    perception: str | None = None,
    seed: int | None = None,
    out_dir: str | Path | None = None,
    gui: bool = False,
    video: bool = False,
    progress: Callable[[ProgressEvent], None] | None = None,
    config: PipelineConfig | None = None,
) -> tuple[RunRecord, RunTraces]:
    """Run a scenario end to end and record its KPIs and traces (``kpis.json`` into ``out_dir`` if given).

    Args:
        scenario: a ``megapick.model.scenario.Scenario``.
        planner: planner name (``megapick.task.transfer_planners.PLANNERS``); default the scenario's.
        perception: ``"oracle"`` or ``"detector"``; default the scenario's.
        seed: layout and planning seed; default the scenario's.
        out_dir: folder for ``kpis.json`` (and ``run.mp4``); nothing is written if ``None``.
        gui: show pybullet's viewer.
        video: record ``out_dir/run.mp4`` from the overview camera.
        progress: called with a :class:`ProgressEvent` at every phase of every block.
        config: pipeline settings.

    Returns:
        The run's KPI record (``record.success`` is true only when every block was measured at its target)
        and its joint traces (what :func:`megapick.eval.report.write_report` plots).

    Raises:
        MegapickError: unknown planner or perception mode, or a cell that cannot be built.
    """
    planner = planner or scenario.planner
    perception = perception or scenario.perception
    seed = int(scenario.seed if seed is None else seed)
    get_planner(planner)
    out = Path(out_dir) if out_dir is not None else None
    config = config or PipelineConfig()
    run = _Run(scenario, planner, perception, seed, out, gui, video, progress, config)
    try:
        run.loop()
        record = run.finish()
        run.measure_clearance()
    finally:
        run.close()
    record.extras["video"] = run.counters.video
    record.wall_time_s = time.perf_counter() - run.t_wall0
    traces = dataclasses.replace(run.recorder.traces(), clearance=run.clearance)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        record.to_json(out / "kpis.json")
    return record, traces


def run_scenario(scenario: Scenario, **kwargs: Any) -> RunRecord:
    """:func:`run_traced` without the traces: the run's KPI record (same arguments)."""
    return run_traced(scenario, **kwargs)[0]
