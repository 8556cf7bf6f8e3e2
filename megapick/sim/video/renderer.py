"""The video's renderer: a process of its own that turns the recorder's messages into an MP4.

It builds a second, render-only cell (same static bodies, blocks and robot; TinyRenderer, no
physics stepped) and, for every :class:`StateSample`, poses it as the simulation was, composes
the frame (the scene of :mod:`~megapick.sim.video.scene`, the robot drawn by
:mod:`~megapick.sim.video.robot_drawing`, the text and inset of :mod:`~megapick.sim.video.overlay`)
and hands it to the encoder. Running beside the simulation, it keeps the run's own process
free of rendering.

The process is a fresh interpreter (``python -m megapick.sim.video.renderer STREAM_FD ANSWER_FD``,
:func:`run_renderer`), started by the recorder with the two pipe ends passed down. A fork would start
sooner (no imports: about 0.3 s of CPU, the cell's modules; ``trimesh`` is not among them, since the
block meshes come from the cache), but a fork of a process whose threads (torch's, OpenCV's) held locks
at that moment deadlocks on them in the child.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import pickle
import signal
import sys
import time
from collections.abc import Iterator
from typing import Any, BinaryIO

import cv2
import numpy as np
import pybullet as p

from megapick.sim.cell import Cell
from megapick.sim.video.encoder import Mp4Writer
from megapick.sim.video.messages import (
    CameraView,
    Caption,
    StateSample,
    VideoSetup,
    VideoStatus,
    VideoSummary,
)
from megapick.sim.video.overlay import CaptionPanel, camera_inset, paste_inset
from megapick.sim.video.robot_drawing import RobotPainter, hide_from_pybullet, robot_facets
from megapick.sim.video.scene import VideoScene

log = logging.getLogger(__name__)


class FrameComposer:
    """Builds the video's frames from the simulator's state.

    Args:
        setup: the recording's set-up (size, title, camera spec, blocks and their poses, joints).
    """

    def __init__(self, setup: VideoSetup) -> None:
        self.setup = setup
        self.cell = Cell(camera=dataclasses.replace(setup.camera, renderer="tiny"))
        try:
            for placement in setup.blocks:
                self.cell.add_block(placement)
            self.camera = self.cell.overview_camera(setup.width, setup.height).model
            self.painter = RobotPainter(robot_facets(self.cell.client, self.cell.robot), self.camera)
            hide_from_pybullet(self.cell.client, self.cell.robot)
            self._set_joints(setup.joints)
            self.scene = VideoScene(self.cell, self.camera, setup.block_poses)
        except BaseException:
            self.cell.close()
            raise
        self.caption: Caption | None = None
        self.inset: np.ndarray | None = None
        self._panel = CaptionPanel(setup.width)

    def _set_joints(self, joints: tuple[float, ...]) -> None:
        for j, q in enumerate(joints):
            p.resetJointState(self.cell.robot, j, q, physicsClientId=self.cell.client)

    def show_camera(self, view: CameraView) -> None:
        """Use this camera view for the inset from now on."""
        self.inset = camera_inset(view)

    def frame(self, sample: StateSample) -> np.ndarray:
        """The frame (H, W, 3) uint8 RGB of a state."""
        self._set_joints(sample.joints)
        self.scene.update(sample.block_poses)
        rgb, depth = self.scene.compose()
        self.painter.paint(rgb, depth, self.painter.link_poses(self.cell.client, self.cell.robot))
        self._panel.draw(rgb, self.setup.title, self.caption, sample.time)
        if self.inset is not None:
            paste_inset(rgb, self.inset)
        return rgb

    def close(self) -> None:
        self.cell.close()


def _messages(stream: BinaryIO) -> Iterator[Any]:
    """The recorder's messages, up to the end mark (``None``) or the end of the stream (the recorder is gone)."""
    while True:
        try:
            message = pickle.load(stream)
        except EOFError:
            log.warning("the recorder's stream ended without the end mark: the video ends here")
            return
        if message is None:
            return
        yield message


def serve(stream: BinaryIO, answer: BinaryIO) -> VideoSummary:
    """Write the video from the recorder's messages; the renderer process's work.

    Reads a :class:`VideoSetup`, then :class:`StateSample`, :class:`Caption` and :class:`CameraView`
    messages up to ``None``. Writes one :class:`VideoSummary` to ``answer`` as soon as the file is
    finished (before the render cell is torn down), also when something failed (its reason then
    names it); after a failure the messages are still read to the end, so that the recorder never
    waits on a full pipe.

    Args:
        stream: pickled messages.
        answer: where the pickled summary goes.

    Returns:
        The summary.
    """
    cv2.setNumThreads(1)
    render_s = 0.0
    writer: Mp4Writer | None = None
    composer: FrameComposer | None = None
    messages = _messages(stream)
    reason = ""
    try:
        setup = next(messages)
        t0 = time.perf_counter()
        composer = FrameComposer(setup)
        writer = Mp4Writer(setup.path, setup.width, setup.height, setup.fps)
        render_s += time.perf_counter() - t0
        for message in messages:
            if isinstance(message, StateSample):
                t0 = time.perf_counter()
                rgb = composer.frame(message)
                render_s += time.perf_counter() - t0
                writer.write(rgb, message.repeat)
            elif isinstance(message, Caption):
                composer.caption = message
            elif isinstance(message, CameraView):
                composer.show_camera(message)
        writer.close()
    except Exception as exc:  # noqa: BLE001 - reported to the recorder, which keeps the run going
        reason = f"{type(exc).__name__}: {exc}"
        log.debug("video renderer failed", exc_info=True)
    summary = VideoSummary(
        status=VideoStatus.FAILED if reason else VideoStatus.WRITTEN,
        frames=writer.frames if writer is not None else 0,
        render_s=render_s,
        encode_s=writer.encode_s if writer is not None else 0.0,
        reason=reason,
    )
    pickle.dump(summary, answer)
    answer.flush()
    for _ in messages:  # the rest, after a failure
        pass
    if composer is not None:
        composer.close()
    return summary


def run_renderer(stream_fd: int, answer_fd: int, foreign_fds: tuple[int, ...]) -> None:
    """Entry of the renderer process: serve the message pipe.

    Args:
        stream_fd: read end of the message pipe.
        answer_fd: write end of the summary pipe.
        foreign_fds: the recorder's ends of both pipes, closed here (the stream ends when the
            recorder closes its end, so no other copy of that end may stay open).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the run, whose close() then finishes the video
    for fd in foreign_fds:
        os.close(fd)
    with os.fdopen(stream_fd, "rb") as stream, os.fdopen(answer_fd, "wb") as answer:
        serve(stream, answer)


if __name__ == "__main__":
    run_renderer(int(sys.argv[1]), int(sys.argv[2]), ())
