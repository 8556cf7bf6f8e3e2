"""H.264 MP4 writing through the ffmpeg binary of ``imageio-ffmpeg``.

Frames are converted to YUV 4:2:0 here (OpenCV, under a millisecond at 1280 x 720) and piped to
ffmpeg as raw ``yuv420p``: ffmpeg's own RGB conversion cost more than the encoding. x264's
``ultrafast`` preset at constant quality ``CRF``, on one thread: measured on the 143 frames of
assignment 1, 3.4 ms of CPU a frame and 0.7 MB in all (``veryfast``: 7.4 ms and 0.13 MB; the CPU is
what a run waits for, the file is small either way). One thread: the encoder runs beside the
renderer, which keeps the other core busy. The conversion and the pipe run in a thread of the
writer, beside the composition of the next frame.
"""

from __future__ import annotations

import queue
import threading
import time
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from megapick.errors import MegapickError

PRESET = "ultrafast"
CRF = 23  # x264 constant rate factor: lower is better and larger
QUEUED = 2  # frames that may wait for the encoding thread


class Mp4Writer:
    """Writes RGB frames of one size to an MP4 file.

    A thread of its own converts the frames and feeds ffmpeg, so that the caller composes the next
    frame meanwhile (at most ``QUEUED`` frames wait); a frame handed to :meth:`write` must not be
    changed afterwards.

    Args:
        path: the file (its folder must exist).
        width: frame width (px), even.
        height: frame height (px), even.
        fps: frames per second of the video.
    """

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        self.path = Path(path)
        self.size = (int(width), int(height))
        self.frames = 0  # frames handed to ffmpeg
        self.encode_s = 0.0  # wall time of converting and handing them over, and of finishing the file (s)
        self._ffmpeg = imageio_ffmpeg.write_frames(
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
        self._ffmpeg.send(None)  # starts ffmpeg
        self._queue: queue.Queue[tuple[np.ndarray, int] | None] = queue.Queue(maxsize=QUEUED)
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._feed, name="megapick-video-encode", daemon=True)
        self._thread.start()

    def write(self, rgb: np.ndarray, repeat: int = 1) -> None:
        """Append a frame ``repeat`` times.

        Args:
            rgb: (height, width, 3) uint8 RGB.
            repeat: how many times to write it.

        Raises:
            MegapickError: a frame of another size, the writer is closed, or ffmpeg failed.
        """
        if self._closed:
            raise MegapickError(f"{self.path}: the video is already finished")
        if rgb.shape != (self.size[1], self.size[0], 3):
            raise MegapickError(f"{self.path}: frame of shape {rgb.shape}, the video is {self.size[0]}x{self.size[1]}")
        self._raise_error()
        self._queue.put((rgb, int(repeat)))

    def close(self) -> None:
        """Finish the file (waits for the queued frames and for ffmpeg).

        Raises:
            MegapickError: ffmpeg failed.
        """
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join()
        t0 = time.perf_counter()
        try:
            self._raise_error()
        finally:
            self._ffmpeg.close()
            self.encode_s += time.perf_counter() - t0

    def _raise_error(self) -> None:
        if self._error is not None:
            raise MegapickError(f"{self.path}: {type(self._error).__name__}: {self._error}") from self._error

    def _feed(self) -> None:
        """The thread: convert each queued frame to YUV 4:2:0 and hand it to ffmpeg, up to ``None``."""
        while (item := self._queue.get()) is not None:
            if self._error is not None:
                continue  # ffmpeg is gone: drop the rest
            rgb, repeat = item
            t0 = time.perf_counter()
            try:
                yuv = cv2.cvtColor(rgb, cv2.COLOR_RGB2YUV_I420)
                for _ in range(repeat):
                    self._ffmpeg.send(yuv)
                    self.frames += 1
            except Exception as exc:  # noqa: BLE001 - handed to the caller by write() or close()
                self._error = exc
            self.encode_s += time.perf_counter() - t0
