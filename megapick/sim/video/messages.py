"""What the recorder hands the renderer process, and the summary the renderer hands back.

The recorder (in the process that runs the simulation) sends a :class:`VideoSetup` once, then, in
order, a :class:`StateSample` at every frame time, a :class:`Caption` whenever the run enters a
new phase and a :class:`CameraView` whenever perception takes a camera frame; ``None`` marks the
end. The renderer answers with one :class:`VideoSummary`.

Poses are pybullet's base poses as it reports them: the position (3,) of the body's inertial
frame and its orientation as a quaternion (x, y, z, w); the renderer hands them back to
pybullet unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from megapick.model.scenario import BlockPlacement, CameraSpec

Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]


@dataclass(frozen=True)
class VideoSetup:
    """Everything the renderer needs before the first frame.

    Attributes:
        path: the MP4 file to write.
        fps: frames per simulated second.
        width: frame width (px).
        height: frame height (px).
        title: a line naming the run (scenario, planner, perception), drawn on every frame.
        camera: the RGB-D camera's spec (its housing is in the picture).
        blocks: the blocks of the cell as they were placed (id, class, colour).
        block_poses: block id -> pose when the recording starts.
        joints: positions of all the robot's joints when the recording starts (rad or m), in
            pybullet's joint order.
    """

    path: Path
    fps: float
    width: int
    height: int
    title: str
    camera: CameraSpec
    blocks: tuple[BlockPlacement, ...]
    block_poses: dict[str, Pose]
    joints: tuple[float, ...]


@dataclass(frozen=True)
class StateSample:
    """The simulator's state at a frame time.

    Attributes:
        time: simulated time of the state (s).
        repeat: how many frame times this state stands for (more than one when the simulation
            stepped past several without a sample; the frame is then written that many times).
        joints: positions of all the robot's joints (rad or m), in pybullet's joint order.
        block_poses: block id -> pose, every block in the cell.
    """

    time: float
    repeat: int
    joints: tuple[float, ...]
    block_poses: dict[str, Pose]


@dataclass(frozen=True)
class Caption:
    """What the run is doing, drawn on the frames from the next sample on.

    Attributes:
        block: id of the block being handled.
        cls: its class.
        phase: ``perceive``, ``plan``, a motion stage (``approach``, ``descend``, ``close``, ``lift``,
            ``transfer``, ``place``, ``open``, ``retreat``), ``back off``, ``retry``, ``done`` or ``failed``.
        detected_cls: the class perception gave it, when that is not the simulator's (detector).
    """

    block: str
    cls: str
    phase: str
    detected_cls: str | None = None


@dataclass(frozen=True)
class InsetBox:
    """A box drawn on the camera inset.

    Attributes:
        box: ``(u0, v0, u1, v1)`` in the pixels of the image it is handed with.
        label: text drawn at the box (a class name, a score).
        handled: the box of the block being handled (drawn highlighted).
    """

    box: tuple[float, float, float, float]
    label: str
    handled: bool = False


@dataclass(frozen=True)
class CameraView:
    """The last camera frame the run's perception step used, for the inset.

    Attributes:
        rgb: (h, w, 3) uint8, already at the inset's size.
        boxes: the blocks perception reported, in the pixels of ``rgb``.
        time: simulated time of the frame (s).
        label: what the boxes are (``"oracle"``, ``"detector"``).
    """

    rgb: np.ndarray
    boxes: tuple[InsetBox, ...]
    time: float
    label: str


@dataclass(frozen=True)
class VideoSummary:
    """What the renderer did.

    Attributes:
        status: whether the file was written.
        frames: frames written.
        render_s: wall time of building the frames (scene, robot, text) (s).
        encode_s: wall time of handing the frames to the encoder and finishing the file (s).
        reason: why it failed (empty when written).
    """

    status: VideoStatus
    frames: int = 0
    render_s: float = 0.0
    encode_s: float = 0.0
    reason: str = ""


class VideoStatus(Enum):
    """Outcome of the renderer: the file was written, or it failed (the summary says why)."""

    WRITTEN = "written"
    FAILED = "failed"
