"""Task planner: which block to move next, where it goes, and which blocks cannot be done.

The planner is called again after every block with a fresh detection (re-planning, as the seed's
planner node did after each acknowledgement). Each call:

1. remembers the blocks the caller reports as done (``done``: their ids/keys) at the destination it
   gave them, and treats any detection near a remembered placement as that placed block (the
   detector gives no stable ids, so placed blocks are recognised by position and class);
2. sorts out the blocks it cannot do, each with a reason: unknown class, no target for the class,
   a target off the table or on the ledge, a resting pose that no sequence of put-downs turns upright
   (:mod:`megapick.task.regrasp`), low confidence, a reason the caller gave with
   :meth:`TaskPlanner.mark_failed` (e.g. unreachable), or no free place near the target;
3. orders the rest to shorten the tool's travel: the pick -> place leg of each block is fixed, so
   the order decides the place -> next-pick legs; an exact search (dynamic programming over
   subsets) up to ``TaskPlannerConfig.exhaustive_max`` blocks, else nearest-next improved by 2-opt / relocation;
   with ``TaskPlannerConfig.viewpoint`` set (the camera, when blocks are perceived from its image), a block
   whose target stands behind another waiting block's target as seen from there goes first
   (:func:`visible_first`), so that a block just put down is never hidden behind one put down before it
   and can be seen again if its placement must be retried;
4. gives the first block its destination: the class target; if a placed block occupies it, a
   level higher on that stack (:func:`stack_pitch`: 0.0379 m for Z2 bodies, 0.0211 m for Z1) when
   the target allows stacking and the class has a flat top, else the nearest free slot of a small
   grid around the target that overlaps no placed or waiting block, no other class's target, the
   ledge, the area below the robot base, and stays on the table;
5. a block that does not lie upright first gets the next step of its shortest regrasp sequence: carried
   straight to its destination when one transfer turns it upright, else put down in the sequence's next
   pose on a free spot of the table (:meth:`TaskPlanner.free_spots`: clear of the other blocks, every target,
   the ledge, the base and the table edge); the next call plans again from the pose measured there.

Distances are horizontal (xy) tool travel in metres; the cost is a proxy for cycle time.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG, BlockClass, stack_pitch
from megapick.model.design import Design
from megapick.model.detected_block import DetectedBlock
from megapick.model.geometry import Footprint, wrap_angle
from megapick.model.scenario import Scenario, TargetSpec
from megapick.model.workcell import BASE_KEEP_OUT_CENTER, BASE_KEEP_OUT_RADIUS, LEDGE, TABLE, TABLE_TOP_Z, Box
from megapick.task.build_order import BuildOrder, plan_build_order
from megapick.task.grasps import yaw_symmetry
from megapick.task.regrasp import RegraspPlanner, RegraspSequence
from planning.robot import RobotModel

log = logging.getLogger(__name__)


class TargetKind(Enum):
    """Where a task puts its block."""

    TARGET = "target"  # on the table at the class target
    STACK = "stack"  # on top of the blocks already placed at the class target
    SLOT = "slot"  # on a free slot next to the class target
    REGRASP = "regrasp"  # put down on a free spot in another resting pose, to be taken again (a regrasp)
    BRICK = "brick"  # a brick of the scenario's construction, at its place in the design


@dataclass(frozen=True)
class TaskPlannerConfig:
    """Options of the task planner.

    Attributes:
        ordering: ``"auto"`` (exact up to ``exhaustive_max`` blocks, else nearest-next + 2-opt),
            ``"nearest"`` (nearest-next only), ``"exhaustive"`` or ``"list"`` (detection order).
        exhaustive_max: most blocks for the exact order search (dynamic programming, 2^n n^2 steps).
        regrasp: turn blocks that do not lie upright with regrasps (:mod:`megapick.task.regrasp`); off: only
            upright blocks are moved, the others are reported.
        spot_radii: distances (m) from a block at which free spots for its put-downs are looked for (0: where it
            lies now).
        spot_angles: directions tried per distance.
        spot_yaws: yaws tried at a free spot (evenly spread over a full turn).
        spot_clearance: least free distance between a put-down's footprint and anything else (m).
        spot_reach: free spots lie within this horizontal distance of the robot base (m).
        min_confidence: detections below this score are not picked.
        max_stack_levels: most blocks in one tower (the base included).
        slot_gap: gap between neighbouring footprints of the slot grid (m).
        slot_rings: rings of the slot grid around the target (1 -> 8 slots, 2 -> 24).
        clearance: least free distance between a slot footprint and anything else (m).
        table_margin: least distance of a footprint from the table edge (m).
        placed_radius: a detection of the same class within this horizontal distance of a
            remembered placement is that placed block (m).
        occupied_radius: a target counts as occupied by a placed block within this distance (m).
        support_margin: a class target's centre must lie this far inside the table edge (m); its
            footprint may overhang (the course's default targets at y 0.774 overhang by 5.5 mm).
        stack_shaped: also stack CHAMFER / TWINFILLET / FILLET blocks (their sloped tops let a
            stacked block slide: 4-8 mm in pybullet, beyond the 5 mm tolerance), else use a slot.
        viewpoint: (x, y) of the camera that perceives the blocks (m), or None: when set, the order
            puts a block whose class target is behind another's, as seen from there, first (see
            :func:`visible_first`; with the detector, a block placed behind an earlier one was read
            as part of it and never retried).
    """

    ordering: str = "auto"
    exhaustive_max: int = 10
    regrasp: bool = True
    spot_radii: tuple[float, ...] = (0.0, 0.08, 0.13, 0.18, 0.25, 0.33, 0.42)
    spot_angles: int = 12
    spot_yaws: int = 8
    spot_clearance: float = 0.012
    spot_reach: float = 0.55
    min_confidence: float = 0.0
    max_stack_levels: int = 4
    slot_gap: float = 0.01
    slot_rings: int = 2
    clearance: float = 0.003
    table_margin: float = 0.005
    placed_radius: float = 0.025
    occupied_radius: float = 0.02
    support_margin: float = 0.01
    stack_shaped: bool = False
    viewpoint: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.ordering not in ("auto", "nearest", "exhaustive", "list"):
            raise MegapickError(f"unknown task ordering {self.ordering!r}; use auto, nearest, exhaustive or list")
        if self.max_stack_levels < 1 or self.slot_rings < 0 or self.exhaustive_max < 1:
            raise MegapickError(
                f"bad task planner limits: max_stack_levels={self.max_stack_levels}, "
                f"slot_rings={self.slot_rings}, exhaustive_max={self.exhaustive_max}"
            )


@dataclass(frozen=True)
class Task:
    """Move ``block`` to ``target_position`` with yaw ``target_yaw``.

    Attributes:
        block: the detection to pick.
        target_position: (3,) bottom-face centre of the block at its destination, world (m).
        target_yaw: destination yaw about the world z (rad).
        stack_level: 0 on the table, 1 on one block, ...
        reason: why this destination (target free, stacked on ..., slot because ...).
        kind: target, stack or slot.
        order: keys of the remaining placeable blocks in the planned order (this one first).
        tour_length: horizontal tool travel of the planned order from the current tool position (m).
        list_length: the same travel in detection (list) order, for comparison (m).
        place_resting: the resting pose the block is put down in (``"upright"`` but for a regrasp's put-down).
        grasps: names of the grasps that may carry the block (``megapick.task.block_grasps``); empty: the
            top-down grasps of an upright block.
        target_yaws: yaws to try at the destination (a free spot: any); ``None``: ``target_yaw`` and its
            equivalents.
        sequence: the regrasp sequence this step starts (``None`` for an upright block).
        alternatives: other first steps to plan, in order, when this one cannot be planned (another spot,
            another sequence).
        brick: the id of the construction's brick this task builds, or None.
        axes: finger axes of the top-down grasps allowed at the place (a brick's grips); empty: any.
        grip_height: fingertips this far above the block's bottom (m), or None (the usual height).
    """

    block: DetectedBlock
    target_position: np.ndarray
    target_yaw: float
    stack_level: int
    reason: str
    kind: TargetKind = TargetKind.TARGET
    order: tuple[str, ...] = ()
    tour_length: float = math.nan
    list_length: float = math.nan
    place_resting: str = "upright"
    grasps: tuple[str, ...] = ()
    target_yaws: tuple[float, ...] | None = None
    sequence: RegraspSequence | None = None
    alternatives: tuple[Task, ...] = ()
    brick: str | None = None
    axes: tuple[str, ...] = ()
    grip_height: float | None = None

    @property
    def key(self) -> str:
        return block_key(self.block)

    def options(self) -> tuple[Task, ...]:
        """This task, then its alternatives."""
        return (self, *self.alternatives)

    def describe(self) -> str:
        """The step as text: ``side_x_pos -> side_y_pos at a free spot (0.412, 0.533)`` or ``upright -> target``."""
        start = self.block.resting
        x, y = float(self.target_position[0]), float(self.target_position[1])
        where = f"a free spot ({x:.3f}, {y:.3f})" if self.kind is TargetKind.REGRASP else f"the {self.kind.value}"
        if self.kind is TargetKind.BRICK:
            where = f"brick {self.brick}"
        return f"{start} -> {self.place_resting} at {where}"


@dataclass(frozen=True)
class PlacedBlock:
    """A block the planner has put down (remembered between calls)."""

    key: str
    cls: str
    position: np.ndarray  # (3,) bottom-face centre
    yaw: float
    level: int
    anchor: tuple[float, float]  # xy of the stack it belongs to (the target or the slot)
    brick: str | None = None  # the construction's brick it is


def block_key(block: DetectedBlock | PlacedBlock) -> str:
    """Stable name of a detection or a placed block (``DetectedBlock.key``: the id, else the source id,
    else class and position)."""
    return block.key


def _keys(block: DetectedBlock) -> set[str]:
    return {k for k in (block.key, block.id, block.source_id) if k}


# --- 2-D geometry of footprints -----------------------------------------------------------------
def _box_footprint(box: Box) -> Footprint:
    lo, hi = box.lower, box.upper
    return Footprint((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[0] - lo[0], hi[1] - lo[1], 0.0)


TABLE_XY = (tuple(TABLE.lower[:2]), tuple(TABLE.upper[:2]))
LEDGE_FOOTPRINT = _box_footprint(LEDGE)
OFF_TABLE_DROP = 0.1  # m: a block this far below the table top has fallen off it (on the floor)


def _footprint(cls: BlockClass | None, x: float, y: float, yaw: float, resting: str = "upright") -> Footprint:
    if cls is None:
        return Footprint(x, y, 0.063, 0.063, yaw)  # unknown class: the widest footprint
    sx, sy, _ = cls.size
    pose = None
    if resting != "upright":
        try:
            pose = cls.resting_pose(resting)
        except MegapickError:
            pose = None
    if pose is not None:
        sx, sy = pose.footprint
    elif resting != "upright":
        m = max(cls.size)
        sx = sy = m  # unknown lying pose: a square of the longest side
    return Footprint(x, y, sx, sy, yaw)


def _dist(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.hypot(a[0] - b[0], a[1] - b[1]))


def block_footprint(block: DetectedBlock, catalog: Mapping[str, BlockClass] = CATALOG) -> Footprint:
    """The table footprint of a detected (``DetectedBlock``-like) block."""
    x, y = _block_centre(block, catalog)
    return _footprint(catalog.get(block.cls), x, y, float(block.yaw), block.resting)


def obstacles_with_memory(
    detected: Sequence[DetectedBlock], moving: DetectedBlock, put_down: Sequence[DetectedBlock], overlap: float = 0.25
) -> list[DetectedBlock]:
    """The blocks a motion must avoid: the blocks put down earlier in the run where they were put, and the
    other detections but those lying on a put-down block's footprint (at least ``overlap`` of their own
    footprint's area: that block seen badly, or something above it, as the gripper hovering there right
    after a place).

    Args:
        detected: a fresh frame's detections (``DetectedBlock``-like).
        moving: the detection being moved (left out).
        put_down: the blocks put down and verified so far, at the poses they were put at.
        overlap: see above.
    """
    marks = [block_footprint(b) for b in put_down]
    out = []
    for b in detected:
        if b is moving:
            continue
        fp = block_footprint(b)
        if any(fp.overlap_area(m) >= overlap * fp.area() for m in marks):
            continue
        out.append(b)
    return out + list(put_down)


def tour_length(start: Sequence[float], picks: np.ndarray, places: np.ndarray, order: Sequence[int]) -> float:
    """Horizontal tool travel (m): start -> pick -> place of each block in ``order``.

    Args:
        start: (2,) or (3,) tool position.
        picks: (n, 2+) pick positions.
        places: (n, 2+) place positions.
        order: permutation of range(n).
    """
    p = np.asarray(start, dtype=float)[:2]
    total = 0.0
    for i in order:
        total += _dist(p, picks[i]) + _dist(picks[i], places[i])
        p = places[i]
    return total


def _held_karp(link: np.ndarray, n: int) -> list[int]:
    """Exact shortest open path over ``n`` nodes from the start node ``n`` (dynamic programming over subsets).

    Args:
        link: (n + 1, n) cost from node i (row ``n`` = the start) to node j.

    Returns:
        The optimal visiting order. O(2^n n^2): about 2 ms for 8 blocks, 60 ms for 12.
    """
    full = 1 << n
    cost = np.full((full, n), np.inf)
    parent = np.full((full, n), -1, dtype=int)
    for j in range(n):
        cost[1 << j, j] = link[n, j]
    for mask in range(1, full):
        row = cost[mask]
        if not np.isfinite(row).any():
            continue
        for j in range(n):
            if mask & (1 << j):
                continue
            cand = row + link[:n, j]
            i = int(np.argmin(cand))
            nxt = mask | (1 << j)
            if cand[i] < cost[nxt, j]:
                cost[nxt, j], parent[nxt, j] = cand[i], i
    j = int(np.argmin(cost[full - 1]))
    order, mask = [], full - 1
    while j >= 0:
        order.append(j)
        i = int(parent[mask, j])
        mask ^= 1 << j
        j = i
    return order[::-1]


def visible_first(order: Sequence[int], viewpoint: Sequence[float], footprints: Sequence[Footprint]) -> list[int]:
    """``order`` changed as little as possible so that no footprint comes after one that hides it.

    Seen from ``viewpoint`` (x, y), footprint ``a`` hides ``b`` when ``a``'s centre is nearer and their
    ranges of bearing (the angles of their corners) overlap; then ``b`` must come first. Nearer is a
    strict order, so the constraint has no cycles: the result is the topological order that at each
    step takes the earliest block of ``order`` whose hidden ones are all placed.
    """
    v = np.asarray(viewpoint, dtype=float)[:2]
    n = len(footprints)
    dist = [math.hypot(f.x - v[0], f.y - v[1]) for f in footprints]
    ref = [math.atan2(f.y - v[1], f.x - v[0]) for f in footprints]
    # each footprint's range of bearing, as offsets from the bearing of its centre
    spans = []
    for f, r in zip(footprints, ref, strict=True):
        rel = [wrap_angle(math.atan2(q[1], q[0]) - r) for q in f.corners() - v]
        spans.append((min(rel), max(rel)))

    def hides(a: int, b: int) -> bool:
        g = wrap_angle(ref[b] - ref[a])  # b's bearing seen from a's
        return dist[a] < dist[b] and g + spans[b][0] < spans[a][1] and spans[a][0] < g + spans[b][1]

    behind = {a: {b for b in range(n) if b != a and hides(a, b)} for a in range(n)}
    out: list[int] = []
    left = list(order)
    while left:
        k = next(i for i in left if not (behind[i] - set(out)))
        out.append(k)
        left.remove(k)
    return out


def plan_order(
    start: Sequence[float], picks: np.ndarray, places: np.ndarray, method: str = "auto", exhaustive_max: int = 8
) -> list[int]:
    """An order of the blocks that shortens :func:`tour_length`.

    Args:
        start: (2,)/(3,) tool position; picks, places: (n, 2+) positions (m).
        method: ``"auto"``, ``"exhaustive"``, ``"nearest"`` or ``"list"``.
        exhaustive_max: ``"auto"`` searches all orders up to this many blocks.

    Returns:
        A permutation of range(n).
    """
    picks = np.asarray(picks, dtype=float)[:, :2] if len(picks) else np.zeros((0, 2))
    places = np.asarray(places, dtype=float)[:, :2] if len(places) else np.zeros((0, 2))
    n = len(picks)
    start2 = np.asarray(start, dtype=float)[:2]
    if n <= 1 or method == "list":
        return list(range(n))
    # cost of going from the end of block i (its place) to block j's pick; row n = the start
    ends = np.vstack([places, start2[None]])
    link = np.hypot(ends[:, None, 0] - picks[None, :, 0], ends[:, None, 1] - picks[None, :, 1])
    legs = np.hypot(picks[:, 0] - places[:, 0], picks[:, 1] - places[:, 1])

    def cost(order: Sequence[int]) -> float:
        c, prev = 0.0, n
        for i in order:
            c += link[prev, i]
            prev = i
        return c + float(legs.sum())

    if method == "exhaustive" or (method == "auto" and n <= exhaustive_max):
        return _held_karp(link, n)
    # nearest-next
    order, left, prev = [], set(range(n)), n
    while left:
        j = min(left, key=lambda k: (link[prev, k], k))
        order.append(j)
        left.remove(j)
        prev = j
    if method == "nearest":
        return order
    # improve with segment reversal (2-opt) and single-block relocation until no gain
    best_c = cost(order)
    improved = True
    while improved:
        improved = False
        for i in range(n - 1):
            for k in range(i + 1, n):
                cand = order[:i] + order[i : k + 1][::-1] + order[k + 1 :]
                c = cost(cand)
                if c < best_c - 1e-9:
                    order, best_c, improved = cand, c, True
        for i in range(n):
            for k in range(n):
                if i == k:
                    continue
                cand = order[:i] + order[i + 1 :]
                cand.insert(k, order[i])
                c = cost(cand)
                if c < best_c - 1e-9:
                    order, best_c, improved = cand, c, True
    return order


@dataclass
class _State:
    placed: list[PlacedBlock] = field(default_factory=list)
    issued: dict[str, Task] = field(default_factory=dict)
    failed: dict[str, tuple[str, float, float, str]] = field(default_factory=dict)  # key -> (cls, x, y, reason)


class TaskPlanner:
    """Sequences the blocks of a scenario (see the module docstring).

    Args:
        scenario: anything with ``targets: Mapping[str, TargetSpec]`` (class -> x, y, yaw, stack)
            and optionally ``name``.
        catalog: class name -> ``BlockClass`` (default: the 11 Megablock classes).
        config: options.
        robot: a ``planning.robot.RobotModel`` for the tool position of ``q_current``; built from
            the project's URDF when first needed if not given.
    """

    def __init__(
        self,
        scenario: Scenario,
        catalog: Mapping[str, BlockClass] = CATALOG,
        config: TaskPlannerConfig | None = None,
        robot: RobotModel | None = None,
    ) -> None:
        self.scenario = scenario
        self.targets: Mapping[str, TargetSpec] = dict(scenario.targets)
        self.catalog = catalog
        self.config = config or TaskPlannerConfig()
        self._robot = robot
        self._state = _State()
        self._target_problems = {c: self._check_target(c, t) for c, t in self.targets.items()}
        self.regrasp = RegraspPlanner()
        self.design: Design | None = scenario.construction
        self.build: BuildOrder | None = None
        if self.design is not None:
            self.build = plan_build_order(self.design, self.config.viewpoint)
            log.info(
                "build order of %s: %s", self.design.name, self.build.problem or [s.brick.id for s in self.build.steps]
            )

    # --- public API ------------------------------------------------------------------------------
    @property
    def placed(self) -> tuple[PlacedBlock, ...]:
        """Blocks put down so far (as reported done)."""
        return tuple(self._state.placed)

    def next_task(
        self,
        detected: Sequence[DetectedBlock],
        q_current: np.ndarray | None,
        done: Iterable[str] = (),
        *,
        tool_position: Sequence[float] | None = None,
    ) -> Task | None:
        """The next block to move and where, or ``None`` when no placeable block is left.

        Args:
            detected: the blocks of a fresh detection (``DetectedBlock``-like).
            q_current: (6,) current arm configuration (rad), used for the tool position.
            done: ids/keys of the blocks moved so far (those given by earlier tasks and verified).
            tool_position: (2,)/(3,) tool position in the world (m); overrides ``q_current``.

        Returns:
            The task, or ``None`` if every remaining block is done or unplaceable (see
            :meth:`unplaceable`).
        """
        self._sync_done(set(done))
        start = self._tool_xy(q_current, tool_position)
        waiting = self._waiting(detected)
        todo = [b for b in waiting if self._static_problem(b) is None]
        if self.design is not None:
            return self._next_brick(start, waiting, todo)
        while todo:
            picks = np.array([np.asarray(b.position, dtype=float)[:2] for b in todo])
            places = np.array([self._target_xy(b.cls) for b in todo])
            order = plan_order(start, picks, places, self.config.ordering, self.config.exhaustive_max)
            if self.config.viewpoint is not None:
                prints = [self._target_footprint(b.cls) for b in todo]
                order = visible_first(order, self.config.viewpoint, prints)
            first = todo[order[0]]
            others = [b for b in waiting if b is not first]
            dest = self._destination(first, others)
            if isinstance(dest, str):
                self.mark_failed(first, dest)
                todo.remove(first)
                continue
            pos, yaw, level, kind, reason = dest
            task = Task(
                block=first,
                target_position=pos,
                target_yaw=yaw,
                stack_level=level,
                reason=reason,
                kind=kind,
                order=tuple(block_key(todo[i]) for i in order),
                tour_length=tour_length(start, picks, places, order),
                list_length=tour_length(start, picks, places, range(len(todo))),
            )
            if first.resting != "upright":
                steps = self._regrasp_steps(task, others)
                if isinstance(steps, str):
                    self.mark_failed(first, steps)
                    todo.remove(first)
                    continue
                task = steps
            self._state.issued[task.key] = task
            log.debug("next task: %s -> %s (%s)", task.key, np.round(pos, 4), reason)
            return task
        return None

    def unplaceable(self, detected: Sequence[DetectedBlock]) -> list[tuple[DetectedBlock, str]]:
        """The detected blocks (not yet done) that cannot be moved, each with the reason."""
        out = []
        for b in self._waiting(detected):
            reason = self._static_problem(b)
            if reason is not None:
                out.append((b, reason))
        return out

    def mark_failed(self, block: DetectedBlock, reason: str) -> None:
        """Do not offer ``block`` again (e.g. it is unreachable or has no valid grasp), giving ``reason``."""
        p = np.asarray(block.position, dtype=float)
        for k in _keys(block):
            self._state.failed[k] = (block.cls, float(p[0]), float(p[1]), str(reason))

    def record_placed(self, task: Task, position: Sequence[float] | None = None, yaw: float | None = None) -> None:
        """Remember that ``task`` was carried out, at the measured ``position``/``yaw`` if given."""
        if any(p.key == task.key for p in self._state.placed):
            return
        pos = np.asarray(position if position is not None else task.target_position, dtype=float).copy()
        anchor = (float(task.target_position[0]), float(task.target_position[1]))
        self._state.placed.append(
            PlacedBlock(
                task.key,
                task.block.cls,
                pos,
                float(task.target_yaw if yaw is None else yaw),
                task.stack_level,
                anchor,
                task.brick,
            )
        )

    def is_placed(self, block: DetectedBlock) -> bool:
        """Whether a detection is a block the planner has put at its destination (by key, else class and place)."""
        return self._is_placed(block)

    @property
    def built(self) -> tuple[str, ...]:
        """Ids of the construction's bricks placed so far, in order."""
        return tuple(p.brick for p in self._state.placed if p.brick is not None)

    def next_brick(self) -> str | None:
        """The id of the construction's next brick in the build order (None: none left, or no construction)."""
        if self.build is None or not self.build.ok:
            return None
        built = set(self.built)
        return next((s.brick.id for s in self.build.steps if s.brick.id not in built), None)

    def record_put_down(self, task: Task) -> None:
        """Forget the regrasp put-down ``task`` once it is carried out: the block is not placed, and its next
        task is planned from its pose measured where it was put down."""
        self._state.issued.pop(task.key, None)

    # --- steps -----------------------------------------------------------------------------------
    def _sync_done(self, done: set[str]) -> None:
        for key, task in list(self._state.issued.items()):
            if key in done or _keys(task.block) & done:
                self.record_placed(task)
                del self._state.issued[key]

    def _tool_xy(self, q: np.ndarray | None, tool_position: Sequence[float] | None) -> np.ndarray:
        if tool_position is not None:
            return np.asarray(tool_position, dtype=float)[:2]
        if q is None:
            raise MegapickError("next_task needs q_current or tool_position, got neither")
        if self._robot is None:
            self._robot = RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME, load_geometry=False)
        return np.asarray(self._robot.fk(np.asarray(q, dtype=float)), dtype=float)[:2, 3]

    def _is_placed(self, b: DetectedBlock) -> bool:
        keys = _keys(b)
        p = np.asarray(b.position, dtype=float)
        for pl in self._state.placed:
            if pl.key in keys:
                return True
            if pl.cls == b.cls and _dist(pl.position, p) <= self.config.placed_radius:
                return True
        return False

    def _waiting(self, detected: Sequence[DetectedBlock]) -> list[DetectedBlock]:
        """Detections that are not blocks already placed."""
        return [b for b in detected if not self._is_placed(b)]

    def _failed_reason(self, b: DetectedBlock) -> str | None:
        for k in _keys(b):
            if k in self._state.failed:
                return self._state.failed[k][3]
        p = np.asarray(b.position, dtype=float)
        for cls, x, y, reason in self._state.failed.values():
            if cls == b.cls and math.hypot(p[0] - x, p[1] - y) <= self.config.placed_radius:
                return reason
        return None

    def _static_problem(self, b: DetectedBlock) -> str | None:
        cls = self.catalog.get(b.cls)
        if cls is None:
            return f"unknown class '{b.cls}' (the catalog has {len(self.catalog)} classes: {', '.join(self.catalog)})"
        x, y, z = (float(v) for v in np.asarray(b.position, dtype=float)[:3])
        if z < TABLE_TOP_Z - OFF_TABLE_DROP:
            return f"the block fell off the table: it lies {TABLE_TOP_Z - z:.2f} m below its top at ({x:.2f}, {y:.2f})"
        if self.design is not None:
            if self.build is not None and not self.build.ok:
                return f"the construction {self.design.name} cannot be built: {self.build.problem}"
            if b.cls not in self.design.classes:
                return f"class '{b.cls}' is not part of the construction {self.design.name}"
        elif b.cls not in self.targets:
            return f"no target for class '{b.cls}' in {self.scenario.name}"
        elif self._target_problems.get(b.cls):
            return self._target_problems[b.cls]
        resting = b.resting
        if resting != "upright":
            if not self.config.regrasp:
                return f"block rests '{resting}' and regrasps are off: only upright blocks are moved"
            if not self.regrasp.sequences(b.cls, resting):
                return self.regrasp.why_none(b.cls, resting)
        conf = float(b.confidence)
        if conf < self.config.min_confidence:
            return f"detection confidence {conf:.2f} below {self.config.min_confidence:.2f}"
        return self._failed_reason(b)

    def _check_target(self, cls_name: str, t: TargetSpec) -> str | None:
        cls = self.catalog.get(cls_name)
        x, y, yaw = float(t.x), float(t.y), float(t.yaw)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            return f"target of class '{cls_name}' is not finite: ({x}, {y}, yaw {yaw})"
        fp = _footprint(cls, x, y, yaw)
        (x0, y0), (x1, y1) = TABLE_XY
        m = self.config.support_margin
        if not (x0 + m <= x <= x1 - m and y0 + m <= y <= y1 - m):
            return (
                f"target ({x:.3f}, {y:.3f}) of class '{cls_name}' is off the table "
                f"(its centre must lie in x {x0 + m:g}..{x1 - m:g}, y {y0 + m:g}..{y1 - m:g})"
            )
        if not fp.inside_box((x0, y0), (x1, y1)):
            log.info("target (%.3f, %.3f) of class %s overhangs the table edge", x, y, cls_name)
        if fp.overlaps(LEDGE_FOOTPRINT):
            return f"target ({x:.3f}, {y:.3f}) of class '{cls_name}' is on the ledge (y < {LEDGE.upper[1]:.3f})"
        return None

    def _target_xy(self, cls_name: str) -> np.ndarray:
        t = self.targets[cls_name]
        return np.array([float(t.x), float(t.y)])

    def _target_footprint(self, cls_name: str) -> Footprint:
        t = self.targets[cls_name]
        return _footprint(self.catalog.get(cls_name), float(t.x), float(t.y), float(t.yaw))

    def _obstacles(self, block: DetectedBlock, others: Sequence[DetectedBlock]) -> list[tuple[Footprint, str]]:
        """Footprints a destination must not overlap (the block's own class target excluded)."""
        obs: list[tuple[Footprint, str]] = []
        for pl in self._state.placed:
            obs.append(
                (_footprint(self.catalog.get(pl.cls), pl.position[0], pl.position[1], pl.yaw), f"placed {pl.key}")
            )
        for o in others:
            obs.append((block_footprint(o, self.catalog), f"block {block_key(o)}"))
        for cname in self.targets:
            if cname == block.cls:
                continue
            obs.append((self._target_footprint(cname), f"target of {cname}"))
        return obs

    def _free(
        self, fp: Footprint, obstacles: Sequence[tuple[Footprint, str]], clearance: float | None = None
    ) -> str | None:
        """``None`` if ``fp`` is a valid place (``clearance`` from the obstacles, default the config's), else what
        is in the way."""
        c = self.config
        gap = c.clearance if clearance is None else clearance
        (x0, y0), (x1, y1) = TABLE_XY
        if not fp.inside_box((x0, y0), (x1, y1), c.table_margin):
            return "the table edge"
        if fp.overlaps(LEDGE_FOOTPRINT, c.clearance):
            return "the ledge"
        if fp.distance_to_point(BASE_KEEP_OUT_CENTER) < BASE_KEEP_OUT_RADIUS:
            return "the area below the robot base"
        for o, name in obstacles:
            if fp.overlaps(o, gap):
                return name
        return None

    def _destination(
        self, block: DetectedBlock, others: Sequence[DetectedBlock]
    ) -> tuple[np.ndarray, float, int, TargetKind, str] | str:
        """Where ``block`` goes: (position (3,), yaw, level, kind, reason), or the reason it has no place."""
        c = self.config
        cls = self.catalog[block.cls]
        t = self.targets[block.cls]
        tx, ty, tyaw = float(t.x), float(t.y), float(t.yaw)
        can_stack = bool(t.stack)
        here = _footprint(cls, tx, ty, tyaw)
        tower = [p for p in self._state.placed if math.hypot(p.anchor[0] - tx, p.anchor[1] - ty) <= c.occupied_radius]
        blockers = [
            block_key(o)
            for o in others
            if here.overlaps(_footprint(self.catalog.get(o.cls), o.position[0], o.position[1], float(o.yaw)))
        ]
        # blocks put down at a neighbouring target that reach over this one (the default targets of
        # X1-Y3-Z2-FILLET and X1-Y2-Z2-CHAMFER overlap by 13 mm, X2-Y2-Z2 and X1-Y4-Z1 by 10 mm): the place
        # descent would hit them, so the block goes to a free slot; blocks of the target's own tower stack
        neighbours = [
            p.key
            for p in self._state.placed
            if math.hypot(p.anchor[0] - tx, p.anchor[1] - ty) > c.occupied_radius
            and here.overlaps(_footprint(self.catalog.get(p.cls), p.position[0], p.position[1], float(p.yaw)))
        ]
        why_slot = ""
        if not tower and not blockers and not neighbours:
            return np.array([tx, ty, TABLE_TOP_Z]), tyaw, 0, TargetKind.TARGET, "class target is free"
        if blockers:
            why_slot = f"target occupied by {', '.join(blockers)} (not placed by the robot)"
        elif neighbours:
            why_slot = f"target overlapped by {', '.join(neighbours)}, placed at a neighbouring target"
        elif not can_stack:
            why_slot = f"target occupied by {tower[-1].key} and the target does not allow stacking"
        elif any(p.cls != block.cls for p in tower):
            why_slot = "target occupied by a block of another class"
        elif cls.shape != "plain" and not c.stack_shaped:
            why_slot = f"class {block.cls} has a {cls.shape} top, on which a stacked block slides (stack_shaped off)"
        elif len(tower) >= c.max_stack_levels:
            why_slot = f"the stack at the target has {len(tower)} blocks (max_stack_levels {c.max_stack_levels})"
        else:
            top = max(tower, key=lambda p: p.level)
            z = float(top.position[2]) + stack_pitch(self.catalog.get(top.cls, cls), cls)
            level = top.level + 1
            return (
                np.array([tx, ty, z]),
                tyaw,
                level,
                TargetKind.STACK,
                f"stacked on {top.key} (level {level}, z {z:.4f})",
            )
        # free slot on a grid around the target, nearest first, in the target's frame
        obstacles = self._obstacles(block, others)
        obstacles.append((here, "the class target"))
        sx, sy, _ = cls.size
        dx, dy = sx + c.slot_gap, sy + c.slot_gap
        cy_, sy_ = math.cos(tyaw), math.sin(tyaw)
        cells = [
            (i, j)
            for i in range(-c.slot_rings, c.slot_rings + 1)
            for j in range(-c.slot_rings, c.slot_rings + 1)
            if (i, j) != (0, 0)
        ]
        cells.sort(key=lambda ij: (math.hypot(ij[0] * dx, ij[1] * dy), ij))
        blocked: list[str] = []
        for i, j in cells:
            ox, oy = i * dx, j * dy
            x, y = tx + cy_ * ox - sy_ * oy, ty + sy_ * ox + cy_ * oy
            fp = _footprint(cls, x, y, tyaw)
            hit = self._free(fp, obstacles)
            if hit is None:
                return (
                    np.array([x, y, TABLE_TOP_Z]),
                    tyaw,
                    0,
                    TargetKind.SLOT,
                    f"free slot ({i:+d}, {j:+d}): {why_slot}",
                )
            blocked.append(hit)
        return f"no free place near the target of class '{block.cls}' ({why_slot}; {len(cells)} slots blocked)"

    # --- constructions ---------------------------------------------------------------------------
    def _next_brick(self, start: np.ndarray, waiting: list[DetectedBlock], todo: list[DetectedBlock]) -> Task | None:
        """The next brick of the build order and the nearest block of its class to build it (its grips as the
        task's alternatives), or None when the construction is complete or no block can build the next brick."""
        assert self.design is not None and self.build is not None
        brick_id = self.next_brick()
        if brick_id is None:
            return None
        step = self.build.step(brick_id)
        brick = step.brick
        pool = [b for b in todo if b.cls == brick.cls]
        pool.sort(key=lambda b: (float(np.hypot(*(np.asarray(b.position, dtype=float)[:2] - start))), block_key(b)))
        on = ", ".join(brick.supports) if brick.supports else "the table"
        # the grip's finger axis is checked in the brick's design frame: only the half turn (the gripper's flip)
        # keeps the fingers where they were checked, where the class's shape allows it
        flip = yaw_symmetry(self.catalog[brick.cls]) <= math.pi + 1e-9
        yaws = (step.yaw, wrap_angle(step.yaw + math.pi)) if flip else (step.yaw,)
        for first in pool:
            others = [b for b in waiting if b is not first]
            options = [
                Task(
                    block=first,
                    target_position=step.position.copy(),
                    target_yaw=step.yaw,
                    stack_level=brick.level,
                    reason=f"brick {brick.id} of {self.design.name} (level {brick.level}, on {on}; {g.describe()})",
                    kind=TargetKind.BRICK,
                    order=(block_key(first),),
                    brick=brick.id,
                    axes=(g.axis,),
                    grip_height=g.fingertip_height,
                    target_yaws=yaws,
                )
                for g in step.grips
            ]
            task = dataclasses.replace(options[0], alternatives=tuple(options[1:]))
            if first.resting != "upright":
                steps = self._regrasp_steps(task, others)
                if isinstance(steps, str):
                    self.mark_failed(first, steps)
                    continue
                task = steps
            self._state.issued[task.key] = task
            return task
        log.info("no block of class %s left to build brick %s", brick.cls, brick.id)
        return None

    # --- regrasps --------------------------------------------------------------------------------
    def _regrasp_steps(self, task: Task, others: Sequence[DetectedBlock]) -> Task | str:
        """The first step of each regrasp sequence of ``task.block`` (the shortest first), as one task with the
        others as its alternatives; or the reason there is none.

        A sequence of one transfer turns the block upright as it is put down at its destination; if that cannot
        be planned (the tilted gripper would meet a neighbour of the target, or the tilt is out of reach there),
        the same transfer turns it upright on a free spot, from where a top-down grasp takes it to the
        destination. A longer sequence first puts the block down on a free spot in its next pose.
        """
        block = task.block
        options: list[Task] = []
        spots: dict[str, list[tuple[float, float]]] = {}
        n = self.config.spot_yaws
        yaws = tuple(wrap_angle(float(block.yaw) + 2 * math.pi * k / n) for k in range(n))

        def put_down(seq: RegraspSequence, resting: str, why: str) -> list[Task]:
            if resting not in spots:
                spots[resting] = self.free_spots(block, resting, others)
            return [
                dataclasses.replace(
                    task,
                    target_position=np.array([x, y, TABLE_TOP_Z]),
                    target_yaw=float(block.yaw),
                    stack_level=0,
                    kind=TargetKind.REGRASP,
                    reason=f"regrasp: {why} ({seq.describe()})",
                    place_resting=resting,
                    grasps=seq.grasps[0],
                    target_yaws=yaws,
                    sequence=seq,
                )
                for x, y in spots[resting][:2]
            ]

        sequences = self.regrasp.sequences(block.cls, block.resting)
        for seq in sequences:
            if seq.transfers == 1:
                options.append(
                    dataclasses.replace(
                        task,
                        grasps=seq.grasps[0],
                        sequence=seq,
                        reason=f"{task.reason}; turned upright as it is put down ({seq.describe()})",
                    )
                )
                options += put_down(seq, "upright", "turned upright on a free spot, then taken top-down")
        for seq in sequences:
            if seq.transfers > 1:
                options += put_down(seq, seq.poses[1], f"put down {seq.poses[1]} on a free spot")
        if not options:
            if sequences:
                return f"no free spot on the table to put the block down for a regrasp (rests '{block.resting}')"
            return self.regrasp.why_none(block.cls, block.resting)
        return dataclasses.replace(options[0], alternatives=tuple(options[1:8]))

    def free_spots(
        self, block: DetectedBlock, resting: str, others: Sequence[DetectedBlock]
    ) -> list[tuple[float, float]]:
        """Free spots of the table (x, y footprint centres, m) where ``block`` can be put down in ``resting``
        at any yaw, nearest to the block first: clear of the other blocks, the blocks placed so far, every
        class target, the ledge, the area below the robot base and the table edge, within reach of the base.
        The block's own footprint counts as free (it is lifted first)."""
        c = self.config
        cls = self.catalog[block.cls]
        side = (
            max(cls.resting_pose(resting).footprint)
            if resting in {p.name for p in cls.resting_poses}
            else max(cls.size)
        )
        obstacles: list[tuple[Footprint, str]] = []
        for pl in self._state.placed:
            obstacles.append(
                (_footprint(self.catalog.get(pl.cls), pl.position[0], pl.position[1], pl.yaw), f"placed {pl.key}")
            )
        for o in others:
            if o is block:
                continue
            obstacles.append((block_footprint(o, self.catalog), f"block {block_key(o)}"))
        if self.design is None:
            for cname in self.targets:
                obstacles.append((self._target_footprint(cname), f"target of {cname}"))
        else:
            for b in self.design.bricks:
                (x, y, _), yaw = self.design.pose(b)
                obstacles.append((_footprint(self.catalog.get(b.cls), x, y, yaw), f"brick {b.id}"))
        centre = _block_centre(block, self.catalog)
        bx, by = BASE_KEEP_OUT_CENTER
        out = []
        for r in c.spot_radii:
            for k in range(1 if r == 0 else c.spot_angles):
                a = 2 * math.pi * k / c.spot_angles
                x, y = centre[0] + r * math.cos(a), centre[1] + r * math.sin(a)
                if math.hypot(x - bx, y - by) > c.spot_reach:
                    continue
                # a square that holds the footprint at any yaw
                fp = Footprint(x, y, side * math.sqrt(2), side * math.sqrt(2), 0.0)
                if self._free(fp, obstacles, c.spot_clearance) is None:
                    out.append((float(x), float(y)))
        return out


def _block_centre(block: DetectedBlock, catalog: Mapping[str, BlockClass]) -> tuple[float, float]:
    """The centre (x, y) of a block's footprint: its origin moved by the resting pose's centre offset."""
    p = np.asarray(block.position, dtype=float)
    cls = catalog.get(block.cls)
    if cls is None or block.resting not in {q.name for q in cls.resting_poses}:
        return float(p[0]), float(p[1])
    off = np.asarray(cls.resting_pose(block.resting).center_offset, dtype=float)
    c, s = math.cos(float(block.yaw)), math.sin(float(block.yaw))
    return float(p[0] + c * off[0] - s * off[1]), float(p[1] + s * off[0] + c * off[1])
