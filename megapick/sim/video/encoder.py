"""H.264 MP4 writing through the ffmpeg binary of ``imageio-ffmpeg``.

Frames are converted to YUV 4:2:0 here (OpenCV, under a millisecond at 1280 x 720) and piped to
ffmpeg as raw ``yuv420p``: ffmpeg's own RGB conversion cost more than the encoding. x264's
``ultrafast`` preset at constant quality ``CRF``, on one thread: measured on the 143 frames of
assignment 1, 3.4 ms of CPU a frame and 0.7 MB in all (``veryfast``: 7.4 ms and 0.13 MB; the CPU is
what a run waits for, the file is small either way). One thread: the encoder runs beside the
renderer, which keeps the other core busy.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from megapick.errors import MegapickError

PRESET = "ultrafast"
CRF = 23  # x264 constant rate factor: lower is better and larger


class Mp4Writer:
    """Writes RGB frames of one size to an MP4 file.

    Args:
        path: the file (its folder must exist).
        width: frame width (px), even.
        height: frame height (px), even.
        fps: frames per second of the video.
    """

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        self.path = Path(path)
        self.size = (int(width), int(height))
        self.frames = 0
        self.encode_s = 0.0
        self._writer = imageio_ffmpeg.write_frames(
            str(self.path),
            self.size,
            pix_fmt_in="yuv420p",
            fps=float(fps),
            codec="libx264",
            quality=None,
            macro_block_size=1,
            ffmpeg_log_level="error",
            output_params=["-preset", PRESET, "-crf", str(CRF), "-threads", "1"],
        )
        self._writer.send(None)  # starts ffmpeg

    def write(self, rgb: np.ndarray, repeat: int = 1) -> None:
        """Append a frame ``repeat`` times.

        Args:
            rgb: (height, width, 3) uint8 RGB.
            repeat: how many times to write it.

        Raises:
            MegapickError: a frame of another size, or the writer is closed.
        """
        if self._writer is None:
            raise MegapickError(f"{self.path}: the video is already finished")
        if rgb.shape != (self.size[1], self.size[0], 3):
            raise MegapickError(f"{self.path}: frame of shape {rgb.shape}, the video is {self.size[0]}x{self.size[1]}")
        t0 = time.perf_counter()
        yuv = cv2.cvtColor(rgb, cv2.COLOR_RGB2YUV_I420)
        for _ in range(int(repeat)):
            self._writer.send(yuv)
            self.frames += 1
        self.encode_s += time.perf_counter() - t0

    def close(self) -> None:
        """Finish the file (waits for ffmpeg)."""
        if self._writer is not None:
            t0 = time.perf_counter()
            self._writer.close()
            self._writer = None
            self.encode_s += time.perf_counter() - t0
