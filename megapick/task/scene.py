"""The planning scene of one pick-and-place: the collision world built from the cell's boxes and the detected
blocks, and collision checkers of the arm in it (fingers at an opening, optionally holding a block)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from megapick.model.catalog import CATALOG
from megapick.model.detected_block import DetectedBlock
from megapick.model.geometry import pose
from megapick.model.workcell import TABLE, Box
from megapick.task.arm_models import ArmModels
from planning.collision import CollisionChecker, CollisionWorld

HELD_BLOCK = "held_block"  # the collision name of the block attached to the tool


class Scene:
    """The planning collision world: static boxes of the cell plus the detected blocks as padded boxes.

    Args:
        static_boxes: the cell's boxes (table, ledge, wall).
        blocks: detected blocks (obstacles unless excluded per query).
        models: arm models per finger opening.
        padding: growth of the blocks' boxes on every side (m).
        static_padding: growth of every static box but the table on every side (m).
    """

    def __init__(
        self,
        static_boxes: Sequence[Box],
        blocks: Sequence[DetectedBlock],
        models: ArmModels,
        padding: float = 0.003,
        static_padding: float = 0.0,
    ) -> None:
        self.static_boxes = tuple(static_boxes)
        self.blocks = list(blocks)
        self.models = models
        self.padding = float(padding)
        self.static_padding = float(static_padding)

    def world(self, exclude: Sequence[DetectedBlock] = ()) -> CollisionWorld:
        """A ``CollisionWorld`` with the static boxes and every block not in ``exclude`` (compared by identity)."""
        w = CollisionWorld()
        for b in self.static_boxes:
            grow = 0.0 if b.name == TABLE.name else 2 * self.static_padding
            w.add_box(b.name, tuple(np.asarray(b.size, dtype=float) + grow), pose(np.eye(3), b.center))
        ex = {id(b) for b in exclude}
        for i, b in enumerate(self.blocks):
            if id(b) in ex:
                continue
            size = np.asarray(CATALOG[b.cls].size, dtype=float)
            centre = pose(b.rotation, b.position) @ pose(np.eye(3), [0.0, 0.0, size[2] / 2])
            w.add_box(self.block_name(i), tuple(size + 2 * self.padding), centre)
        return w

    def block_name(self, i: int) -> str:
        """The collision object's name of ``blocks[i]`` (:meth:`block_index` reads it back)."""
        return f"block{i}_{self.blocks[i].key}"

    @staticmethod
    def block_index(name: str) -> int | None:
        """The index into ``blocks`` of a collision object named by :meth:`block_name`; None for another object."""
        if not name.startswith("block"):
            return None
        head = name[len("block") :].split("_", 1)[0]
        return int(head) if head.isdigit() else None

    def touched(self, q: np.ndarray, opening: float) -> list[DetectedBlock]:
        """The blocks whose (padded) boxes the arm occupies at ``q`` (6,) with its fingers at ``opening`` (m)."""
        pairs = self.checker(opening).colliding_pairs(np.asarray(q, dtype=float))
        hit = {Scene.block_index(n) for pair in pairs for n in pair}
        return [b for i, b in enumerate(self.blocks) if i in hit]

    def checker(
        self, opening: float, exclude: Sequence[DetectedBlock] = (), held: tuple[str, np.ndarray] | None = None
    ) -> CollisionChecker:
        """A ``CollisionChecker`` of the arm with its fingers at ``opening`` (m) in :meth:`world` (``exclude``
        left out); ``held`` = (class, (4, 4) T_tcp_block) attaches that block to the tool as ``held_block``."""
        checker = CollisionChecker(self.models.with_opening(opening), self.world(exclude))
        if held is not None:
            cls_name, T_tcp_block = held
            size = np.asarray(CATALOG[cls_name].size, dtype=float)
            T = T_tcp_block @ pose(np.eye(3), [0.0, 0.0, size[2] / 2])
            checker.attach(HELD_BLOCK, [("box", tuple(size), T)])
        return checker
