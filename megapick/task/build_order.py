"""Build order of a construction: which brick next, and how the fingers reach past the bricks already built.

A brick can be placed once every brick it rests on is built (support first), and only with a grip whose
fingers clear the bricks built before it. A top-down grip across the brick's X (or Y, for square classes)
puts a finger beside each of the two gripped faces: while the fingers come down open they fill, on each side,
a slab from the face out to ``clearance / 2 + FINGER_THICKNESS`` (17 mm), as wide as the pads (20 mm), from
the fingertips up. A built brick's body or studs in that slab block the grip unless the fingertips can stay
above them: the tips are raised to 3 mm over the highest such obstacle while at least ``min_pad_contact`` of
the pads stays on the brick's faces (a brick of the top layer beside a lower brick's studs is gripped high).

:func:`plan_build_order` searches the order depth first: among the bricks whose supports are built, those
with the fewest grips left go first (a brick whose neighbours would block its fingers goes before them),
then the lower layers, then the bricks farther from the camera (so that a brick just placed never hides the
slot of the next one); a dead end backtracks, within ``max_nodes`` expansions. A design with no order gets
the reason of the brick that could not be placed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from megapick.errors import MegapickError
from megapick.model.catalog import PITCH, STUD_HEIGHT, STUD_OUTER_D
from megapick.model.design import Design, DesignBrick
from megapick.task.block_grasps import FINGER_THICKNESS
from megapick.task.grasps import (
    FINGERTIP_BELOW_TCP,
    PAD_HALF_WIDTH,
    GraspConfig,
    grasp_axes,
    grasp_offset,
    tcp_height,
)


@dataclass(frozen=True)
class BuildOrderConfig:
    """Settings of the build-order search.

    Attributes:
        clearance: finger opening minus brick width while the fingers come down (m), as the grasp settings'.
        tip_margin: raised fingertips stay this far above the highest obstacle under them (m).
        min_pad_contact: least height of the pads on the brick's faces with raised tips (m).
        side_margin: the finger slabs are grown by this on every side when tested against bricks (m).
        max_nodes: most expansions of the depth-first search.
    """

    clearance: float = GraspConfig.clearance
    tip_margin: float = 0.003
    min_pad_contact: float = 0.012
    side_margin: float = 0.001
    max_nodes: int = 20000

    def __post_init__(self) -> None:
        if self.clearance < 0 or self.tip_margin < 0 or self.min_pad_contact <= 0 or self.max_nodes < 1:
            raise MegapickError(f"bad build order settings: {self}")


@dataclass(frozen=True)
class BrickGrip:
    """A top-down grip of a brick at its place.

    Attributes:
        axis: the finger axis in the brick's frame (``"x"`` or ``"y"``, the grasp names' first letter).
        fingertip_height: fingertips this far above the brick's bottom (m), or None for the usual height.
    """

    axis: str
    fingertip_height: float | None = None

    def describe(self) -> str:
        tips = "" if self.fingertip_height is None else f", tips raised to {self.fingertip_height * 1000:.1f} mm"
        return f"across {self.axis}{tips}"


@dataclass(frozen=True)
class BuildStep:
    """One brick of the order, with its world pose and the grips its fingers have there."""

    brick: DesignBrick
    position: np.ndarray
    yaw: float
    grips: tuple[BrickGrip, ...]

    def describe(self) -> str:
        b = self.brick
        on = f" on {', '.join(b.supports)}" if b.supports else " on the table"
        return f"{b.id} ({b.cls}, level {b.level}{on}; grip {self.grips[0].describe()})"


@dataclass(frozen=True)
class BuildOrder:
    """The order of a design's bricks, or why there is none (``steps`` then end where the search got
    furthest)."""

    design: Design
    steps: tuple[BuildStep, ...]
    problem: str | None = None
    planning_s: float = 0.0
    nodes: int = 0

    @property
    def ok(self) -> bool:
        return self.problem is None

    def step(self, brick_id: str) -> BuildStep:
        for s in self.steps:
            if s.brick.id == brick_id:
                return s
        raise KeyError(brick_id)


def _boxes(brick: DesignBrick) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """Axis-aligned design-frame boxes of a built brick: its body and each stud (lo (2,), hi (2,), z0, z1)."""
    gap = PITCH - brick.block_class.size[0]  # outer sizes are 32n - 1 mm
    half = (np.asarray(brick.span, dtype=float) * PITCH - gap) / 2
    c = brick.centre
    out = [(c - half, c + half, brick.z, brick.top)]
    r = STUD_OUTER_D / 2
    for s in brick.block_class.studs:
        p = c + brick.rotation @ np.asarray(s, dtype=float)
        out.append((p - r, p + r, brick.top, brick.top + STUD_HEIGHT))
    return out


def finger_slabs(brick: DesignBrick, axis: str, clearance: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The two design-frame rectangles (lo (2,), hi (2,)) the open fingers fill beside ``brick`` for a grip
    across ``axis``."""
    cls = brick.block_class
    sx, sy, _ = cls.size
    depth = clearance / 2 + FINGER_THICKNESS
    if axis == "x":
        g = grasp_offset(cls)
        local = [((sx / 2, g - PAD_HALF_WIDTH), (sx / 2 + depth, g + PAD_HALF_WIDTH))]
        local.append(((-sx / 2 - depth, g - PAD_HALF_WIDTH), (-sx / 2, g + PAD_HALF_WIDTH)))
    else:
        local = [((-PAD_HALF_WIDTH, sy / 2), (PAD_HALF_WIDTH, sy / 2 + depth))]
        local.append(((-PAD_HALF_WIDTH, -sy / 2 - depth), (PAD_HALF_WIDTH, -sy / 2)))
    out = []
    for lo, hi in local:
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        pts = brick.centre + corners @ brick.rotation.T
        out.append((pts.min(axis=0), pts.max(axis=0)))
    return out


def brick_grips(
    brick: DesignBrick, built: Sequence[DesignBrick], config: BuildOrderConfig | None = None
) -> tuple[tuple[BrickGrip, ...], str]:
    """The grips of ``brick`` whose fingers clear the ``built`` bricks (usual tips first), and, when there is
    none, why."""
    config = config or BuildOrderConfig()
    cls = brick.block_class
    default_tip = tcp_height(cls, GraspConfig()) - FINGERTIP_BELOW_TCP
    highest_tip = cls.body_height - config.min_pad_contact
    boxes = [(b, box) for b in built for box in _boxes(b)]
    grips: list[BrickGrip] = []
    why: list[str] = []
    for axis, _angle, _width in grasp_axes(cls):
        need = default_tip
        blocked = None
        for lo, hi in finger_slabs(brick, axis, config.clearance):
            lo, hi = lo - config.side_margin, hi + config.side_margin
            for other, (blo, bhi, _z0, z1) in boxes:
                if np.any(hi <= blo) or np.any(bhi <= lo) or z1 <= brick.z:
                    continue
                tip = z1 - brick.z + config.tip_margin
                if tip > highest_tip:
                    blocked = other
                    break
                need = max(need, tip)
            if blocked is not None:
                break
        if blocked is not None:
            why.append(f"across {axis} the fingers would meet {blocked.id}")
            continue
        grips.append(BrickGrip(axis, None if need <= default_tip + 1e-9 else float(need)))
    grips.sort(key=lambda g: g.fingertip_height is not None)
    return tuple(grips), "; ".join(why)


def plan_build_order(
    design: Design, viewpoint: Sequence[float] | None = None, config: BuildOrderConfig | None = None
) -> BuildOrder:
    """An order in which every brick of ``design`` can be placed (see the module docstring).

    Args:
        design: the construction.
        viewpoint: (x, y) of the camera (world, m); bricks farther from it go first among equals.
        config: search settings.
    """
    config = config or BuildOrderConfig()
    t0 = time.perf_counter()
    bricks = list(design.bricks)
    far = {}
    for b in bricks:
        xy = design.to_world(b.centre)
        far[b.id] = -math.hypot(xy[0] - viewpoint[0], xy[1] - viewpoint[1]) if viewpoint is not None else 0.0
    nodes = 0
    best: list[DesignBrick] = []
    best_why = ""

    def search(built: list[DesignBrick], left: list[DesignBrick]) -> list[DesignBrick] | None:
        nonlocal nodes, best, best_why
        if not left:
            return built
        ids = {b.id for b in built}
        ready = [b for b in left if all(s in ids for s in b.supports)]
        options = []
        for b in ready:
            grips, why = brick_grips(b, built, config)
            if grips:
                options.append((len(grips), b.level, far[b.id], b.id, b))
            elif len(built) >= len(best):  # the deepest dead end so far: what a refusal reports
                best, best_why = list(built), f"{b.id} ({b.cls}) cannot be gripped: {why}"
        for *_key, b in sorted(options, key=lambda o: o[:4]):
            nodes += 1
            if nodes > config.max_nodes:
                return None
            found = search([*built, b], [x for x in left if x is not b])
            if found is not None:
                return found
        return None

    order = search([], bricks)
    if order is None:
        why = best_why or "no brick can be placed next"
        if nodes > config.max_nodes:
            why = f"search stopped after {config.max_nodes} expansions; last dead end: {why}"
        steps = tuple(_step(design, b, best[:i], config) for i, b in enumerate(best))
        return BuildOrder(design, steps, why, time.perf_counter() - t0, nodes)
    steps = tuple(_step(design, b, order[:i], config) for i, b in enumerate(order))
    return BuildOrder(design, steps, None, time.perf_counter() - t0, nodes)


def _step(design: Design, brick: DesignBrick, built: Sequence[DesignBrick], config: BuildOrderConfig) -> BuildStep:
    position, yaw = design.pose(brick)
    grips, _ = brick_grips(brick, built, config)
    return BuildStep(brick, position, yaw, grips)
