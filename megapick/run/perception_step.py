"""Perception step of the pipeline: one camera frame -> detected blocks, timed (KPI 1-1).

Two modes share one interface:

- ``"oracle"`` reads the block poses from the simulator (class, bottom-face centre, yaw,
  resting pose recovered from the rotation). It still captures a camera frame, so the frame
  and its render time are recorded the same way as in detector mode, but the render time is
  not part of KPI 1-1 (it stands for the camera's exposure, not for our computation).
- ``"detector"`` runs ``perception.blocks.BlockPerception`` on the frame (RGB + depth +
  camera model) and associates each estimate with the nearest true block for bookkeeping
  (``source_id``); the association never feeds back into what the robot does.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG
from megapick.model.detected_block import DetectedBlock, resting_from_rotation
from megapick.model.scenario import PERCEPTION_MODES
from megapick.model.workcell import TABLE_TOP_Z, table_area
from megapick.sim.camera import Frame
from megapick.sim.cell import Cell

log = logging.getLogger(__name__)

ASSOCIATION_RADIUS = 0.04  # m: a detector estimate farther than this from every true block has no source id


@dataclass
class SensingResult:
    """What one perception step produced.

    Attributes:
        blocks: detected blocks.
        wall_s: wall time of the perception computation (s), KPI 1-1.
        render_s: wall time of rendering the camera frame (s), recorded but not part of KPI 1-1.
        frame: the captured ``megapick.sim.camera.Frame`` (or ``None`` when capture was skipped).
        mode: ``"oracle"`` or ``"detector"``.
    """

    blocks: list[DetectedBlock]
    wall_s: float
    render_s: float
    frame: Frame | None = None
    mode: str = "oracle"
    extras: dict[str, float] = field(default_factory=dict)


class Perception:
    """The perception step: ``detect()`` captures a fresh frame and returns the blocks seen.

    Args:
        mode: ``"oracle"`` or ``"detector"``.
        cell: the ``megapick.sim.cell.Cell`` (its camera, and in oracle mode its block poses).
        capture: capture a camera frame in oracle mode too (so the frame is recorded); default True.
        noise: add the scenario's depth noise to the frame.

    Raises:
        MegapickError: unknown mode, or detector mode whose networks cannot be loaded.
    """

    def __init__(self, mode: str, cell: Cell, *, capture: bool = True, noise: bool = True) -> None:
        if mode not in PERCEPTION_MODES:
            raise MegapickError(f"unknown perception mode {mode!r}; known modes: {', '.join(PERCEPTION_MODES)}")
        self.mode = mode
        self.cell = cell
        self.capture = capture
        self.noise = noise
        self._detector = None
        if mode == "detector":
            from perception.blocks import BlockPerception
            from perception.errors import PerceptionError

            dims = {name: tuple(float(v) for v in c.size) for name, c in CATALOG.items()}
            try:
                self._detector = BlockPerception(dims, workspace=table_area())
            except PerceptionError as exc:
                raise MegapickError(
                    f"perception mode 'detector' is not available: {exc}; use --perception oracle"
                ) from exc

    def detect(self) -> SensingResult:
        """Capture a frame and report the blocks on it (see the module docstring for the two modes)."""
        frame = None
        render_s = 0.0
        if self.capture or self.mode == "detector":
            t0 = time.perf_counter()
            frame = self.cell.camera.capture(noise=self.noise)
            render_s = frame.render_s
        t0 = time.perf_counter()
        blocks = self._oracle() if self.mode == "oracle" else self._detect(frame)
        wall_s = time.perf_counter() - t0
        log.debug("%s perception: %d blocks in %.4f s (render %.3f s)", self.mode, len(blocks), wall_s, render_s)
        return SensingResult(blocks=blocks, wall_s=wall_s, render_s=render_s, frame=frame, mode=self.mode)

    # --- modes --------------------------------------------------------------------------------
    def _oracle(self) -> list[DetectedBlock]:
        out = []
        for bid, cb in self.cell.blocks.items():
            pos, rot = self.cell.block_pose(bid)
            resting, yaw = resting_from_rotation(cb.cls if isinstance(cb.cls, str) else cb.cls.name, rot)
            out.append(
                DetectedBlock(
                    id=bid,
                    cls=cb.cls if isinstance(cb.cls, str) else cb.cls.name,
                    position=np.asarray(pos, dtype=float).copy(),
                    yaw=yaw,
                    resting=resting,
                    confidence=1.0,
                    source_id=bid,
                )
            )
        return out

    def _detect(self, frame: Frame) -> list[DetectedBlock]:
        estimates = self._detector.perceive(frame.rgb, frame.depth, frame.camera, TABLE_TOP_Z)
        truth = {bid: np.asarray(self.cell.block_pose(bid)[0], dtype=float) for bid in self.cell.blocks}
        out = []
        for e in estimates:
            p = np.asarray(e.position, dtype=float)
            src, best = None, ASSOCIATION_RADIUS
            for bid, tp in truth.items():
                d = float(np.linalg.norm(tp[:2] - p[:2]))
                if d < best:
                    src, best = bid, d
            out.append(
                DetectedBlock(
                    id=None,
                    cls=e.cls,
                    position=p,
                    yaw=float(e.yaw),
                    resting=e.resting,
                    confidence=float(e.score),
                    source_id=src,
                )
            )
        return out
