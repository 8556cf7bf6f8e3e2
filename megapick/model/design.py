"""Constructions on the stud grid: the bricks of a design, where each stands, and what rests on what.

A design places bricks on a grid of stud cells (``PITCH`` = 32 mm): brick ``at: [x, y, level]`` covers
the cells ``x .. x + w - 1`` by ``y .. y + h - 1`` of layer ``level``, where ``w x h`` is the class's stud
count (``nx x ny``), swapped when the brick is turned a quarter (``yaw`` 90 or 270 deg). The grid's corner
(cell (0, 0)'s outer corner) stands at the design's ``origin`` on the table, turned by its ``yaw`` about
the vertical. A brick above level 0 rests on the bricks of the level below whose cells it shares; the
height of its bottom follows from theirs and :func:`megapick.model.catalog.stack_pitch` (37.9 mm per Z2
layer), so a design never states heights.

Reading and checking design files is :mod:`megapick.model.scenario.design_file`; this module is the geometry.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from megapick.model.catalog import CATALOG, PITCH, BlockClass
from megapick.model.geometry import rot_z, wrap_angle
from megapick.model.workcell import TABLE_TOP_Z

QUARTER_TURNS = (0, 90, 180, 270)

Cell = tuple[int, int]


@dataclass(frozen=True)
class DesignBrick:
    """One brick of a design.

    Attributes:
        id: its name in the design (``b3``, ``tower_ne``).
        cls: block class name.
        x, y: grid cell of its corner with the smallest x and y (stud units, design frame).
        level: layer, 0 on the table.
        yaw: quarter turn in the design frame (degrees: 0, 90, 180, 270).
        color: RGBA in [0, 1], or None for the class colour.
        z: height of its bottom above the table top (m), from the bricks below.
        supports: ids of the bricks it rests on (empty on the table).
    """

    id: str
    cls: str
    x: int
    y: int
    level: int
    yaw: int = 0
    color: tuple[float, float, float, float] | None = None
    z: float = 0.0
    supports: tuple[str, ...] = ()

    @property
    def block_class(self) -> BlockClass:
        return CATALOG[self.cls]

    @property
    def span(self) -> tuple[int, int]:
        """Cells covered along the design's x and y."""
        c = self.block_class
        return (c.nx, c.ny) if self.yaw in (0, 180) else (c.ny, c.nx)

    @property
    def cells(self) -> frozenset[Cell]:
        """The grid cells under the brick."""
        w, h = self.span
        return frozenset((self.x + i, self.y + j) for i in range(w) for j in range(h))

    @property
    def centre(self) -> np.ndarray:
        """(2,) centre of the footprint in the design frame (m)."""
        w, h = self.span
        return np.array([(self.x + w / 2) * PITCH, (self.y + h / 2) * PITCH])

    @property
    def rotation(self) -> np.ndarray:
        """(2, 2) design <- block rotation."""
        return rot_z(math.radians(self.yaw))[:2, :2]

    @property
    def stud_cells(self) -> frozenset[Cell]:
        """The cells with a stud of this brick (a chamfer or a fillet has studs on part of its top only)."""
        out = set()
        for s in self.block_class.studs:
            p = self.centre + self.rotation @ np.asarray(s, dtype=float)
            out.add((int(math.floor(p[0] / PITCH)), int(math.floor(p[1] / PITCH))))
        return frozenset(out)

    @property
    def top(self) -> float:
        """Height of the body's top above the table top (m)."""
        return self.z + float(self.block_class.body_height)


@dataclass(frozen=True)
class Design:
    """A construction: its bricks and where it stands (see the module docstring).

    Attributes:
        name: the design's name.
        source: the file it was read from (named by errors).
        description: free text.
        origin: (x, y) world position of the grid's corner (m).
        yaw: rotation of the grid about the vertical (degrees).
        bricks: the bricks, as written (heights and supports filled in).
    """

    name: str
    source: str
    description: str
    origin: tuple[float, float]
    yaw: float
    bricks: tuple[DesignBrick, ...]

    def __iter__(self) -> Iterator[DesignBrick]:
        return iter(self.bricks)

    def __len__(self) -> int:
        return len(self.bricks)

    def brick(self, brick_id: str) -> DesignBrick:
        """The brick called ``brick_id`` (KeyError if none)."""
        for b in self.bricks:
            if b.id == brick_id:
                return b
        raise KeyError(brick_id)

    @property
    def classes(self) -> Counter[str]:
        """How many bricks of each class the design needs."""
        return Counter(b.cls for b in self.bricks)

    @property
    def levels(self) -> int:
        return 1 + max(b.level for b in self.bricks)

    def to_world(self, p: np.ndarray) -> np.ndarray:
        """Design-frame points (..., 2) -> world xy (m)."""
        R = rot_z(math.radians(self.yaw))[:2, :2]
        return np.asarray(p, dtype=float) @ R.T + np.asarray(self.origin, dtype=float)

    def pose(self, brick: DesignBrick) -> tuple[np.ndarray, float]:
        """World pose of a brick: its block-frame origin (bottom-face centre, (3,), m) and yaw (rad)."""
        xy = self.to_world(brick.centre)
        return np.array([xy[0], xy[1], TABLE_TOP_Z + brick.z]), wrap_angle(math.radians(self.yaw + brick.yaw))

    def footprint(self, brick: DesignBrick, grow: float = 0.0) -> np.ndarray:
        """(4, 2) world corners of the brick's footprint (its body's outline, 32n - 1 mm), grown by ``grow`` (m)."""
        sx, sy, _ = brick.block_class.size
        hx, hy = sx / 2 + grow, sy / 2 + grow
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return self.to_world(brick.centre + local @ brick.rotation.T)

    def above(self, brick: DesignBrick) -> tuple[DesignBrick, ...]:
        """The bricks that rest on ``brick``."""
        return tuple(b for b in self.bricks if brick.id in b.supports)
