"""Text and the camera inset on the video's frames (OpenCV drawing, RGB images).

A frame carries, top left, a panel with the run's title, the block being handled, the phase and
the simulated time (:class:`CaptionPanel`); top right, the RGB-D camera's last frame as perception
used it, with a box and a label for every block perception reported, the block being handled in
another colour (:func:`camera_inset`, :func:`paste_inset`).
"""

from __future__ import annotations

import cv2
import numpy as np

from megapick.sim.video.messages import CameraView, Caption

FONT = cv2.FONT_HERSHEY_DUPLEX
MARGIN = 16  # px between the panels and the frame's edges
INSET_WIDTH_FRACTION = 0.34  # of the frame's width
TEXT = (245, 245, 245)
DIM = (190, 196, 204)
PANEL = (28, 32, 40)  # RGB of the text panels
PANEL_ALPHA = 0.62  # of the label backgrounds on the inset
BOX = (80, 220, 255)  # RGB of a block's box on the inset
HANDLED = (255, 200, 40)  # RGB of the box of the block being handled
LABEL_TRIES = 4  # places tried for a label above its box, and as many below


def inset_width(frame_width: int) -> int:
    """Width (px) of the camera inset on frames ``frame_width`` wide."""
    return int(round(frame_width * INSET_WIDTH_FRACTION))


def _panel(frame: np.ndarray, u0: int, v0: int, u1: int, v1: int) -> None:
    """Darken a rectangle of the frame (a translucent panel for text)."""
    H, W = frame.shape[:2]
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, W), min(v1, H)
    if u1 <= u0 or v1 <= v0:
        return
    region = frame[v0:v1, u0:u1]
    cv2.addWeighted(region, 1.0 - PANEL_ALPHA, np.full_like(region, PANEL), PANEL_ALPHA, 0.0, dst=region)


def _thickness(scale: float) -> int:
    return max(1, int(round(scale * 1.6)))


class CaptionPanel:
    """The text panel at a frame's top left: the run's title, the block being handled (id, class, and
    the class perception gave it when that differs), the phase in large letters, the simulated time.

    The panel is opaque and drawn once per caption; a frame only gets its time written on it.

    Args:
        frame_width: width of the frames (px); the text scales with it (1 at 1280 px).
    """

    def __init__(self, frame_width: int) -> None:
        self.scale = frame_width / 1280.0
        self._key: tuple[str, Caption | None] | None = None
        self._image = np.zeros((1, 1, 3), dtype=np.uint8)
        self._time_at = (0, 0)

    def draw(self, frame: np.ndarray, title: str, caption: Caption | None, sim_time: float) -> None:
        """Draw the panel into ``frame`` ((H, W, 3) uint8 RGB, in place) for a frame at ``sim_time`` (s)."""
        if self._key != (title, caption):
            self._key = (title, caption)
            self._render(title, caption)
        H, W = frame.shape[:2]
        h, w = min(self._image.shape[0], H - MARGIN), min(self._image.shape[1], W - MARGIN)
        if h <= 0 or w <= 0:
            return
        region = frame[MARGIN : MARGIN + h, MARGIN : MARGIN + w]
        region[:] = self._image[:h, :w]
        size = 0.62 * self.scale
        cv2.putText(region, _time_text(sim_time), self._time_at, FONT, size, DIM, _thickness(size), cv2.LINE_AA)

    def _render(self, title: str, caption: Caption | None) -> None:
        lines: list[tuple[str, float, tuple[int, int, int]]] = [(title, 0.62, DIM)]
        if caption is not None:
            block = f"block {caption.block}   class {caption.cls}"
            if caption.detected_cls is not None and caption.detected_cls != caption.cls:
                block += f"   (detected as {caption.detected_cls})"
            lines += [(block, 0.62, TEXT), (caption.phase, 1.25, TEXT)]
        lines.append((_time_text(999.99), 0.62, DIM))  # the widest time; the frame writes its own
        sized = [(text, size * self.scale, colour) for text, size, colour in lines]
        extents = [cv2.getTextSize(text, FONT, size, _thickness(size)) for text, size, _ in sized]
        pad, gap = int(12 * self.scale), int(8 * self.scale)
        width = max(w for (w, _), _ in extents) + 2 * pad
        height = sum(h + b + gap for (_, h), b in extents) + 2 * pad - gap
        image = np.full((height, width, 3), PANEL, dtype=np.uint8)
        v = pad
        for (text, size, colour), ((_, h), b) in zip(sized[:-1], extents[:-1], strict=True):
            cv2.putText(image, text, (pad, v + h), FONT, size, colour, _thickness(size), cv2.LINE_AA)
            v += h + b + gap
        self._time_at = (pad, v + extents[-1][0][1])
        self._image = image


def _time_text(sim_time: float) -> str:
    return f"t = {sim_time:6.2f} s simulated"


def camera_inset(view: CameraView) -> np.ndarray:
    """The inset image of a camera view: the frame, its boxes and labels, a title bar and a border.

    Labels go above their box, or below it, or further out, wherever they do not cover another
    label (the block being handled gets its place first and is drawn last, on top).

    Returns:
        (h, w, 3) uint8 RGB, ``w`` the width of ``view.rgb``.
    """
    img = np.ascontiguousarray(view.rgb[..., :3], dtype=np.uint8).copy()
    h, w = img.shape[:2]
    scale = max(0.35, w / 900.0)
    boxes = sorted(view.boxes, key=lambda box: not box.handled)
    extents = [cv2.getTextSize(box.label, FONT, scale, 1) for box in boxes]
    sizes = [(tw + 4, th + base + 2) for (tw, th), base in extents]
    corners = [_pixels(box.box) for box in boxes]
    spots = place_labels(corners, sizes, w, h)
    for box, (u0, v0, u1, v1) in list(zip(boxes, corners, strict=True))[::-1]:  # the handled block's last, on top
        cv2.rectangle(img, (u0, v0), (u1, v1), HANDLED if box.handled else BOX, 2 if box.handled else 1, cv2.LINE_8)
    for box, (l0, t0, l1, t1), ((_, th), _) in list(zip(boxes, spots, extents, strict=True))[::-1]:
        _panel(img, l0, t0, l1, t1)
        cv2.putText(img, box.label, (l0 + 2, t0 + th + 1), FONT, scale, HANDLED if box.handled else BOX, 1, cv2.LINE_AA)
    bar_scale = max(0.4, w / 780.0)
    count = f"{len(view.boxes)} block" + ("" if len(view.boxes) == 1 else "s")
    title = f"RGB-D camera, t = {view.time:.2f} s, {view.label}: {count}"
    (_, th), base = cv2.getTextSize(title, FONT, bar_scale, 1)
    bar = th + base + 10
    out = np.empty((h + bar, w, 3), dtype=np.uint8)
    out[:bar] = PANEL
    out[bar:] = img
    cv2.putText(out, title, (6, bar - base - 4), FONT, bar_scale, TEXT, 1, cv2.LINE_AA)
    cv2.rectangle(out, (0, 0), (w - 1, out.shape[0] - 1), DIM, 1)
    return out


def place_labels(
    boxes: list[tuple[int, int, int, int]], sizes: list[tuple[int, int]], width: int, height: int
) -> list[tuple[int, int, int, int]]:
    """Where each box's label goes: right above the box if it is free, else the free place nearest to
    it among ``LABEL_TRIES`` above and as many below (earlier boxes choose first).

    Args:
        boxes: ``(u0, v0, u1, v1)`` per box (px).
        sizes: ``(width, height)`` of each label (px).
        width: image width (px).
        height: image height (px).

    Returns:
        ``(u0, v0, u1, v1)`` of each label, inside the image where it fits; over another label only
        when no place was free.
    """
    spots: list[tuple[int, int, int, int]] = []
    for (u0, v0, _, v1), (lw, lh) in zip(boxes, sizes, strict=True):
        tops = [v0 - lh * (k + 1) for k in range(LABEL_TRIES)] + [v1 + 1 + lh * k for k in range(LABEL_TRIES)]
        tops = sorted((top for top in tops if 0 <= top <= height - lh), key=lambda top: abs(top - (v0 - lh)))
        left = min(max(u0, 0), max(width - lw, 0))
        rects = [(left, top, left + lw, top + lh) for top in tops] or [(left, 0, left + lw, lh)]
        free = [r for r in rects if not any(_overlap(r, other) for other in spots)]
        spots.append(free[0] if free else rects[0])
    return spots


def _pixels(box: tuple[float, float, float, float]) -> tuple[int, int, int, int]:
    u0, v0, u1, v1 = (int(round(c)) for c in box)
    return u0, v0, u1, v1


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def paste_inset(frame: np.ndarray, inset: np.ndarray) -> None:
    """Copy the inset into the frame's top right corner (in place; clipped to the frame)."""
    H, W = frame.shape[:2]
    h, w = min(inset.shape[0], H - 2 * MARGIN), min(inset.shape[1], W - 2 * MARGIN)
    if h <= 0 or w <= 0:
        return
    frame[MARGIN : MARGIN + h, W - MARGIN - w : W - MARGIN] = inset[:h, :w]
