"""Records a run as an MP4 while the simulation goes on, rendering in a process of its own.

In the simulation's process the recorder only reads the state at every frame time (every
``1 / fps`` of simulated time: the robot's joint positions and the blocks' poses, some tens of
microseconds) and queues it, with the run's phase captions and the perception step's camera
frames, for the renderer (:mod:`megapick.sim.video.renderer`), which poses a render-only copy of
the cell the same way, composes and encodes the frames. The video shows the simulator's states,
one per frame time; :meth:`VideoRecorder.close` waits until the file is finished.

The renderer is a separate Python process (see :mod:`megapick.sim.video.renderer` for why and what
it leaves alone); the messages go to it through a pipe as a pickle stream, written by a thread
of the recorder so that the simulation never waits on the pipe, and its summary comes back on a
pipe of its own.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import pickle
import queue
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any, BinaryIO

import cv2
import numpy as np
import pybullet as p

from megapick.errors import MegapickError
from megapick.sim.video.messages import (
    CameraView,
    Caption,
    InsetBox,
    Pose,
    StateSample,
    VideoSetup,
    VideoStatus,
    VideoSummary,
)
from megapick.sim.video.overlay import inset_width

log = logging.getLogger(__name__)

_FRAME_EPS = 1e-6  # frames: a step that ends within this of a frame time reaches it


class VideoRecorder:
    """Records the cell into an MP4 while the simulation runs.

    Args:
        cell: the simulated ``megapick.sim.cell.Cell``; its robot and the blocks it holds now are
            what the video follows (blocks added later are not in it).
        path: output file (``.mp4``); its folder is created.
        fps: frames per simulated second (the video plays in real time).
        width: frame width (px), a multiple of 16.
        height: frame height (px), a multiple of 16.
        title: a line naming the run, drawn on every frame.

    Use ``recorder.on_step(cell)`` after every simulation step (the executor's ``on_step`` hook),
    :meth:`caption` when the run enters a phase, :meth:`show_camera` with every camera frame
    perception uses, and :meth:`close` at the end.

    Raises:
        MegapickError: a frame rate or size out of range, or a renderer that cannot be started.
    """

    def __init__(
        self,
        cell: Any,
        path: str | Path,
        *,
        fps: float = 30.0,
        width: int = 1280,
        height: int = 720,
        title: str = "",
    ) -> None:
        if not fps > 0 or width <= 0 or height <= 0 or width % 16 or height % 16:
            raise MegapickError(
                f"video needs fps > 0 and a size in multiples of 16 px, got {fps} fps, {width}x{height}"
            )
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = float(fps)
        self.width, self.height = int(width), int(height)
        self.frames = 0  # frames written (known after close)
        self.render_s = 0.0  # wall time the renderer spent on the frames (known after close)
        self._block_ids = tuple(cell.blocks)
        self._joint_ids = list(range(p.getNumJoints(cell.robot, physicsClientId=cell.client)))
        joints, poses = self._state(cell)
        setup = VideoSetup(
            path=self.path,
            fps=self.fps,
            width=self.width,
            height=self.height,
            title=title,
            camera=cell.camera.spec,
            blocks=tuple(blk.placement for blk in cell.blocks.values()),
            block_poses=poses,
            joints=joints,
        )
        self._process, stream, self._answer = _start_renderer()
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._feeder = threading.Thread(
            target=_feed, args=(self._queue, stream), name="megapick-video-feed", daemon=True
        )
        self._feeder.start()
        self._t0: float | None = None
        self._due = 0  # frame times handed to the renderer so far
        self._stopped = ""  # why nothing more is sent (the renderer ended early)
        self._summary: VideoSummary | None = None
        self._send(setup)

    # --- the run's side -------------------------------------------------------------------------
    def on_step(self, cell: Any) -> None:
        """Queue the cell's state when the simulation reached the next frame time (or several).

        Raises:
            MegapickError: the recorder is closed.
        """
        self._check_open()
        t = float(cell.sim_time)
        if self._t0 is None:
            self._t0 = t
        due = int(math.floor((t - self._t0) * self.fps + _FRAME_EPS)) + 1
        if due > self._due:
            joints, poses = self._state(cell)
            self._send(StateSample(time=t, repeat=due - self._due, joints=joints, block_poses=poses))
            self._due = due

    def add_frame(self, cell: Any) -> None:
        """Queue one frame of the cell's state now, whatever the frame clock says."""
        if self._t0 is None:
            self._t0 = float(cell.sim_time)
        joints, poses = self._state(cell)
        self._send(StateSample(time=float(cell.sim_time), repeat=1, joints=joints, block_poses=poses))
        self._due += 1

    def caption(self, block: str, cls: str, phase: str, detected_cls: str | None = None) -> None:
        """Show what the run is doing from the next frame on (see :class:`~megapick.sim.video.messages.Caption`)."""
        self._send(Caption(block=block, cls=cls, phase=phase, detected_cls=detected_cls))

    def show_camera(self, rgb: np.ndarray, boxes: Sequence[InsetBox], time: float, label: str) -> None:
        """Show a camera frame in the inset from the next frame on.

        Args:
            rgb: (h, w, 3) uint8 RGB frame of the RGB-D camera.
            boxes: boxes in the pixels of ``rgb`` (the blocks perception reported).
            time: simulated time of the frame (s).
            label: what the boxes are (``"oracle"``, ``"detector"``).
        """
        h, w = rgb.shape[:2]
        width = inset_width(self.width)
        scale = width / w
        small = cv2.resize(np.ascontiguousarray(rgb[..., :3]), (width, max(1, round(h * scale))), cv2.INTER_AREA)
        scaled = tuple(
            InsetBox(box=tuple(c * scale for c in b.box), label=b.label, handled=b.handled)  # type: ignore[arg-type]
            for b in boxes
        )
        self._send(CameraView(rgb=small, boxes=scaled, time=float(time), label=label))

    def close(self) -> Path:
        """Wait until the renderer has written the file; returns its path.

        Raises:
            MegapickError: the renderer failed (the reason is in the message).
        """
        if self._summary is None:
            self._queue.put(None)
            self._feeder.join()
            self._summary = _summary_of(self._answer)
            self._answer.close()
            self._process.wait()
            self.frames, self.render_s = self._summary.frames, self._summary.render_s
            log.info(
                "video: %d frames, %.1f s rendering, %.1f s encoding -> %s",
                self._summary.frames,
                self._summary.render_s,
                self._summary.encode_s,
                self.path,
            )
        if self._summary.status is not VideoStatus.WRITTEN:
            raise MegapickError(f"the video {self.path} could not be written: {self._summary.reason}")
        return self.path

    # --- internals ------------------------------------------------------------------------------
    def _state(self, cell: Any) -> tuple[tuple[float, ...], dict[str, Pose]]:
        """The robot's joint positions and the followed blocks' poses (pybullet base poses)."""
        c = cell.client
        joints = tuple(float(s[0]) for s in p.getJointStates(cell.robot, self._joint_ids, physicsClientId=c))
        poses: dict[str, Pose] = {}
        for block_id in self._block_ids:
            blk = cell.blocks.get(block_id)
            if blk is not None:
                pos, orn = p.getBasePositionAndOrientation(blk.body, physicsClientId=c)
                poses[block_id] = (tuple(pos), tuple(orn))  # type: ignore[assignment]
        return joints, poses

    def _check_open(self) -> None:
        if self._summary is not None:
            raise MegapickError(f"the video {self.path} is closed")

    def _send(self, message: Any) -> None:
        self._check_open()
        if self._stopped:
            return
        if self._process.poll() is not None:
            self._stopped = f"the renderer process ended (exit code {self._process.returncode})"
            log.warning("video %s: %s; the run goes on without it", self.path, self._stopped)
            return
        self._queue.put(message)


def _start_renderer() -> tuple[subprocess.Popen, BinaryIO, BinaryIO]:
    """Start the renderer (a fresh interpreter: ``python -m megapick.sim.video.renderer``); returns its process,
    the write end of its message pipe and the read end of its summary pipe.

    A fresh interpreter, not a fork: a fork of a process whose threads (torch's, OpenCV's) held locks at the
    fork deadlocks on them in the child.
    """
    stream_r, stream_w = os.pipe()
    answer_r, answer_w = os.pipe()
    try:
        process = subprocess.Popen(
            [sys.executable, "-m", "megapick.sim.video.renderer", str(stream_r), str(answer_w)],
            pass_fds=(stream_r, answer_w),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            # a process group of its own (setsid): Linux's autogroup scheduling then shares the CPU between the run
            # and its renderer when other jobs keep the cores busy, instead of the renderer taking the run's share
            start_new_session=True,
        )
    except OSError as exc:
        for fd in (stream_r, stream_w, answer_r, answer_w):
            os.close(fd)
        raise MegapickError(f"the video renderer could not be started: {exc}") from exc
    finally:
        with contextlib.suppress(OSError):
            os.close(stream_r)
            os.close(answer_w)
    return process, os.fdopen(stream_w, "wb"), os.fdopen(answer_r, "rb")


def _feed(messages: queue.SimpleQueue, stream: BinaryIO) -> None:
    """Pickle the queued messages into the renderer's message pipe up to ``None`` (sent too), then close it."""
    try:
        while (message := messages.get()) is not None:
            pickle.dump(message, stream, protocol=pickle.HIGHEST_PROTOCOL)
            stream.flush()
        pickle.dump(None, stream)
        stream.flush()
    except OSError as exc:  # the renderer is gone (a broken pipe); close() reports it
        log.debug("video feed stopped: %s", exc)
        while messages.get() is not None:
            pass
    finally:
        with contextlib.suppress(OSError):  # what a broken pipe still holds is lost anyway
            stream.close()


def _summary_of(answer: BinaryIO) -> VideoSummary:
    """The renderer's summary, read as soon as it comes (a failure when its process ended without one)."""
    try:
        return pickle.load(answer)
    except EOFError:
        return VideoSummary(status=VideoStatus.FAILED, reason="the renderer process ended without a summary")
