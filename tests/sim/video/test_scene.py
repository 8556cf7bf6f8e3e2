"""The video's scene: a block that moves is drawn where it is, and the background forgets where it was."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from megapick.model.scenario import SCENARIOS_DIR, CameraSpec, load_scenario
from megapick.sim.cell import Cell
from megapick.sim.video.robot_drawing import hide_from_pybullet
from megapick.sim.video.scene import STILL_FRAMES, VideoScene

W, H = 640, 368


@pytest.fixture()
def cell():
    c = Cell(camera=CameraSpec(renderer="tiny"))
    for placement in load_scenario(SCENARIOS_DIR / "assignment2.yaml").layout(0):
        c.add_block(placement)
    hide_from_pybullet(c.client, c.robot)
    yield c
    c.close()


def _pose(cell: Cell, block_id: str):
    pos, orn = p.getBasePositionAndOrientation(cell.blocks[block_id].body, physicsClientId=cell.client)
    return tuple(pos), tuple(orn)


def _reference(cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """pybullet's own render of the cell as it is: RGB and segmentation."""
    rgb, _, segmentation = cell.overview_camera(W, H).render()
    return rgb.astype(int), segmentation


def test_a_block_that_moves_is_drawn_where_it_is_and_not_where_it_was(cell: Cell) -> None:
    block_id = next(iter(cell.blocks))
    body = cell.blocks[block_id].body
    poses = {b: _pose(cell, b) for b in cell.blocks}
    scene = VideoScene(cell, cell.overview_camera(W, H).model, poses)
    _, before = _reference(cell)
    pos, orn = poses[block_id]
    lifted = ((pos[0] + 0.12, pos[1] + 0.05, pos[2] + 0.08), orn)
    scene.update({**poses, block_id: lifted})
    assert scene.moving == [block_id]
    rgb, depth = scene.compose()
    reference, after = _reference(cell)
    where = (before == body) | (after == body)
    assert (after == body).sum() > 200
    assert np.abs(rgb.astype(int) - reference)[where].mean() < 12
    assert np.isfinite(depth[after == body]).all()
    for _ in range(STILL_FRAMES):
        scene.update({**poses, block_id: lifted})
    assert scene.moving == []  # at rest again: back in the background
    rgb, _ = scene.compose()
    assert np.abs(rgb.astype(int) - reference)[where].mean() < 12


def test_blocks_at_rest_cost_no_render(cell: Cell) -> None:
    poses = {b: _pose(cell, b) for b in cell.blocks}
    scene = VideoScene(cell, cell.overview_camera(W, H).model, poses)
    for _ in range(5):
        scene.update(poses)
        scene.compose()
    assert scene.moving == [] and scene.rerenders == 0
