"""Task planner: destinations (target, stack, slot), unplaceable blocks with reasons, ordering, re-planning."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG, stack_pitch
from megapick.model.detected_block import DetectedBlock
from megapick.model.geometry import Footprint
from megapick.model.workcell import CAMERA_POSITION, DEFAULT_TARGETS, LEDGE, TABLE_TOP_Z
from megapick.task.task_planner import (
    TargetKind,
    TaskPlanner,
    TaskPlannerConfig,
    block_footprint,
    plan_order,
    tour_length,
    visible_first,
)

TOL = 1e-9


@dataclass(frozen=True)
class Target:
    x: float
    y: float
    yaw: float = 0.0
    stack: bool = True


@dataclass(frozen=True)
class Scen:
    name: str = "test"
    targets: dict = field(default_factory=lambda: {c: Target(x, y) for c, (x, y) in DEFAULT_TARGETS.items()})
    construction: object = None


def Det(  # noqa: N802 - reads like the type it builds
    id: str | None,  # noqa: A002
    cls: str,
    position: np.ndarray,
    yaw: float = 0.0,
    resting: str = "upright",
    confidence: float = 1.0,
    source_id: str | None = None,
) -> DetectedBlock:
    """A DetectedBlock from positional fields (yaw 0 by default)."""
    return DetectedBlock(
        id=id, cls=cls, position=position, yaw=yaw, resting=resting, confidence=confidence, source_id=source_id
    )


def det(i: str | None, cls: str, x: float, y: float, **kw) -> DetectedBlock:
    return Det(i, cls, np.array([x, y, TABLE_TOP_Z]), **kw)


def test_free_target_gets_the_class_target():
    tp = TaskPlanner(Scen())
    task = tp.next_task([det("a", "X1-Y2-Z2", 0.3, 0.5)], None, set(), tool_position=(0.6, 0.5))
    assert task is not None and task.kind is TargetKind.TARGET and task.stack_level == 0
    assert np.allclose(task.target_position, (*DEFAULT_TARGETS["X1-Y2-Z2"], TABLE_TOP_Z), atol=TOL)


# Z2: the body height plus the measured 0.4 mm; Z1: the underside (17.3 mm) is shallower than the studs
# (19.5 mm), so the block rests on the stud tops: 18.5 + 19.5 - 17.3 = 20.7 mm (pybullet: 0.0207) + 0.4 mm
@pytest.mark.parametrize(("cls", "pitch"), [("X1-Y2-Z2", 0.0379), ("X1-Y4-Z1", 0.0207 + 0.0004), ("X1-Y2-Z1", 0.0211)])
def test_occupied_target_stacks_at_the_class_pitch(cls, pitch):
    assert stack_pitch(CATALOG[cls]) == pytest.approx(pitch, abs=1e-9)
    tp = TaskPlanner(Scen())
    blocks = [det("a", cls, 0.3, 0.5), det("b", cls, 0.2, 0.3), det("c", cls, 0.4, 0.6)]
    done: set[str] = set()
    levels = []
    for _ in range(3):
        task = tp.next_task(blocks, None, done, tool_position=(0.5, 0.5))
        levels.append((task.stack_level, task.target_position[2], task.kind))
        # the robot moved it: the fresh detection sees it at its destination
        blocks = [b if b.id != task.block.id else replace(b, position=task.target_position.copy()) for b in blocks]
        done.add(task.block.id)
    assert [lv for lv, _, _ in levels] == [0, 1, 2]
    assert [k for _, _, k in levels] == [TargetKind.TARGET, TargetKind.STACK, TargetKind.STACK]
    for lv, z, _ in levels:
        assert z == pytest.approx(TABLE_TOP_Z + lv * pitch, abs=TOL)
    assert tp.next_task(blocks, None, done, tool_position=(0.5, 0.5)) is None


def _check_slot(tp: TaskPlanner, task, placed_cls: str) -> None:
    cls = CATALOG[task.block.cls]
    fp = Footprint(task.target_position[0], task.target_position[1], cls.size[0], cls.size[1], task.target_yaw)
    assert task.kind is TargetKind.SLOT and task.stack_level == 0
    assert task.target_position[2] == pytest.approx(TABLE_TOP_Z, abs=TOL)
    for p in tp.placed:
        c = CATALOG[p.cls]
        assert not fp.overlaps(Footprint(p.position[0], p.position[1], c.size[0], c.size[1], p.yaw)), p
    for name, t in tp.targets.items():
        if name != task.block.cls:
            c = CATALOG[name]
            assert not fp.overlaps(Footprint(t.x, t.y, c.size[0], c.size[1], t.yaw)), name
    assert not fp.overlaps(Footprint(0.5, 0.08, 1.0, 0.15)), "slot on the ledge"
    corners = fp.corners()
    assert np.all(corners[:, 0] >= 0) and np.all(corners[:, 0] <= 1) and np.all(corners[:, 1] >= LEDGE.upper[1])
    assert np.all(corners[:, 1] <= 0.8)
    t = tp.targets[task.block.cls]
    assert math.hypot(task.target_position[0] - t.x, task.target_position[1] - t.y) < 0.3


def test_non_stacking_target_uses_a_free_slot_that_overlaps_nothing():
    scen = Scen()
    scen.targets["X2-Y2-Z2"] = Target(0.947, 0.575, yaw=0.3, stack=False)
    tp = TaskPlanner(scen)
    blocks = [det(f"b{i}", "X2-Y2-Z2", 0.1 + 0.1 * i, 0.4) for i in range(4)]
    done: set[str] = set()
    kinds = []
    for _ in range(4):
        task = tp.next_task(blocks, None, done, tool_position=(0.5, 0.5))
        assert task is not None
        kinds.append(task.kind)
        if task.kind is TargetKind.SLOT:
            _check_slot(tp, task, "X2-Y2-Z2")
            assert "does not allow stacking" in task.reason
        blocks = [
            b if b.id != task.block.id else replace(b, position=task.target_position.copy(), yaw=task.target_yaw)
            for b in blocks
        ]
        done.add(task.block.id)
    assert kinds == [TargetKind.TARGET] + [TargetKind.SLOT] * 3
    assert tp.next_task(blocks, None, done, tool_position=(0.5, 0.5)) is None
    xy = [tuple(np.round(p.position[:2], 6)) for p in tp.placed]
    assert len(set(xy)) == 4


def test_full_stack_falls_back_to_a_slot():
    tp = TaskPlanner(Scen(), config=TaskPlannerConfig(max_stack_levels=2))
    blocks = [det(f"b{i}", "X1-Y1-Z2", 0.1 + 0.1 * i, 0.4) for i in range(3)]
    done: set[str] = set()
    tasks = []
    for _ in range(3):
        task = tp.next_task(blocks, None, done, tool_position=(0.5, 0.5))
        tasks.append(task)
        blocks = [b if b.id != task.block.id else replace(b, position=task.target_position.copy()) for b in blocks]
        done.add(task.block.id)
    assert [t.kind for t in tasks] == [TargetKind.TARGET, TargetKind.STACK, TargetKind.SLOT]
    _check_slot(tp, tasks[2], "X1-Y1-Z2")
    assert "max_stack_levels 2" in tasks[2].reason


def test_unknown_class_is_unplaceable_with_a_reason():
    tp = TaskPlanner(Scen())
    blocks = [det("u", "X9-Y9-Z9", 0.3, 0.5)]
    assert tp.next_task(blocks, None, set(), tool_position=(0.5, 0.5)) is None
    ((b, reason),) = tp.unplaceable(blocks)
    assert b.id == "u" and "unknown class 'X9-Y9-Z9'" in reason


def test_missing_target_offtable_target_and_lying_block_are_reported():
    scen = Scen()
    del scen.targets["X1-Y3-Z2"]
    scen.targets["X1-Y4-Z2"] = Target(1.2, 0.5)
    scen.targets["X2-Y2-Z2"] = Target(0.5, 0.08)  # on the ledge
    tp = TaskPlanner(scen)
    blocks = [
        det("n", "X1-Y3-Z2", 0.3, 0.5),
        det("o", "X1-Y4-Z2", 0.4, 0.5),
        det("l", "X1-Y2-Z1", 0.2, 0.4, resting="upside_down"),  # no sequence of put-downs turns it over
        det("e", "X2-Y2-Z2", 0.25, 0.6),
        det("ok", "X1-Y1-Z2", 0.3, 0.3),
    ]
    reasons = {b.id: r for b, r in tp.unplaceable(blocks)}
    assert set(reasons) == {"n", "o", "l", "e"}
    assert "no target for class 'X1-Y3-Z2'" in reasons["n"]
    assert "off the table" in reasons["o"] and "1.200" in reasons["o"]
    assert "upright" in reasons["l"] and "upside_down" in reasons["l"] and "half turn" in reasons["l"]
    assert "ledge" in reasons["e"]
    task = tp.next_task(blocks, None, set(), tool_position=(0.5, 0.5))
    assert task.block.id == "ok"


def test_a_lying_block_is_turned_upright_on_the_way_or_put_down_for_a_regrasp():
    tp = TaskPlanner(Scen())
    lying = det("l", "X1-Y2-Z2", 0.3, 0.5, resting="side_x_pos")
    task = tp.next_task([lying], None, set(), tool_position=(0.5, 0.5))
    assert task is not None and task.kind is TargetKind.TARGET and task.place_resting == "upright"
    assert task.grasps and task.sequence is not None and task.sequence.poses == ("side_x_pos", "upright")
    assert "turned upright" in task.reason
    flipped = det("f", "X2-Y2-Z2", 0.3, 0.55, resting="upside_down")
    other = det("o", "X1-Y1-Z2", 0.3, 0.65)
    tp = TaskPlanner(Scen())
    task = tp.next_task([flipped, other], None, set(), tool_position=(0.3, 0.5))
    assert task.block.id == "f" and task.kind is TargetKind.REGRASP
    assert task.sequence.regrasps == 1 and task.place_resting == task.sequence.poses[1]
    assert task.target_yaws is not None and len(task.target_yaws) == TaskPlannerConfig().spot_yaws
    # the spot is free: on the table, clear of the other block and of every target
    spot = block_footprint(det("s", "X2-Y2-Z2", *task.target_position[:2], resting=task.place_resting), CATALOG)
    assert not spot.overlaps(block_footprint(other, CATALOG))
    for t in Scen().targets.values():
        assert math.hypot(task.target_position[0] - t.x, task.target_position[1] - t.y) > 0.05
    assert all(a.kind in (TargetKind.REGRASP, TargetKind.TARGET) for a in task.alternatives)
    # with regrasps off, the lying blocks are reported instead
    tp = TaskPlanner(Scen(), config=TaskPlannerConfig(regrasp=False))
    ((b, reason),) = tp.unplaceable([lying])
    assert b is lying and "regrasps are off" in reason


def test_mark_failed_block_is_not_offered_again_even_with_new_ids():
    tp = TaskPlanner(Scen())
    blocks = [det(None, "X1-Y2-Z2", 0.3, 0.5), det(None, "X1-Y1-Z2", 0.6, 0.3)]
    first = tp.next_task(blocks, None, set(), tool_position=(0.3, 0.5))
    assert first.block.cls == "X1-Y2-Z2"
    tp.mark_failed(first.block, "no IK solution for any grasp")
    noisy = [replace(b, position=b.position + np.array([0.004, -0.003, 0.0])) for b in blocks]
    nxt = tp.next_task(noisy, None, set(), tool_position=(0.3, 0.5))
    assert nxt.block.cls == "X1-Y1-Z2"
    reasons = [r for _, r in tp.unplaceable(noisy)]
    assert reasons == ["no IK solution for any grasp"]


def test_detector_mode_recognises_placed_blocks_by_position():
    """Detections carry no ids: a block placed earlier is seen (with noise) at its target and not picked again."""
    tp = TaskPlanner(Scen())
    blocks = [det(None, "X1-Y2-Z2", 0.3, 0.5), det(None, "X1-Y3-Z2", 0.2, 0.4)]
    t1 = tp.next_task(blocks, None, set(), tool_position=(0.3, 0.5))
    moved = t1.target_position + np.array([0.003, 0.002, 0.0])
    fresh = [replace(b, position=moved) if b is t1.block else b for b in blocks]
    t2 = tp.next_task(fresh, None, {t1.key}, tool_position=t1.target_position)
    assert t2 is not None and t2.block.cls != t1.block.cls
    fresh2 = [replace(b, position=t2.target_position.copy()) if b is t2.block else b for b in fresh]
    assert tp.next_task(fresh2, None, {t1.key, t2.key}, tool_position=t2.target_position) is None


def _random_layout(rng: np.random.Generator, n: int) -> list[Det]:
    classes = list(CATALOG)
    out = []
    while len(out) < n:
        x, y = rng.uniform(0.04, 0.96), rng.uniform(0.23, 0.76)
        if math.hypot(x - 0.5, y - 0.35) < 0.15 or (x > 0.6 and y > 0.5):
            continue
        out.append(det(f"b{len(out)}", classes[int(rng.integers(len(classes)))], x, y))
    return out


def test_planned_order_is_never_longer_than_list_order():
    rng = np.random.default_rng(7)
    tp = TaskPlanner(Scen())
    gains = []
    for _ in range(20):
        blocks = _random_layout(rng, 6)
        task = tp.next_task(blocks, None, set(), tool_position=(0.68, 0.55))
        assert sorted(task.order) == sorted(b.id for b in blocks)
        assert task.tour_length <= task.list_length + 1e-9
        gains.append(task.list_length - task.tour_length)
    assert np.mean(gains) > 0.05  # metres saved on average over 20 random layouts


def test_exhaustive_is_optimal_and_two_opt_improves_nearest():
    rng = np.random.default_rng(3)
    for _ in range(10):
        n = 6
        picks, places = rng.uniform(0, 1, (n, 2)), rng.uniform(0, 1, (n, 2))
        start = rng.uniform(0, 1, 2)
        best = plan_order(start, picks, places, "exhaustive")
        near = plan_order(start, picks, places, "nearest")
        two = plan_order(start, picks, places, "auto", exhaustive_max=1)
        lb, ln, lt = (tour_length(start, picks, places, o) for o in (best, near, two))
        assert sorted(best) == list(range(n)) and sorted(two) == list(range(n))
        assert lb <= lt + 1e-9 and lt <= ln + 1e-9
        assert lb <= tour_length(start, picks, places, range(n)) + 1e-9
        brute = min(tour_length(start, picks, places, p) for p in itertools.permutations(range(n)))
        assert lb == pytest.approx(brute, abs=1e-9)


def test_full_replanning_loop_places_every_block_apart():
    rng = np.random.default_rng(11)
    tp = TaskPlanner(Scen())
    blocks = _random_layout(rng, 8)
    done: set[str] = set()
    tool = np.array([0.68, 0.55])
    for _ in range(8):
        task = tp.next_task(blocks, None, done, tool_position=tool)
        assert task is not None
        blocks = [
            b if b.id != task.block.id else replace(b, position=task.target_position.copy(), yaw=task.target_yaw)
            for b in blocks
        ]
        done.add(task.block.id)
        tool = task.target_position[:2]
    assert tp.next_task(blocks, None, done, tool_position=tool) is None
    assert len(tp.placed) == 8
    # same-class blocks stacked or slotted; distinct towers never overlap
    anchors = {}
    for p in tp.placed:
        anchors.setdefault((round(p.anchor[0], 6), round(p.anchor[1], 6)), []).append(p)
    for ps in anchors.values():
        assert len({p.cls for p in ps}) == 1
        assert sorted(p.level for p in ps) == list(range(len(ps)))


def test_tool_position_from_q_current_matches_explicit_position():
    from megapick.model.workcell import HOME_Q

    blocks = _random_layout(np.random.default_rng(5), 4)
    tp = TaskPlanner(Scen())
    t_q = tp.next_task(blocks, np.array(HOME_Q), set())
    xy = tp._robot.fk(np.array(HOME_Q))[:2, 3]
    assert np.allclose(xy, (0.68, 0.55), atol=0.05)  # the home tool position of workcell.md
    t_p = TaskPlanner(Scen()).next_task(blocks, None, set(), tool_position=xy)
    assert t_q.order == t_p.order


def test_misuse_raises():
    with pytest.raises(MegapickError, match="unknown task ordering 'fastest'"):
        TaskPlannerConfig(ordering="fastest")
    with pytest.raises(MegapickError, match="q_current or tool_position"):
        TaskPlanner(Scen()).next_task([det("a", "X1-Y1-Z2", 0.3, 0.3)], None, set())


def test_works_with_a_detector_block_without_id():
    b = DetectedBlock(id=None, cls="X1-Y2-Z1", position=np.array([0.3, 0.6, TABLE_TOP_Z]), yaw=0.2, source_id="s0")
    task = TaskPlanner(Scen()).next_task([b], None, set(), tool_position=(0.5, 0.5))
    assert task.key == b.key and task.kind is TargetKind.TARGET


def test_shaped_tops_are_not_stacked_by_default():
    for cfg, kind in ((TaskPlannerConfig(), TargetKind.SLOT), (TaskPlannerConfig(stack_shaped=True), TargetKind.STACK)):
        tp = TaskPlanner(Scen(), config=cfg)
        blocks = [det("a", "X1-Y3-Z2-FILLET", 0.3, 0.5), det("b", "X1-Y3-Z2-FILLET", 0.2, 0.4)]
        t1 = tp.next_task(blocks, None, set(), tool_position=(0.3, 0.5))
        blocks = [b if b.id != t1.block.id else replace(b, position=t1.target_position.copy()) for b in blocks]
        t2 = tp.next_task(blocks, None, {t1.block.id}, tool_position=(0.3, 0.5))
        assert t1.kind is TargetKind.TARGET and t2.kind is kind, (cfg, t2.reason)
        if kind is TargetKind.SLOT:
            assert "fillet top" in t2.reason
            _check_slot(tp, t2, "X1-Y3-Z2-FILLET")


def test_obstacles_take_put_down_blocks_where_they_were_put() -> None:
    """A detection lying on a put-down block's footprint (that block seen badly with the gripper over it)
    is replaced by the block where it was put; a neighbour touching it, and a block elsewhere, stay; the
    block being moved is left out."""
    from megapick.task.task_planner import obstacles_with_memory

    put = Det(None, "X1-Y2-Z2-TWINFILLET", np.array([0.947, 0.708, TABLE_TOP_Z]), math.pi / 2, source_id="tf")
    misread = Det(None, "X1-Y2-Z2-TWINFILLET", np.array([0.924, 0.721, TABLE_TOP_Z]), 1.66, "upside_down")
    # 31 mm wide across y at yaw pi/2: a neighbour 29 mm away in y overlaps it by 2 mm
    touching = Det(None, "X1-Y1-Z2", np.array([0.947, 0.708 + 0.031, TABLE_TOP_Z]), 0.0)
    elsewhere = Det(None, "X2-Y2-Z2", np.array([0.4, 0.4, TABLE_TOP_Z]), 0.2)
    moving = Det(None, "X1-Y3-Z2", np.array([0.6, 0.3, TABLE_TOP_Z]), 0.0)
    out = obstacles_with_memory([misread, touching, elsewhere, moving], moving, [put])
    assert out == [touching, elsewhere, put]
    # nothing put down yet: every other detection is an obstacle, the misread one too
    assert obstacles_with_memory([misread, touching, moving], moving, []) == [misread, touching]
    # a detection that only grazes the put-down block (under a quarter of its own footprint) stays
    graze = Det(None, "X1-Y2-Z2", np.array([0.947 + 0.052, 0.708, TABLE_TOP_Z]), math.pi / 2)  # 11 of 63 mm
    assert graze in obstacles_with_memory([graze], moving, [put])


def _target_print(cls: str, yaw: float = math.pi / 2) -> Footprint:
    x, y = DEFAULT_TARGETS[cls]
    sx, sy, _ = CATALOG[cls].size
    return Footprint(x, y, sx, sy, yaw)


ROW = ("X1-Y2-Z2", "X1-Y2-Z1", "X1-Y1-Z2")  # targets on y = 0.774 at x 0.79, 0.885, 0.9655: near to far


def test_visible_first_puts_a_target_hidden_from_the_camera_first():
    """The row y = 0.774 lies nearly along the camera's line of sight (bearings 7.7-8.8 deg): each target
    hides the ones behind it, so the far one goes first; a target at another bearing keeps its place."""
    view = CAMERA_POSITION[:2]
    prints = [_target_print(c) for c in (*ROW, "X1-Y3-Z2")]
    assert visible_first([0, 1, 2], view, prints[:3]) == [2, 1, 0]
    assert visible_first([3, 0, 1, 2], view, prints) == [3, 2, 1, 0]
    assert visible_first([0, 3, 1, 2], view, prints) == [3, 2, 1, 0]
    # seen from the side (x = 0.88, y = -1), the row's targets are side by side: any order stands
    side = (0.88, -1.0)
    for order in itertools.permutations(range(3)):
        assert visible_first(list(order), side, prints[:3]) == list(order)


def test_viewpoint_orders_the_row_far_to_near_and_none_keeps_the_tour_order():
    scen = Scen(targets={c: Target(x, y, math.pi / 2) for c, (x, y) in DEFAULT_TARGETS.items()})
    # picks near the camera's side of the table, the near row target's block nearest the tool
    blocks = [det(c, c, 0.2 + 0.1 * i, 0.45) for i, c in enumerate(ROW)]
    tool = np.array([0.1, 0.45])

    def issued(viewpoint):
        tp = TaskPlanner(scen, config=TaskPlannerConfig(viewpoint=viewpoint))
        out, bs, done, t = [], list(blocks), set(), tool
        while (task := tp.next_task(bs, None, done, tool_position=t)) is not None:
            out.append(task.block.cls)
            bs = [b if b.id != task.block.id else replace(b, position=task.target_position.copy()) for b in bs]
            done.add(task.block.id)
            t = task.target_position[:2]
        return out

    plain = issued(None)
    assert plain[0] == "X1-Y2-Z2"  # the tour order starts at the nearest pick
    assert issued(tuple(CAMERA_POSITION[:2])) == list(reversed(ROW))
