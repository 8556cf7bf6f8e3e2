"""The cell around the robot for the video: its static bodies and blocks, rendered by TinyRenderer.

A frame of 1280 x 720 takes pybullet's TinyRenderer a third of a second on a CPU, too slow for 30
frames per simulated second, but most of the picture does not change from frame to frame:

- the static bodies (table, ledge, wall, floor, camera housing) are rendered once, alone, over the
  whole frame: colour and depth of the *bare* scene;
- the blocks are rendered alone (everything else moved out of the way) in the small regions they
  cover, and put over the bare scene where they are nearer: a block at rest is drawn into the
  *background* (bare scene and resting blocks) once, a block that moves (the one in the fingers,
  one that is pushed) is rendered every frame, and the background's region it covered is put
  together again without it;
- a block that has kept its pose for ``STILL_FRAMES`` frames goes back into the background.

Regions are never rendered again with the static bodies in them: TinyRenderer interpolates its
lighting across a triangle in screen space, so a large face (the table top) rendered in a small
crop comes out up to 15 grey levels darker than in the whole frame, a visible rectangle.

The robot is not part of the scene (its visual shapes are hidden from pybullet, and it is moved
out of the way while the scene renders, or it would cast shadows); it is drawn over the scene by
:class:`megapick.sim.video.robot_drawing.RobotPainter`. Nothing casts shadows: with the light
straight above they fall under the bodies and the frame looked the same with them.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np
import pybullet as p

from megapick.sim.camera import LIGHT_DIRECTION, depth_from_buffer, render_tiles
from megapick.sim.cell import Cell
from megapick.sim.video.messages import Pose
from perception.camera import CameraModel

log = logging.getLogger(__name__)

STILL_FRAMES = 3  # frames a block keeps its pose before it goes back into the background
MOVE_TOLERANCE = 2e-5  # m, and quaternion components: a smaller change is no motion
MARGIN = 3  # px around a block's projected box
SKY = (214, 222, 232)  # RGB where the camera sees nothing
_PARKED = (0.0, 0.0, -50.0)  # where a body waits while it is not part of a render (m)
_Region = tuple[int, int, int, int]


class VideoScene:
    """The bare scene, the resting blocks and the moving blocks of a render-only cell, seen by one camera.

    Args:
        cell: a cell used only for rendering (its robot's visual shapes hidden).
        camera: the video's camera (full frame).
        block_poses: block id -> pose of the cell's blocks at the start.
    """

    def __init__(self, cell: Cell, camera: CameraModel, block_poses: Mapping[str, Pose]) -> None:
        self.cell = cell
        self.camera = camera
        self.client = cell.client
        self._fixed: dict[int, Pose] = {body: _pose_of(self.client, body) for body in cell.statics.values()}
        self._fixed[cell.robot] = _pose_of(self.client, cell.robot)
        self._poses: dict[str, Pose] = {}
        for block_id, pose in block_poses.items():
            self._set_pose(block_id, pose)
        self._bare, self._bare_depth = self._render((0, 0, camera.width, camera.height), blocks=(), statics=True)
        self.background, self.background_depth = self._bare.copy(), self._bare_depth.copy()
        self._depth = self._bare_depth.copy()  # the background's depth with this frame's moving blocks
        self._layer: _Region | None = None  # where the moving blocks are in ``_depth``
        self._baked: dict[str, _Region | None] = {}  # blocks in the background -> the region they cover there
        self._still: dict[str, int] = {}
        for block_id in self._poses:
            self._baked[block_id] = self._region_of(block_id)
        self._repaint(_union(list(self._baked.values())))
        self.rerenders = 0  # regions of the background put together again since the start

    @property
    def moving(self) -> list[str]:
        """Ids of the blocks that are not in the background (rendered every frame)."""
        return [block_id for block_id in self._poses if block_id not in self._baked]

    def update(self, block_poses: Mapping[str, Pose]) -> None:
        """Take the blocks' poses of a new frame; move blocks out of and into the background.

        Args:
            block_poses: block id -> pose, every block of the cell.
        """
        for block_id, pose in block_poses.items():
            moved = not _same(pose, self._poses[block_id])
            self._set_pose(block_id, pose)
            if moved:
                self._still[block_id] = 0
                if block_id in self._baked:
                    self._repaint(self._baked.pop(block_id))
                    self.rerenders += 1
            else:
                self._still[block_id] = self._still.get(block_id, 0) + 1
                if block_id not in self._baked and self._still[block_id] >= STILL_FRAMES:
                    self._baked[block_id] = self._region_of(block_id)
                    self._repaint(self._baked[block_id])
                    self.rerenders += 1

    def compose(self) -> tuple[np.ndarray, np.ndarray]:
        """The scene of the current frame.

        Returns:
            ``(rgb, depth)``: (H, W, 3) uint8 RGB, a fresh array the caller may draw into, and (H, W)
            float32 z-depth (m, ``inf`` where nothing is), to be read only and only until the next call.
        """
        rgb = self.background.copy()
        if self._layer is not None:  # last frame's moving blocks
            u0, v0, u1, v1 = self._layer
            self._depth[v0:v1, u0:u1] = self.background_depth[v0:v1, u0:u1]
            self._layer = None
        moving = self.moving
        region = _union([self._region_of(block_id) for block_id in moving])
        if region is not None:
            self._put_over(rgb, self._depth, region, moving)
            self._layer = region
        return rgb, self._depth

    # --- rendering --------------------------------------------------------------------------
    def _repaint(self, region: _Region | None) -> None:
        """Put a region of the background together again: the bare scene and the resting blocks in it."""
        if region is None:
            return
        u0, v0, u1, v1 = region
        self.background[v0:v1, u0:u1] = self._bare[v0:v1, u0:u1]
        self.background_depth[v0:v1, u0:u1] = self._bare_depth[v0:v1, u0:u1]
        self._put_over(self.background, self.background_depth, region, list(self._baked))
        self._depth[v0:v1, u0:u1] = self.background_depth[v0:v1, u0:u1]

    def _put_over(self, rgb: np.ndarray, depth: np.ndarray, region: _Region, blocks: list[str]) -> None:
        """Render ``blocks`` alone in ``region`` and draw them into ``rgb`` and ``depth`` where they are nearer."""
        if not blocks:
            return
        u0, v0, u1, v1 = region
        layer, layer_depth = self._render(region, blocks=blocks, statics=False)
        nearer = layer_depth < depth[v0:v1, u0:u1]
        rgb[v0:v1, u0:u1][nearer] = layer[nearer]
        depth[v0:v1, u0:u1][nearer] = layer_depth[nearer]

    def _render(
        self, region: _Region, *, blocks: list[str] | tuple[()], statics: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """TinyRenderer image of a region with only ``blocks`` and (if ``statics``) the static bodies in place.

        Returns:
            ``(rgb (h, w, 3) uint8, depth (h, w) float32)``; the sky where nothing is hit, depth ``inf``.
        """
        parked = [self.cell.blocks[block_id].body for block_id in self._poses if block_id not in blocks]
        parked += [body for body in self._fixed if body != self.cell.robot and not statics]
        parked.append(self.cell.robot)
        for body in parked:
            p.resetBasePositionAndOrientation(body, _PARKED, (0.0, 0.0, 0.0, 1.0), physicsClientId=self.client)
        try:
            model = self.camera.crop(*region)
            ((_, _, _, _, view, projection),) = render_tiles(model, p.ER_TINY_RENDERER)
            settings = {"shadow": 0, "lightDirection": list(LIGHT_DIRECTION), "flags": p.ER_NO_SEGMENTATION_MASK}
            _, _, rgba, buffer, _ = p.getCameraImage(
                model.width,
                model.height,
                view,
                projection,
                renderer=p.ER_TINY_RENDERER,
                physicsClientId=self.client,
                **settings,
            )
        finally:
            self._unpark(parked)
        log.debug("rendered %s: %d blocks%s", region, len(blocks), " and the static bodies" if statics else "")
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(model.height, model.width, 4)[..., :3].copy()
        depth = depth_from_buffer(np.asarray(buffer, dtype=np.float32).reshape(model.height, model.width))
        empty = np.isnan(depth)
        depth[empty] = np.inf
        rgb[empty] = SKY
        return rgb, depth

    def _unpark(self, bodies: list[int]) -> None:
        blocks = {blk.body: block_id for block_id, blk in self.cell.blocks.items()}
        for body in bodies:
            pos, orn = self._fixed[body] if body in self._fixed else self._poses[blocks[body]]
            p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=self.client)

    def _set_pose(self, block_id: str, pose: Pose) -> None:
        self._poses[block_id] = pose
        p.resetBasePositionAndOrientation(self.cell.blocks[block_id].body, *pose, physicsClientId=self.client)

    def _region_of(self, block_id: str) -> _Region | None:
        """The region (u0, v0, u1, v1) a block covers in the frame (its box projected, plus ``MARGIN``),
        or None when it is out of view."""
        lo, hi = p.getAABB(self.cell.blocks[block_id].body, physicsClientId=self.client)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        uv, z = self.camera.project(corners)
        if np.any(z <= 0):
            return (0, 0, self.camera.width, self.camera.height)
        u0, v0 = np.floor(uv.min(axis=0)).astype(int) - MARGIN
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + MARGIN + 1
        u0, v0 = max(int(u0), 0), max(int(v0), 0)
        u1, v1 = min(int(u1), self.camera.width), min(int(v1), self.camera.height)
        if u1 <= u0 or v1 <= v0:
            return None
        return (u0, v0, u1, v1)


def _pose_of(client: int, body: int) -> Pose:
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    return tuple(pos), tuple(orn)  # type: ignore[return-value]


def _same(a: Pose, b: Pose) -> bool:
    return bool(np.abs(np.subtract(a[0], b[0])).max() <= MOVE_TOLERANCE) and bool(
        np.abs(np.subtract(a[1], b[1])).max() <= MOVE_TOLERANCE
    )


def _union(regions: list[_Region | None]) -> _Region | None:
    boxes = [r for r in regions if r is not None]
    if not boxes:
        return None
    a = np.array(boxes)
    return (int(a[:, 0].min()), int(a[:, 1].min()), int(a[:, 2].max()), int(a[:, 3].max()))
