"""Grasps of a block in its own frame for every resting pose (megapick.task.block_grasps)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from megapick.model.catalog import CATALOG, TABLE_TOP_Z
from megapick.model.geometry import rot_z
from megapick.task.block_grasps import (
    BODY_HALF,
    BODY_SPAN,
    MAX_TILT,
    PAD_SLIDE,
    block_grasps,
    grasps_between,
    tilt,
    world_candidates,
)
from megapick.task.grasps import (
    FINGER_LENGTH,
    FINGERTIP_BELOW_TCP,
    MIN_TABLE_CLEARANCE,
    PAD_HALF_WIDTH,
    PAD_LENGTH,
    GraspConfig,
    grasp_candidates,
)


def _finger_corners(opening: float) -> np.ndarray:
    """Corners of both fingers, open to ``opening``, in the tcp frame (written out here, not shared with the module)."""
    out = []
    for side in (-1, 1):
        for x in (-PAD_HALF_WIDTH, PAD_HALF_WIDTH):
            for y in (opening / 2, opening / 2 + 0.011):
                for z in (FINGERTIP_BELOW_TCP - FINGER_LENGTH, FINGERTIP_BELOW_TCP):
                    out.append((x, side * y, z))
    return np.array(out)


@pytest.mark.parametrize("name", list(CATALOG))
def test_every_grasp_serves_its_poses_within_the_tilt_and_clear_of_the_table(name: str) -> None:
    cls = CATALOG[name]
    grasps = block_grasps(name)
    assert grasps, name
    cfg = GraspConfig()
    for g in grasps:
        R = g.T_block_tcp[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        axis = {"x": 0, "y": 1, "z": 2}[g.axis]
        assert abs(R[axis, 1]) == pytest.approx(1.0, abs=1e-12)  # the fingers close along the named axis
        assert g.width == pytest.approx(cls.size[axis], abs=1e-12)
        assert g.opening > g.width
        assert g.serves, g.name
        for resting in g.serves:
            rp = cls.resting_pose(resting)
            Rw = rot_z(0.4) @ rp.rotation
            assert tilt(Rw, g) <= MAX_TILT + 1e-6, (name, g.name, resting)
            # every finger corner at least the fingertip height above the table, the block resting there
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = Rw, [0.3, 0.5, TABLE_TOP_Z + rp.height]
            T_tcp = T @ g.T_block_tcp
            pts = _finger_corners(g.opening) @ T_tcp[:3, :3].T + T_tcp[:3, 3]
            # (top-down grasps of a low upright block go down to the grasp planner's 3 mm floor)
            floor = MIN_TABLE_CLEARANCE if np.allclose(g.approach, [0, 0, -1]) else cfg.fingertip_height
            assert pts[:, 2].min() >= TABLE_TOP_Z + floor - 1e-6, (name, g.name, resting)
        # the gripper body stays out of the block's bounding box: its centre lies outside the box grown by its
        # half-extents' smallest value (a necessary condition, checked independently of the separating-axis test)
        centre = g.T_block_tcp[:3, 3] + R @ np.array([0.0, 0.0, sum(BODY_SPAN) / 2])
        sx, sy, sz = cls.size
        inside = abs(centre[0]) < sx / 2 + min(BODY_HALF) and abs(centre[1]) < sy / 2 + min(BODY_HALF)
        inside = inside and -min(BODY_HALF) < centre[2] < sz + min(BODY_HALF)
        assert not inside, (name, g.name)


@pytest.mark.parametrize("name", list(CATALOG))
def test_the_upright_top_down_grasps_are_those_of_the_grasp_planner(name: str) -> None:
    cls = CATALOG[name]
    pos = np.array([0.3, 0.5, TABLE_TOP_Z])
    top = {c.name: c for c in grasp_candidates(cls, pos, 0.0)}
    down = [g for g in block_grasps(name) if np.allclose(g.approach, [0, 0, -1])]
    by_old_name = {f"{g.axis}{g.name.split('@')[0][1:]}": g for g in down if g.axis == "x"}
    for key, c in top.items():
        if key.startswith("x"):
            np.testing.assert_allclose(by_old_name[key].T_block_tcp, c.T_block_tcp, atol=1e-12)
    assert all(g.serves == {"upright"} for g in down)


def test_world_candidates_place_the_grasp_on_the_block() -> None:
    g = block_grasps("X1-Y2-Z2")[5]
    R = rot_z(1.1) @ CATALOG["X1-Y2-Z2"].resting_pose("side_x_pos").rotation
    p = np.array([0.4, 0.5, 0.9])
    (c,) = world_candidates("X1-Y2-Z2", p, R, (g,))
    np.testing.assert_allclose(c.T_tcp[:3, :3], R @ g.T_block_tcp[:3, :3], atol=1e-12)
    np.testing.assert_allclose(c.T_tcp[:3, 3], p + R @ g.T_block_tcp[:3, 3], atol=1e-12)


def test_a_lying_block_has_a_pivot_grasp_to_upright_and_turns_a_quarter() -> None:
    pivots = grasps_between("X1-Y2-Z2", "side_x_pos", "upright")
    assert pivots
    cls = CATALOG["X1-Y2-Z2"]
    for g in pivots:
        a = tilt(cls.resting_pose("side_x_pos").rotation, g)
        b = tilt(cls.resting_pose("upright").rotation, g)
        assert a == pytest.approx(math.pi / 4, abs=1e-9) and b == pytest.approx(math.pi / 4, abs=1e-9)


def test_no_grasp_turns_a_block_half_over_in_one_carry() -> None:
    # upside down -> upright is a half turn: the tool would have to tilt 90 degrees at both ends
    for name, cls in CATALOG.items():
        if "upside_down" in {p.name for p in cls.resting_poses}:
            assert grasps_between(name, "upside_down", "upright") == (), name


def test_a_block_standing_on_its_end_is_not_taken_at_its_middle() -> None:
    # X1-Y3-Z2 standing on an end is 95 mm tall: gripped at its middle by the tilted pivot that stands it upright,
    # the gripper body would meet its upper end; near the upper end it is clear
    pivots = grasps_between("X1-Y3-Z2", "side_y_pos", "upright")
    assert pivots
    assert all(g.name.endswith("-y") for g in pivots), [g.name for g in pivots]


@pytest.mark.parametrize("name", list(CATALOG))
def test_a_grasp_across_the_studs_has_its_pads_over_a_stud_row(name: str) -> None:
    """A finger of a ``z`` grasp presses the stud tops: the pads' centre lies within the stud rows along Y (a
    fillet's grasp near its low end, beside its single row, closed on the arc: 37 mm instead of 57)."""
    cls = CATALOG[name]
    ys = [float(s[1]) for s in cls.studs]
    across = [g for g in block_grasps(name) if g.axis == "z"]
    for g in across:
        d = g.T_block_tcp[:3, 2]
        # the pads' middle, on the tool axis; the tcp may have backed off along it by up to PAD_SLIDE
        y = float(g.T_block_tcp[1, 3] - (FINGERTIP_BELOW_TCP - PAD_LENGTH / 2) * d[1])
        tol = 0.0125 + PAD_SLIDE * abs(float(d[1]))  # a stud's radius, and the slide
        assert min(ys) - tol <= y <= max(ys) + tol, (g.name, y, ys)
    if len(ys) == 1:  # one stud row: no grasp near either end
        assert not any(g.name.endswith(("-y", "+y")) for g in across), [g.name for g in across]
    names = {g.name for g in block_grasps("X1-Y3-Z2")}
    assert {"z0@0-y", "z0@0+y"} <= names  # a plain 1x3's rows reach its ends: taken there too
