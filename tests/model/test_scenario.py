"""Scenario YAML: every shipped scenario loads and lays out cleanly; broken files give the right message."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from megapick.errors import ScenarioError
from megapick.model import catalog, workcell
from megapick.model.scenario import (
    CameraSpec,
    RobotLimits,
    Scenario,
    TargetSpec,
    Tolerances,
    list_scenarios,
    load_scenario,
    parse_scenario,
    table_region,
)

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "scenarios").glob("*.yaml"))
BAD = sorted((REPO / "tests" / "fixtures" / "scenarios_bad").glob("*.yaml"))
TABLE_TOP = workcell.TABLE_TOP_Z
LEDGE_Y = 0.155
BASE_XY = np.array([0.5, 0.35])


# --- an independent geometric model of a placed block (not the module's polygons) --------------
def _rect(p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Footprint of a placed block as a rectangle: centre (2,), two horizontal unit axes (2, 2), half sizes (2,).

    Every resting pose turns one block axis vertical, so the footprint of the bounding box is a
    rectangle spanned by the two other block axes.
    """
    size = np.asarray(catalog.CATALOG[p.cls].size)
    R = p.rotation
    vertical = int(np.argmax(np.abs(R[2, :])))
    assert abs(abs(R[2, vertical]) - 1.0) < 1e-6, f"{p.id}: no block axis is vertical: {R}"
    centre = (p.position + R @ np.array([0.0, 0.0, size[2] / 2]))[:2]
    horiz = [i for i in range(3) if i != vertical]
    axes = np.array([R[:2, i] for i in horiz])
    return centre, axes, size[horiz] / 2


def _sample(p, step: float = 0.001) -> np.ndarray:
    """Points (k, 2) on the boundary and inside of a block's footprint, about ``step`` apart on the boundary."""
    c, axes, half = _rect(p)
    n0, n1 = (max(2, int(math.ceil(2 * h / step)) + 1) for h in half)
    s0, s1 = np.linspace(-half[0], half[0], n0), np.linspace(-half[1], half[1], n1)
    g0, g1 = np.meshgrid(s0, s1, indexing="ij")
    mask = (
        (np.abs(g0) == half[0])
        | (np.abs(g1) == half[1])
        | ((np.arange(n0)[:, None] % 5 == 0) & (np.arange(n1) % 5 == 0))
    )
    local = np.stack([g0[mask], g1[mask]], axis=1)
    return c + local @ axes


def _inside(p, pts: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    c, axes, half = _rect(p)
    local = (pts - c) @ axes.T
    return np.all(np.abs(local) <= half - tol, axis=1)


def _check_layout(s: Scenario, seed: int) -> None:
    placements = s.layout(seed)
    assert len(placements) == s.block_count
    assert len({p.id for p in placements}) == len(placements), "block ids must be unique"
    samples = [_sample(p) for p in placements]
    for p, pts in zip(placements, samples, strict=True):
        assert pts[:, 0].min() >= -1e-9 and pts[:, 0].max() <= 1.0 + 1e-9, f"{p.id} off the table in x"
        assert pts[:, 1].max() <= 0.8 + 1e-9 and pts[:, 1].min() >= LEDGE_Y - 1e-9, (
            f"{p.id} off the table / on the ledge"
        )
        # resting on the table: the lowest bounding-box corner at the table top (within 1 mm)
        sx, sy, sz = catalog.CATALOG[p.cls].size
        corners = np.array([(a * sx / 2, b * sy / 2, z) for a in (-1, 1) for b in (-1, 1) for z in (0, sz)])
        zmin = (p.position + corners @ p.rotation.T)[:, 2].min()
        assert abs(zmin - TABLE_TOP) < 1e-3, f"{p.id}: lowest corner at z {zmin}"
        assert np.allclose(p.rotation.T @ p.rotation, np.eye(3), atol=1e-9)
    for i in range(len(placements)):
        for j in range(i):
            assert not _inside(placements[j], samples[i]).any(), f"{placements[i].id} overlaps {placements[j].id}"
            assert not _inside(placements[i], samples[j]).any(), f"{placements[j].id} overlaps {placements[i].id}"
    if s.random is not None:
        (x0, x1), (y0, y1) = s.random.region
        explicit = len(s.blocks)
        for k, (p, pts) in enumerate(zip(placements, samples, strict=True)):
            if k < explicit:
                continue
            assert pts[:, 0].min() >= x0 - 1e-9 and pts[:, 0].max() <= x1 + 1e-9, f"{p.id} outside region x"
            assert pts[:, 1].min() >= y0 - 1e-9 and pts[:, 1].max() <= y1 + 1e-9, f"{p.id} outside region y"
            for i, q in enumerate(samples):
                if i != k:
                    gap = np.min(np.linalg.norm(pts[:, None, :] - q[None, :, :], axis=2))
                    assert gap >= s.random.min_spacing - 1e-3, f"{p.id}: gap {gap:.4f} m < min_spacing"


# --- shipped scenarios ---------------------------------------------------------------------------
def test_the_required_scenarios_are_shipped() -> None:
    names = {p.stem for p in SCENARIOS}
    assert {"assignment1", "assignment2", "random_layout", "unreachable"} <= names
    assert list_scenarios() == SCENARIOS


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_loads_and_lays_out(path: Path) -> None:
    s = load_scenario(path)
    assert s.source == str(path) and s.name == path.stem
    for seed in range(5):
        _check_layout(s, seed)


def test_assignment1_keeps_its_explicit_pose() -> None:
    s = load_scenario(REPO / "scenarios" / "assignment1.yaml")
    (p,) = s.layout()
    assert p.cls == "X1-Y2-Z2" and p.id == "X1-Y2-Z2#1" and p.resting == "upright"
    assert np.allclose(p.position, [0.30, 0.55, TABLE_TOP], atol=1e-12)
    assert np.allclose(p.rotation[:, 2], [0, 0, 1], atol=1e-12)
    assert math.isclose(p.yaw, 0.5) and math.isclose(math.atan2(p.rotation[1, 0], p.rotation[0, 0]), 0.5)
    assert all(np.allclose(q.position, p.position) for q in (s.layout(k)[0] for k in range(4)))


def test_assignment2_is_five_upright_distinct_classes_for_every_seed() -> None:
    s = load_scenario(REPO / "scenarios" / "assignment2.yaml")
    assert s.random is not None and s.random.count == 5 and s.seed == 0
    for seed in range(20):
        blocks = s.layout(seed)
        assert len(blocks) == 5 and len({b.cls for b in blocks}) == 5
        for b in blocks:
            assert b.resting == "upright" and b.position[2] == pytest.approx(TABLE_TOP, abs=1e-12)
            assert np.allclose(b.rotation[:, 2], [0, 0, 1], atol=1e-12)


def _top_down_ik_exists(xyz: tuple[float, float, float], tries: int = 24) -> bool:
    """Whether some arm configuration puts the tcp at ``xyz`` with the tool pointing straight down (any yaw)."""
    from scipy.optimize import least_squares

    from megapick import ROBOT_SRDF, ROBOT_URDF
    from planning.robot import RobotModel

    robot = RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame="tcp")
    rng = np.random.default_rng(0)
    goal = np.asarray(xyz, dtype=float)

    def residual(q: np.ndarray) -> np.ndarray:
        T = robot.fk(q)
        return np.r_[T[:3, 3] - goal, T[:3, 2] - (0.0, 0.0, -1.0)]

    for _ in range(tries):
        res = least_squares(residual, robot.random_configuration(rng), bounds=(robot.lower, robot.upper))
        if np.linalg.norm(res.fun) < 1e-7:
            return True
    return False


def test_unreachable_scenario_has_one_target_the_tool_cannot_reach_from_above() -> None:
    s = load_scenario(REPO / "scenarios" / "unreachable.yaml")
    by_id = {p.id: p for p in s.layout()}
    assert set(by_id) == {"reachable", "unreachable"}
    bad, good = s.targets[by_id["unreachable"].cls], s.targets[by_id["reachable"].cls]
    assert math.dist((bad.x, bad.y), BASE_XY) < 0.05  # below the base, inside the ~0.105 m hole
    for z in (0.92, 1.10):  # place height and approach height
        assert not _top_down_ik_exists((bad.x, bad.y, z)), f"the target is reachable from above at z {z}"
    assert _top_down_ik_exists((good.x, good.y, 0.92))
    for p in by_id.values():  # both blocks can be picked
        assert _top_down_ik_exists((float(p.position[0]), float(p.position[1]), 0.92))


# --- random layouts --------------------------------------------------------------------------------
def _random(**random) -> Scenario:
    return parse_scenario({"version": 1, "random": random}, source="test.yaml")


def test_random_layouts_are_reproducible_and_differ_across_seeds() -> None:
    s = load_scenario(REPO / "scenarios" / "random_layout.yaml")
    a, b = s.layout(3), s.layout(3)
    assert a == b
    assert s.layout() == s.layout(s.seed)
    layouts = [s.layout(k) for k in range(6)]
    for i in range(len(layouts)):
        for j in range(i):
            assert layouts[i] != layouts[j]
            assert not np.allclose(layouts[i][0].position, layouts[j][0].position)


def test_keep_out_rules_hold_over_many_seeds() -> None:
    s = _random(count=6, classes="all")
    for seed in range(150):
        for p in s.layout(seed):
            pts = _sample(p)
            assert np.min(np.linalg.norm(pts - BASE_XY, axis=1)) >= 0.15 - 1e-3, f"seed {seed}: {p.id} under the base"
            assert not _inside(p, BASE_XY[None, :]).any(), f"seed {seed}: {p.id} covers the base axis"
            in_area = (pts[:, 0] > 0.6 + 1e-9) & (pts[:, 1] > 0.5 + 1e-9)
            assert not in_area.any(), f"seed {seed}: {p.id} in the target area"
            corner_inside = _inside(p, np.array([[0.6, 0.5]]), tol=-1e-9)
            assert not corner_inside.any(), f"seed {seed}: {p.id} covers the target area's corner"


def test_keep_out_rules_can_be_turned_off_and_resized() -> None:
    off = _random(count=6, keep_out={"base": False, "target_area": False, "targets": False})
    assert off.random == _random(count=6, keep_out=False).random
    r = off.random
    assert r.keep_out_base is None and r.keep_out_area is None and r.target_clearance is None
    on = _random(count=6, keep_out=True).random
    assert on == _random(count=6).random and on.keep_out_base.radius == 0.15 and on.target_clearance == 0.05
    near_base = in_area = 0
    for seed in range(60):
        for p in off.layout(seed):
            c = _rect(p)[0]
            near_base += np.linalg.norm(c - BASE_XY) < 0.12
            in_area += c[0] > 0.62 and c[1] > 0.52
    assert near_base > 0 and in_area > 0, "with the rules off, blocks must land in both areas sometimes"

    wide = _random(count=3, keep_out={"base": {"center": [0.4, 0.5], "radius": 0.25}})
    for seed in range(40):
        for p in wide.layout(seed):
            assert np.min(np.linalg.norm(_sample(p) - [0.4, 0.5], axis=1)) >= 0.25 - 1e-3


def test_a_small_keep_out_disc_is_never_covered() -> None:
    # blocks larger than the disc: a block covering the disc's centre is as wrong as one touching its rim
    s = _random(count=6, classes=["X2-Y2-Z2", "X1-Y4-Z2"], keep_out={"base": {"center": [0.45, 0.5], "radius": 0.005}})
    for seed in range(120):
        for p in s.layout(seed):
            assert not _inside(p, np.array([[0.45, 0.5]]), tol=-0.005).any(), f"seed {seed}: {p.id} covers the disc"


def test_random_blocks_keep_clear_of_class_targets() -> None:
    s = parse_scenario(
        {
            "version": 1,
            "random": {"count": 5, "keep_out": {"target_area": False}},
            "targets": {"X1-Y2-Z2": {"x": 0.3, "y": 0.5}},
        },
        source="t.yaml",
    )
    pts = np.array([(t.x, t.y) for t in s.targets.values()])
    for seed in range(40):
        for p in s.layout(seed):
            d = np.linalg.norm(_sample(p)[:, None, :] - pts[None, :, :], axis=2).min()
            assert d >= 0.05 - 1e-3


def test_orientation_any_draws_stable_resting_poses() -> None:
    s = _random(count=6, orientation="any", min_spacing=0.03)
    seen: set[str] = set()
    for seed in range(30):
        for p in s.layout(seed):
            cls = catalog.CATALOG[p.cls]
            names = [r.name for r in cls.resting_poses]
            assert p.resting in names
            pose = cls.resting_pose(p.resting)
            assert np.allclose(p.rotation, catalog.block_pose(cls, 0, 0, p.yaw, p.resting)[1], atol=1e-9)
            assert p.position[2] == pytest.approx(TABLE_TOP + pose.height, abs=1e-9)
            seen.add(p.resting)
    assert "upright" in seen and len(seen) >= 3


def test_random_ids_do_not_collide_with_explicit_ones() -> None:
    s = parse_scenario(
        {
            "version": 1,
            "blocks": [{"class": "X1-Y2-Z2", "id": "X1-Y2-Z2#1", "pose": {"x": 0.2, "y": 0.7}}],
            "random": {"count": 4, "classes": ["X1-Y2-Z2"]},
        }
    )
    ids = [p.id for p in s.layout()]
    assert ids == ["X1-Y2-Z2#1", "X1-Y2-Z2#2", "X1-Y2-Z2#3", "X1-Y2-Z2#4", "X1-Y2-Z2#5"]
    for seed in range(10):  # random blocks keep min_spacing from the explicit one too
        _check_layout(s, seed)


def test_impossible_count_fails_at_layout_with_the_seed() -> None:
    s = _random(count=5, classes=["X2-Y2-Z2"], region={"x": [0.05, 0.40], "y": [0.55, 0.76]}, min_spacing=0.03)
    with pytest.raises(ScenarioError) as e:
        _random(count=10, classes=["X2-Y2-Z2"], region={"x": [0.04, 0.40], "y": [0.5, 0.76]}, min_spacing=0.03)
    assert e.value.field == "random.count" and e.value.value == 10 and "could not place 10 blocks" in str(e.value)
    assert len(s.layout(1)) == 5


# --- explicit blocks -----------------------------------------------------------------------------
def _blocks(*blocks: dict) -> Scenario:
    return parse_scenario({"version": 1, "blocks": list(blocks)}, source="blocks.yaml")


def test_rotated_footprints_not_bounding_boxes_decide_overlap() -> None:
    # Two long blocks turned 45 deg, side by side: their axis-aligned boxes overlap, the blocks do not.
    d = 0.045  # m between centres, across the long axes (blocks are 31 mm wide)
    yaw = math.pi / 4
    n = np.array([math.cos(yaw), math.sin(yaw)])  # the block x axis (across)
    a, b = np.array([0.4, 0.5]), np.array([0.4, 0.5]) + d * n
    s = _blocks(
        {"class": "X1-Y4-Z2", "pose": {"x": float(a[0]), "y": float(a[1]), "yaw": yaw}},
        {"class": "X1-Y4-Z2", "pose": {"x": float(b[0]), "y": float(b[1]), "yaw": yaw}},
    )
    assert len(s.layout()) == 2
    with pytest.raises(ScenarioError, match=r"overlaps blocks\[0\]") as e:
        _blocks(
            {"class": "X1-Y4-Z2", "pose": {"x": float(a[0]), "y": float(a[1]), "yaw": yaw}},
            {"class": "X1-Y4-Z2", "pose": {"x": float(b[0]), "y": float(b[1]), "yaw": -yaw}},
        )
    assert e.value.field == "blocks[1].pose"


def test_touching_blocks_are_allowed_but_not_interpenetrating() -> None:
    w = catalog.CATALOG["X1-Y2-Z2"].size[0]
    ok = _blocks(
        {"class": "X1-Y2-Z2", "pose": [0.3, 0.5, 0.0]},
        {"class": "X1-Y2-Z2", "pose": [0.3 + w, 0.5, 0.0]},
    )
    assert len(ok.layout()) == 2
    with pytest.raises(ScenarioError, match="overlaps"):
        _blocks({"class": "X1-Y2-Z2", "pose": [0.3, 0.5, 0.0]}, {"class": "X1-Y2-Z2", "pose": [0.3 + w - 0.001, 0.5]})


def test_block_edges_of_the_table_and_ledge() -> None:
    half = catalog.CATALOG["X1-Y2-Z2"].size[1] / 2
    _blocks({"class": "X1-Y2-Z2", "pose": {"x": 0.5, "y": LEDGE_Y + half + 1e-4}})
    with pytest.raises(ScenarioError, match="on the ledge"):
        _blocks({"class": "X1-Y2-Z2", "pose": {"x": 0.5, "y": LEDGE_Y + half - 1e-3}})
    _blocks({"class": "X1-Y2-Z2", "pose": {"x": 0.5, "y": 0.8 - half - 1e-4}})
    with pytest.raises(ScenarioError, match="off the table"):
        _blocks({"class": "X1-Y2-Z2", "pose": {"x": 0.5, "y": 0.8 - half + 1e-3}})
    # turned by 90 deg the same block fits closer to the ledge
    _blocks({"class": "X1-Y2-Z2", "pose": {"x": 0.5, "y": LEDGE_Y + half - 1e-3, "yaw": math.pi / 2}})


def test_full_orientations() -> None:
    cls = catalog.CATALOG["X1-Y3-Z2"]
    side = next(r for r in cls.resting_poses if r.name != "upright")
    s = _blocks(
        {"class": "X1-Y3-Z2", "pose": {"x": 0.3, "y": 0.5, "yaw": 0.4, "resting": side.name}},
        {"class": "X1-Y2-Z2", "pose": {"x": 0.5, "y": 0.6, "rpy": [0.0, 0.0, 0.7]}},
        {"class": "X2-Y2-Z2", "pose": {"x": 0.2, "y": 0.3, "rpy": [0.3, 0.2, 0.1]}},
    )
    a, b, c = s.layout()
    pos, R = catalog.block_pose(cls, 0.3, 0.5, 0.4, side.name)
    assert a.resting == side.name and np.allclose(a.position, pos) and np.allclose(a.rotation, R)
    assert b.resting == "upright" and b.yaw == pytest.approx(0.7) and b.position[2] == pytest.approx(TABLE_TOP)
    assert c.resting == "custom" and np.allclose(c.position[:2], [0.2, 0.3])
    sx, sy, sz = catalog.CATALOG["X2-Y2-Z2"].size
    corners = np.array([(i * sx / 2, j * sy / 2, z) for i in (-1, 1) for j in (-1, 1) for z in (0, sz)])
    assert (c.position + corners @ c.rotation.T)[:, 2].min() == pytest.approx(TABLE_TOP, abs=1e-9)


def test_colours() -> None:
    s = _blocks(
        {"class": "X1-Y2-Z2", "pose": [0.2, 0.5], "color": "red"},
        {"class": "X1-Y2-Z2", "pose": [0.3, 0.5], "color": "#00ff80"},
        {"class": "X1-Y2-Z2", "pose": [0.4, 0.5], "color": [0.1, 0.2, 0.3]},
        {"class": "X1-Y2-Z2", "pose": [0.5, 0.6], "color": [0.1, 0.2, 0.3, 0.5]},
        {"class": "X2-Y2-Z2", "pose": [0.2, 0.7]},
    )
    cols = [p.color for p in s.layout()]
    assert cols[1] == pytest.approx((0.0, 1.0, 128 / 255, 1.0))
    assert cols[2] == pytest.approx((0.1, 0.2, 0.3, 1.0)) and cols[3] == pytest.approx((0.1, 0.2, 0.3, 0.5))
    assert cols[4] == pytest.approx(catalog.CATALOG["X2-Y2-Z2"].color)
    assert all(len(c) == 4 and all(0 <= v <= 1 for v in c) for c in cols)


# --- the other sections ----------------------------------------------------------------------------
def test_defaults() -> None:
    s = _blocks({"class": "X1-Y2-Z2", "pose": [0.3, 0.5]})
    assert s.planner == "rrtconnect" and s.perception == "detector" and s.seed == 0
    assert s.robot == RobotLimits() and s.tolerances == Tolerances()
    assert set(s.targets) == set(catalog.CLASS_NAMES)
    for c, (x, y) in workcell.DEFAULT_TARGETS.items():
        assert s.targets[c] == TargetSpec(x, y, math.pi / 2, True)
    cam = s.camera
    assert (cam.width, cam.height, cam.hfov, cam.renderer) == (1920, 1080, workcell.CAMERA_HFOV, "auto")
    assert cam.region == table_region() and cam == CameraSpec(region=table_region())
    assert np.allclose(cam.rotation, workcell.camera_rotation()) and np.allclose(cam.position, workcell.CAMERA_POSITION)


def test_targets_merge_with_the_defaults() -> None:
    s = parse_scenario(
        {
            "version": 1,
            "blocks": [{"class": "X1-Y2-Z2", "pose": [0.3, 0.5]}],
            "targets": {"X1-Y2-Z2": {"x": 0.5, "y": 0.7, "yaw": 1.0, "stack": False}, "X2-Y2-Z2": [0.8, 0.45, 0.2]},
        }
    )
    assert s.targets["X1-Y2-Z2"] == TargetSpec(0.5, 0.7, 1.0, False)
    assert s.targets["X2-Y2-Z2"] == TargetSpec(0.8, 0.45, 0.2, True)
    assert s.targets["X1-Y1-Z2"] == TargetSpec(*workcell.DEFAULT_TARGETS["X1-Y1-Z2"])


def test_default_targets_lie_on_the_table_apart_from_each_other() -> None:
    s = _blocks({"class": "X1-Y2-Z2", "pose": [0.3, 0.5]})
    # a block of each class at its target: a valid layout (on the table, off the ledge, no overlaps)
    at_targets = _blocks(*({"class": c, "pose": {"x": t.x, "y": t.y, "yaw": t.yaw}} for c, t in s.targets.items()))
    _check_layout(at_targets, 0)
    rects = [_sample(p) for p in at_targets.layout()]
    gaps = [np.linalg.norm(a[:, None] - b[None], axis=2).min() for i, a in enumerate(rects) for b in rects[:i]]
    assert min(gaps) > 0.02, "default targets need room between them for the fingers"
    with pytest.raises(ScenarioError, match="overlaps the target of X1-Y2-Z2") as e:
        parse_scenario({"version": 1, "blocks": [{"class": "X1-Y2-Z2", "pose": [0.3, 0.5]}],
                        "targets": {"X2-Y2-Z2": [0.80, 0.76]}})  # fmt: skip
    assert e.value.field == "targets.X2-Y2-Z2"


def test_table_region_sees_the_whole_table() -> None:
    W, H = 1920, 1080
    u0, v0, u1, v1 = table_region()
    assert 0 <= u0 < u1 <= W and 0 <= v0 < v1 <= H
    assert (u1 - u0) * (v1 - v0) < 0.5 * W * H, "the crop should be much smaller than the sensor"
    R, t = workcell.camera_rotation(), np.array(workcell.CAMERA_POSITION)
    f = (W / 2) / math.tan(workcell.CAMERA_HFOV / 2)
    for x in np.linspace(0, 1, 5):
        for y in np.linspace(0, 0.8, 5):
            pc = R.T @ (np.array([x, y, TABLE_TOP]) - t)
            u, v = f * pc[0] / pc[2] + (W - 1) / 2, f * pc[1] / pc[2] + (H - 1) / 2
            assert u0 <= u < u1 and v0 <= v < v1, (x, y, u, v)
    half = parse_scenario(
        {"version": 1, "camera": {"width": 960, "height": 540}, "blocks": [{"class": "X1-Y2-Z2", "pose": [0.3, 0.5]}]}
    )
    assert half.camera.region == pytest.approx(
        tuple(c / 2 for c in (u0, v0, u1, v1)), abs=6
    )  # 8 px margin at both sizes


def test_camera_region_modes_and_robot_limit_vectors() -> None:
    base = {"version": 1, "blocks": [{"class": "X1-Y2-Z2", "pose": [0.3, 0.5]}]}
    full = parse_scenario({**base, "camera": {"region": "full"}})
    assert full.camera.region is None and full.camera.image_size == (1920, 1080)
    crop = parse_scenario({**base, "camera": {"region": [100, 50, 900, 650], "renderer": "tiny", "depth_noise": 0.0}})
    assert crop.camera.region == (100, 50, 900, 650) and crop.camera.image_size == (800, 600)
    # built in Python: "table" stays symbolic and is computed for the spec's own resolution
    assert CameraSpec().region == "table" and CameraSpec().resolved_region() == table_region()
    small = CameraSpec(width=960, height=540)
    u0, v0, u1, v1 = small.resolved_region()
    assert 0 <= u0 < u1 <= 960 and 0 <= v0 < v1 <= 540 and small.image_size == (u1 - u0, v1 - v0)
    assert CameraSpec(region="full").region is None
    lim = parse_scenario({**base, "robot": {"velocity": [1, 2, 3, 3, 3, 3], "acceleration": 2.5}}).robot
    assert np.allclose(lim.vector("velocity"), [1, 2, 3, 3, 3, 3]) and np.allclose(lim.vector("acceleration"), 2.5)
    assert lim.vector("jerk").shape == (6,)


def test_with_overrides() -> None:
    s = load_scenario(REPO / "scenarios" / "assignment2.yaml")
    t = s.with_overrides(planner="seed-linear", perception="oracle", seed=7)
    assert (t.planner, t.perception, t.seed) == ("seed-linear", "oracle", 7)
    assert (s.planner, s.perception, s.seed) == ("rrtconnect", "detector", 0)
    assert t.layout() == s.layout(7)
    for kw, field in (({"perception": "yolo"}, "perception"), ({"seed": -1}, "seed"), ({"planner": ""}, "planner")):
        with pytest.raises(ScenarioError) as e:
            s.with_overrides(**kw)
        assert e.value.field == field
    with pytest.raises(ScenarioError, match="unknown override"):
        s.with_overrides(colour="red")
    with pytest.raises(ScenarioError, match="distinct classes need at least 12"):
        s.with_overrides(random=dataclasses.replace(s.random, count=12))
    with pytest.raises(ScenarioError, match="could not place 11 blocks"):
        s.with_overrides(random=dataclasses.replace(s.random, count=11, region=((0.04, 0.4), (0.5, 0.76))))


def test_scenarios_are_frozen() -> None:
    s = load_scenario(REPO / "scenarios" / "assignment1.yaml")
    with pytest.raises(AttributeError):
        s.planner = "rrt"  # type: ignore[misc]
    p = s.layout()[0]
    with pytest.raises(ValueError):
        p.position[0] = 1.0


# --- broken files --------------------------------------------------------------------------------
def _expectations(path: Path) -> dict[str, str]:
    exp = dict(re.findall(r"^# expect-(field|value|problem): (.*)$", path.read_text(), re.M))
    assert set(exp) == {"field", "value", "problem"}, f"{path.name} needs expect-field/-value/-problem comments"
    return exp


def test_there_is_a_broken_file_for_every_required_case() -> None:
    names = {p.stem for p in BAD}
    required = {
        "unknown_top_key", "unknown_nested_key", "wrong_type_seed", "unknown_class", "overlapping_blocks",
        "off_table_block", "block_on_ledge", "bad_orientation_mode", "negative_count", "impossible_count_area",
        "impossible_count_packing", "not_a_mapping", "invalid_yaml", "bad_colour_name",
    }  # fmt: skip
    assert required <= names, required - names


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.stem)
def test_broken_file_gives_the_expected_message(path: Path) -> None:
    exp = _expectations(path)
    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    msg = str(e.value)
    assert e.value.file == str(path) and msg.startswith(str(path))
    assert e.value.field == exp["field"], msg
    assert f"field '{exp['field']}'" in msg
    assert exp["value"] in msg, msg
    assert exp["problem"] in msg, msg


def test_missing_file() -> None:
    path = REPO / "tests" / "fixtures" / "no_such_scenario.yaml"
    with pytest.raises(ScenarioError, match="file not found") as e:
        load_scenario(path)
    assert str(path) in str(e.value) and e.value.field == "(file)"
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario(REPO / "scenarios")


def test_parse_scenario_names_the_source() -> None:
    with pytest.raises(ScenarioError) as e:
        parse_scenario({"version": 1, "blocks": [{"class": "nope", "pose": [0.3, 0.5]}]}, source="mine")
    assert str(e.value).startswith("mine: field 'blocks[0].class'") and "'nope'" in str(e.value)
    with pytest.raises(ScenarioError, match="expected a mapping"):
        parse_scenario(["not", "a", "mapping"])  # type: ignore[arg-type]


def test_the_documented_example_is_valid(tmp_path: Path) -> None:
    doc = (REPO / "docs" / "scenario.md").read_text()
    example = re.search(r"```yaml\n(.*?)```", doc, re.S)
    assert example is not None, "docs/scenario.md must hold a full ```yaml example"
    path = tmp_path / "example.yaml"
    path.write_text(example.group(1))
    s = load_scenario(path)
    assert s.name == "my_layout" and s.random is not None and s.random.count == 4 and len(s.blocks) == 3
    assert s.robot.holding_acceleration_scale == 0.5 and s.camera.region == table_region()
    for seed in range(3):
        _check_layout(s, seed)
