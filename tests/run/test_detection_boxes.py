"""Boxes of the perception step's blocks in its camera frame (the run video's inset)."""

from __future__ import annotations

import numpy as np
import pytest

from megapick.model.detected_block import DetectedBlock
from megapick.model.scenario import SCENARIOS_DIR, load_scenario
from megapick.run.detection_boxes import block_corners, detection_boxes
from megapick.run.perception_step import Perception
from megapick.sim.cell import Cell


@pytest.fixture(scope="module")
def cell():
    c = Cell.from_scenario(load_scenario(SCENARIOS_DIR / "assignment2.yaml"))
    yield c
    c.close()


def test_a_box_holds_the_pixels_of_its_block(cell: Cell) -> None:
    sensed = Perception("oracle", cell, noise=False).detect()
    frame = sensed.frame
    handled = sensed.blocks[2]
    boxes = detection_boxes(sensed.blocks, frame.camera, scores=False, handled=handled)
    assert len(boxes) == len(sensed.blocks) == len(cell.blocks)
    for block, box in zip(sensed.blocks, boxes, strict=True):
        vv, uu = np.nonzero(frame.segmentation == cell.blocks[block.id].body)
        u0, v0, u1, v1 = box.box
        # every pixel of the block has its centre in the box (half a pixel for the rasteriser's rounding)
        assert u0 <= uu.min() + 1.0 and uu.max() <= u1 and v0 <= vv.min() + 1.0 and vv.max() <= v1
        assert (u1 - u0) * (v1 - v0) < 3.0 * (np.ptp(uu) + 1) * (np.ptp(vv) + 1)  # and not much more
        assert box.label == block.cls
        assert box.handled == (block is handled)


def test_labels_carry_the_score_and_unseen_blocks_have_no_box(cell: Cell) -> None:
    camera = cell.capture(noise=False).camera
    here = DetectedBlock(id=None, cls="X1-Y2-Z2", position=np.array([0.5, 0.4, 0.87]), yaw=0.3, confidence=0.87)
    behind = DetectedBlock(id=None, cls="X1-Y2-Z2", position=np.array([-1.5, 0.6, 1.4]), yaw=0.0)
    boxes = detection_boxes([here, behind], camera, scores=True)
    assert [b.label for b in boxes] == ["X1-Y2-Z2 0.87"]


def test_the_corners_follow_the_resting_pose() -> None:
    upright = DetectedBlock(id=None, cls="X1-Y2-Z2", position=np.zeros(3), yaw=0.0)
    lying = DetectedBlock(id=None, cls="X1-Y2-Z2", position=np.zeros(3), yaw=0.0, resting="side_y_pos")
    assert np.ptp(block_corners(upright)[:, 2]) == pytest.approx(0.057)  # its height
    assert np.ptp(block_corners(lying)[:, 2]) == pytest.approx(0.063)  # its length: the long side stands up
