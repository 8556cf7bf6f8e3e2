"""MP4 of a run from the cell's overview camera, at a modest rate and resolution so it costs little.

Frames are rendered every ``1 / fps`` seconds of simulated time (not every physics step) and
written with imageio's ffmpeg plugin (H.264, the ``imageio-ffmpeg`` binary).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from megapick.errors import MegapickError

log = logging.getLogger(__name__)


class VideoRecorder:
    """Records the overview camera of a cell into an MP4 while the simulation runs.

    Args:
        path: output file (``.mp4``); its folder is created.
        fps: frames per simulated second (the video plays in real time).
        width: frame width (px), a multiple of 16.
        height: frame height (px), a multiple of 16.

    Use ``recorder.on_step(cell)`` after every simulation step (the executor's ``on_step`` hook) and
    ``recorder.close()`` at the end.
    """

    def __init__(self, path: str | Path, fps: float = 10.0, width: int = 384, height: int = 288) -> None:
        if fps <= 0 or width % 16 or height % 16 or width <= 0 or height <= 0:
            raise MegapickError(
                f"video needs fps > 0 and a size in multiples of 16 px, got {fps} fps, {width}x{height}"
            )
        try:
            import imageio.v2 as imageio
        except ImportError as exc:  # pragma: no cover - a declared dependency
            raise MegapickError(f"--video needs imageio with imageio-ffmpeg ({exc})") from exc
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = float(fps)
        self.width, self.height = int(width), int(height)
        self._writer = imageio.get_writer(str(self.path), fps=self.fps, codec="libx264", quality=6, macro_block_size=16)
        self._next = 0.0
        self.frames = 0
        self.render_s = 0.0

    def on_step(self, cell: Any) -> None:
        """Render and write a frame when the next frame time has been reached."""
        if cell.sim_time + 1e-9 < self._next:
            return
        self._next += 1.0 / self.fps
        self.add_frame(cell)

    def add_frame(self, cell: Any) -> None:
        """Render the overview camera now and append the frame."""
        t0 = time.perf_counter()
        cam = cell.overview_camera(self.width, self.height)
        rgb = cam.render()[0] if hasattr(cam, "render") else cam.capture(noise=False).rgb
        rgb = np.ascontiguousarray(np.asarray(rgb)[..., :3], dtype=np.uint8)
        self._writer.append_data(rgb)
        self.frames += 1
        self.render_s += time.perf_counter() - t0

    def close(self) -> Path:
        """Finish the file; returns its path."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            log.info("video: %d frames, %.1f s of rendering -> %s", self.frames, self.render_s, self.path)
        return self.path
