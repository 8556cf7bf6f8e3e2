"""Text and camera inset drawn on the video's frames."""

from __future__ import annotations

import numpy as np

from megapick.sim.video import CameraView, Caption, InsetBox
from megapick.sim.video.overlay import (
    BOX,
    HANDLED,
    MARGIN,
    PANEL,
    CaptionPanel,
    camera_inset,
    paste_inset,
    place_labels,
)


def test_the_caption_panel_shows_the_phase_and_the_time() -> None:
    panel = CaptionPanel(1280)
    caption = Caption(block="X1-Y2-Z2#1", cls="X1-Y2-Z2", phase="transfer")
    first = np.zeros((720, 1280, 3), dtype=np.uint8)
    panel.draw(first, "assignment1 | rrtconnect | oracle", caption, 1.0)
    later = np.zeros_like(first)
    panel.draw(later, "assignment1 | rrtconnect | oracle", caption, 2.5)
    drawn = np.argwhere(first.any(axis=2))
    (v0, u0), (v1, u1) = drawn.min(axis=0), drawn.max(axis=0)
    assert (v0, u0) == (MARGIN, MARGIN) and u1 < 640 and v1 < 360  # top left, out of the middle
    assert tuple(first[MARGIN + 1, MARGIN + 1]) == PANEL
    assert (first.min(axis=2) > 200).sum() > 500  # light text
    changed = np.argwhere((first != later).any(axis=2))
    assert changed[:, 0].min() > (v0 + v1) / 2  # only the time, on the panel's last line
    other = np.zeros_like(first)
    panel.draw(other, "assignment1 | rrtconnect | oracle", Caption("X1-Y2-Z2#1", "X1-Y2-Z2", "lift"), 2.5)
    assert not np.array_equal(other, later)


def test_a_detected_class_other_than_the_true_one_is_named() -> None:
    same, other = np.zeros((720, 1280, 3), np.uint8), np.zeros((720, 1280, 3), np.uint8)
    CaptionPanel(1280).draw(same, "t", Caption("b", "X1-Y2-Z2", "lift", "X1-Y2-Z2"), 0.0)
    CaptionPanel(1280).draw(other, "t", Caption("b", "X1-Y2-Z2", "lift", "X1-Y3-Z2"), 0.0)
    assert other.any(axis=2).sum() > same.any(axis=2).sum()  # a longer line: "(detected as ...)"


def test_the_inset_has_the_frame_its_boxes_and_a_title_bar() -> None:
    rgb = np.full((100, 200, 3), 90, dtype=np.uint8)
    boxes = (InsetBox((20, 40, 60, 80), "X1-Y2-Z2"), InsetBox((120, 40, 170, 90), "X2-Y2-Z2", handled=True))
    inset = camera_inset(CameraView(rgb=rgb, boxes=boxes, time=0.1, label="oracle"))
    assert inset.shape[1] == 200 and inset.shape[0] > 100
    bar = inset.shape[0] - 100
    assert tuple(inset[bar + 60, 20]) == BOX  # the left edge of the first box
    assert tuple(inset[bar + 60, 120]) == HANDLED
    assert tuple(inset[bar + 95, 100]) == (90, 90, 90)  # the frame itself


def test_the_inset_goes_top_right() -> None:
    frame = np.zeros((720, 1280, 3), dtype=np.uint8)
    paste_inset(frame, np.full((50, 80, 3), 255, dtype=np.uint8))
    lit = np.argwhere(frame.any(axis=2))
    assert tuple(lit.min(axis=0)) == (MARGIN, 1280 - MARGIN - 80)
    assert tuple(lit.max(axis=0)) == (MARGIN + 49, 1280 - MARGIN - 1)


def test_labels_of_neighbouring_boxes_do_not_cover_each_other() -> None:
    boxes = [(40, 60, 70, 90), (44, 62, 74, 92), (48, 64, 78, 94)]
    spots = place_labels(boxes, [(60, 12)] * 3, 400, 200)
    assert spots[0] == (40, 48, 100, 60)  # right above its box
    for i, a in enumerate(spots):
        assert a[1] >= 0 and a[3] <= 200
        for b in spots[i + 1 :]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3])
