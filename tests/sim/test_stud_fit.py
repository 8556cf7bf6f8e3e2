"""The stud fit of stacked bricks: cross walls in the catalog, and what the fit does in pybullet.

A brick in running bond (an X1-Y2-Z2 over one stud of each of two X1-Y2-Z2 side by side) is jolted
(``Cell.jolt``) and pushed (``Cell.push``) with and without the fit (``Cell(stud_fit=False)``). The
course below is fixed to the table (mass 0, as on a baseplate): a table jolt then reaches only the
upper brick, and its displacement is measured against the course below. Measured (pybullet 3.2.7,
240 Hz, friction 0.8 on blocks, 0.5 on the table, products 0.64 block-block and 0.4 block-table):

- seated: bottom 37.49 mm above the bottom of the course below, with and without the fit;
- jolt along the wall, 0.3 m/s: 1.08 mm with the fit (the 1.05 mm play at the end walls), 6.5 mm
  without (v^2 / (2 * 0.64 * g) = 7.2 mm); 0.6 m/s: 1.08 mm and 27.3 mm;
- jolt across the wall: 0.3 m/s: 0.00 mm with the fit, 0.01 mm without (the narrow brick rocks on its
  edge rather than slides); 0.6 m/s: 0.76 mm with the fit, 75 mm without (it falls off the wall);
- push at the centre of mass, 2 N for 0.5 s: <= 1.10 mm with the fit (along and across), metres
  without; without the fit the upper brick starts to slide between 0.62 and 0.64 N along the wall
  (0.64 * 0.1 kg * g = 0.63 N) and tips over from 0.55 N across it;
- an X1-Y4-Z2 across three X1-Y2-Z2 (the castle of assignment 4), one stud in each of three cells and
  its fourth cell empty: a 0.6 m/s jolt towards the empty cell moves it 2.16 mm with the cross walls
  (their 2.15 mm play), 27.3 mm without them;
- a whole wall jolted at 0.3 m/s (nothing fixed) slides 10.8 mm on the table as one (v^2 / (2 * 0.4 * g)
  = 11.5 mm), with and without the fit: friction between bricks (0.64) exceeds the table's (0.4), so a
  jolt of the table alone never separates the courses.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest

from megapick.errors import MegapickError
from megapick.model import catalog
from megapick.model.catalog import (
    BODY_Z2,
    CATALOG,
    CLASS_NAMES,
    PITCH,
    SHELL,
    STACK_PITCH_Z2,
    STUD_HEIGHT,
    STUD_OUTER_D,
    BlockClass,
    block_pose,
)
from megapick.model.workcell import TABLE_TOP_Z
from megapick.sim.cell import GRAVITY, Cell

BRICK = "X1-Y2-Z2"
X0, Y0 = 0.3, 0.5  # the first brick of the course below; away from the arm
HOLD_TOL = 0.0015  # m: a seated brick moves less than this relative to the course below
SEAT_TOL = 0.001  # m
DROP = 0.001  # m above its seat when spawned
R_STUD = STUD_OUTER_D / 2
PLAY_OUTER = PITCH / 2 - 0.0005 - SHELL - R_STUD  # 1.05 mm: stud to a side or end wall
PLAY_CROSS = PITCH / 2 - SHELL / 2 - R_STUD  # 2.15 mm: stud to a cross wall

EXPECTED_WALLS = {
    "X1-Y1-Z2": 0,
    "X1-Y2-Z1": 1,
    "X1-Y2-Z2": 1,
    "X1-Y3-Z2": 2,
    "X1-Y4-Z1": 3,
    "X1-Y4-Z2": 3,
    "X2-Y2-Z2": 2,
}


# --- catalog ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", CLASS_NAMES)
def test_cross_walls_per_class(name):
    cls = CATALOG[name]
    walls = cls.cross_walls
    assert len(walls) == (EXPECTED_WALLS.get(name, 0) if cls.shape == "plain" else 0)
    pieces = cls.collision_pieces
    assert pieces[len(pieces) - len(walls) :] == walls  # appended last: the other pieces keep their index
    X, Y, _ = cls.size
    for w in walls:
        assert w.kind == "box" and np.allclose(w.pose[:3, :3], np.eye(3))
        lo, hi = w.points().min(axis=0), w.points().max(axis=0)
        assert lo[2] == pytest.approx(0.0, abs=1e-12) and hi[2] == pytest.approx(cls.body_height - SHELL, abs=1e-12)
        thin = np.argmin(hi - lo)
        assert (hi - lo)[thin] == pytest.approx(SHELL, abs=1e-12)
        centre = (lo + hi) / 2
        assert math.remainder(centre[thin] + (cls.nx, cls.ny)[thin] * PITCH / 2, PITCH) == pytest.approx(0, abs=1e-12)
        # spans the cavity from wall to wall
        other = 1 - thin
        assert (hi - lo)[other] == pytest.approx((X, Y)[other] - 2 * SHELL, abs=1e-12)


def test_the_square_brick_gets_two_crossing_walls():
    a, b = CATALOG["X2-Y2-Z2"].cross_walls
    assert a.size[1] == pytest.approx(SHELL) and b.size[0] == pytest.approx(SHELL)  # normal to Y, normal to X
    assert np.allclose(a.pose[:2, 3], 0.0) and np.allclose(b.pose[:2, 3], 0.0)  # both through the centre


def _clearance(wall, stud_xy) -> float:
    """Horizontal gap (m) from a stud of radius R_STUD at stud_xy to the box ``wall`` (negative: they overlap)."""
    lo, hi = wall.points().min(axis=0)[:2], wall.points().max(axis=0)[:2]
    d = np.maximum(np.abs(np.asarray(stud_xy) - (lo + hi) / 2) - (hi - lo) / 2, 0.0)
    return float(np.linalg.norm(d)) - R_STUD


@pytest.mark.parametrize("name", [n for n, k in EXPECTED_WALLS.items() if k])
def test_cross_walls_clear_the_studs_of_a_brick_seated_below(name):
    """Seated at the stacking pitch, a stud of the brick below stands in the middle of a cell: it overlaps
    the cross walls in z, and clears each of them by 2.15 mm, more than the 1.05 mm play that the outer
    walls leave it, so the fit never rests on a cross wall."""
    cls = CATALOG[name]
    stud_z = (BODY_Z2 - STACK_PITCH_Z2, BODY_Z2 + STUD_HEIGHT - STACK_PITCH_Z2)  # in the upper brick's frame
    for w in cls.cross_walls:
        z = w.points()[:, 2]
        assert z.min() < stud_z[1] and z.max() > stud_z[0]  # the check below is the one that matters
        for centre in cls.studs:  # a stud below is seated under every cell, whatever the bond
            gap = _clearance(w, centre)
            assert gap > PLAY_OUTER + 0.001, (centre, gap)
            assert gap == pytest.approx(PLAY_CROSS, abs=1e-9) or gap > PLAY_CROSS
    # must-fail counterpart: a brick misplaced by half a pitch has a stud right under a cross wall
    w = cls.cross_walls[0]
    assert _clearance(w, w.pose[:2, 3]) < -0.01


# --- physics ---------------------------------------------------------------------------------------
def _add(cell: Cell, bid: str, name: str, x: float, y: float, yaw: float, z: float, fixed: bool) -> int:
    pos, R = block_pose(CATALOG[name], x, y, yaw, surface_z=z)
    body = cell.add_block(SimpleNamespace(id=bid, cls=name, position=pos, rotation=R, color=None))
    if fixed:  # mass 0: part of the table, as on a baseplate
        p.changeDynamics(body, -1, mass=0.0, physicsClientId=cell.client)
    return body


def _running_bond(stud_fit: bool, fixed: bool = True) -> Cell:
    """Course below: "a" at (X0, Y0) and "b" one brick further along +y (1 mm apart); "top" one pitch along,
    over the +y stud of "a" and the -y stud of "b"; all with their long axis along the world y."""
    cell = Cell(stud_fit=stud_fit)
    _add(cell, "a", BRICK, X0, Y0, 0.0, TABLE_TOP_Z, fixed)
    _add(cell, "b", BRICK, X0, Y0 + 2 * PITCH, 0.0, TABLE_TOP_Z, fixed)
    _add(cell, "top", BRICK, X0, Y0 + PITCH, 0.0, TABLE_TOP_Z + BODY_Z2 + DROP, False)
    cell.settle(480)
    return cell


def _relative(cell: Cell, upper: str = "top", ref: str = "a") -> np.ndarray:
    """Position (3,) of ``upper``'s block frame relative to ``ref``'s (world axes), m."""
    return cell.block_pose(upper)[0] - cell.block_pose(ref)[0]


@pytest.fixture(params=[True, False], ids=["fit", "no_fit"])
def bond(request):
    cell = _running_bond(request.param)
    yield cell, request.param
    cell.close()


def test_running_bond_brick_settles_seated(bond):
    cell, fit = bond
    rel = _relative(cell)
    assert BODY_Z2 - SEAT_TOL <= rel[2] <= STACK_PITCH_Z2 + SEAT_TOL, rel
    assert np.linalg.norm(rel[:2] - [0.0, PITCH]) < PLAY_OUTER + 0.0002, rel
    assert cell.block_pose("top")[1][2, 2] > math.cos(math.radians(1.0))
    # the model without the fit has no studs: its top is flat at the body height
    lo, hi = p.getAABB(cell.blocks["a"].body, physicsClientId=cell.client)
    assert hi[2] - lo[2] == pytest.approx(BODY_Z2 + (STUD_HEIGHT if fit else 0.0), abs=0.0005)


ALONG, ACROSS = (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)


@pytest.mark.parametrize("speed", [0.3, 0.6])
@pytest.mark.parametrize("direction", [ALONG, ACROSS, (0.0, -1.0), (-1.0, 0.0)], ids=["+y", "+x", "-y", "-x"])
def test_jolt_moves_a_seated_brick_less_than_its_play(direction, speed):
    cell = _running_bond(True)
    try:
        before = _relative(cell)
        steps = cell.jolt(speed * np.asarray(direction), bodies=[cell.blocks["top"].body], settle_s=1.0)
        assert steps == 240
        moved = _relative(cell) - before
        assert np.linalg.norm(moved) < HOLD_TOL, moved  # measured 0.00 .. 1.09 mm
    finally:
        cell.close()


@pytest.mark.parametrize(
    ("direction", "speed"),
    [(ALONG, 0.3), (ALONG, 0.6), (ACROSS, 0.6)],
    ids=["along-0.3", "along-0.6", "across-0.6"],
)
def test_jolt_slides_the_brick_without_the_fit(direction, speed):
    """Must-fail counterpart of the test above (0.3 m/s across only rocks the narrow brick: 0.01 mm)."""
    cell = _running_bond(False)
    try:
        before = _relative(cell)
        cell.jolt(speed * np.asarray(direction), bodies=[cell.blocks["top"].body], settle_s=1.0)
        moved = _relative(cell) - before
        assert np.linalg.norm(moved) > HOLD_TOL, moved  # measured 6.5 mm, 27.3 mm, 75 mm (fell off)
    finally:
        cell.close()


@pytest.mark.parametrize("fit", [True, False], ids=["fit", "no_fit"])
def test_a_jolt_of_the_table_slides_a_wall_as_one(fit):
    """Nothing fixed, every block jolted (the default): the wall slides v^2 / (2 mu g) on the table
    (mu = 0.8 * 0.5) as one, fit or no fit, since the bricks grip each other harder (mu 0.64)."""
    cell = _running_bond(fit, fixed=False)
    try:
        before, a0 = _relative(cell), cell.block_pose("a")[0]
        cell.jolt((0.0, 0.3), settle_s=1.0)
        slid = np.linalg.norm(cell.block_pose("a")[0] - a0)
        assert slid == pytest.approx(0.3**2 / (2 * 0.4 * GRAVITY), rel=0.1)  # measured 10.8 mm (11.5 mm)
        assert np.linalg.norm(_relative(cell) - before) < HOLD_TOL  # measured < 0.05 mm
    finally:
        cell.close()


@pytest.mark.parametrize("direction", [ALONG, ACROSS], ids=["along", "across"])
@pytest.mark.parametrize("fit", [True, False], ids=["fit", "no_fit"])
def test_push_holds_a_seated_brick_only_with_the_fit(direction, fit):
    """2 N at the centre of mass for 0.5 s, three times the friction limit of the model without the fit."""
    cell = _running_bond(fit)
    try:
        before = _relative(cell)
        cell.push(cell.blocks["top"].body, 2.0 * np.asarray(direction), 0.5)
        moved = np.linalg.norm(_relative(cell) - before)
        if fit:
            assert moved < HOLD_TOL, moved  # measured 1.07 mm along, 0.90 mm across
            cell.settle(240)
            assert np.linalg.norm(_relative(cell) - before) < HOLD_TOL
        else:
            assert moved > 0.1, moved  # off the wall (metres)
    finally:
        cell.close()


@pytest.mark.parametrize(("force", "slides"), [(0.55, False), (0.70, True)])
def test_without_the_fit_friction_alone_holds_the_brick(force, slides):
    """The friction limit of a brick on a brick: 0.64 * 0.1 kg * g = 0.63 N (measured: holds at 0.62 N,
    slides 15 mm in 0.5 s at 0.64 N)."""
    cell = _running_bond(False)
    try:
        before = _relative(cell)
        cell.push(cell.blocks["top"].body, (0.0, force), 0.5)
        moved = np.linalg.norm(_relative(cell) - before)
        assert (moved > HOLD_TOL) == slides, moved
    finally:
        cell.close()


def _castle(monkeypatch: pytest.MonkeyPatch | None) -> Cell:
    """Three X1-Y2-Z2 across (long axis along the world x) side by side along y, fixed; an X1-Y4-Z2 along y
    over one stud of each, its fourth cell (+y) over nothing. With ``monkeypatch``: without cross walls."""
    if monkeypatch is not None:

        def without_cross_walls(self: BlockClass) -> tuple:
            pieces = catalog._collision_pieces(self)
            return pieces[: len(pieces) - len(self.cross_walls)]

        monkeypatch.setattr(BlockClass, "collision_pieces", property(without_cross_walls))
    cell = Cell()
    for i in (-1, 0, 1):
        _add(cell, f"r{i}", BRICK, X0 + PITCH / 2, Y0 + i * PITCH, math.pi / 2, TABLE_TOP_Z, True)
    _add(cell, "top", "X1-Y4-Z2", X0, Y0 + PITCH / 2, 0.0, TABLE_TOP_Z + BODY_Z2 + DROP, False)
    cell.settle(480)
    return cell


@pytest.mark.parametrize("cross_walls", [True, False], ids=["cross_walls", "none"])
def test_cross_walls_hold_a_brick_with_an_empty_cell(monkeypatch, cross_walls):
    """Jolted towards its empty cell, the X1-Y4 is stopped by a cross wall (2.15 mm play); without cross
    walls its cavity lets it slide up to a pitch (measured 27.3 mm at 0.6 m/s)."""
    cell = _castle(None if cross_walls else monkeypatch)
    try:
        before = _relative(cell, ref="r0")
        assert before[2] == pytest.approx(BODY_Z2, abs=SEAT_TOL)
        cell.jolt((0.0, 0.6), bodies=[cell.blocks["top"].body], settle_s=1.0)
        moved = np.linalg.norm(_relative(cell, ref="r0") - before)
        if cross_walls:
            assert moved < PLAY_CROSS + 0.0005, moved  # measured 2.16 mm
        else:
            assert moved > 0.01, moved
    finally:
        cell.close()


def test_jolt_and_push_refuse_bad_input():
    cell = _running_bond(True)
    try:
        top = cell.blocks["top"].body
        for bad in ((0.0, 0.0, 0.0, 1.0), (0.0, math.nan), "fast", 0.3):
            with pytest.raises(MegapickError, match="jolt velocity") as err:
                cell.jolt(bad)
            assert repr(bad) in str(err.value)
        for bad in (-1.0, math.inf, "long"):
            with pytest.raises(MegapickError, match=f"settle_s.*{bad!r}"):
                cell.jolt((0.1, 0.0), settle_s=bad)
        with pytest.raises(MegapickError, match="9999"):
            cell.jolt((0.1, 0.0), bodies=[9999])
        with pytest.raises(MegapickError, match="static box or the robot"):
            cell.jolt((0.1, 0.0), bodies=[cell.statics["table"]])
        with pytest.raises(MegapickError, match="static box or the robot"):
            cell.jolt((0.1, 0.0), bodies=[cell.robot])
        with pytest.raises(MegapickError, match="mass 0"):
            cell.jolt((0.1, 0.0), bodies=[cell.blocks["a"].body])
        with pytest.raises(MegapickError, match="sequence"):
            cell.jolt((0.1, 0.0), bodies=top)
        with pytest.raises(MegapickError, match="push force"):
            cell.push(top, (1.0,), 0.1)
        with pytest.raises(MegapickError, match="push duration.*-0.5"):
            cell.push(top, (1.0, 0.0), -0.5)
        t = cell.sim_time
        assert cell.jolt((0.0, 0.0), settle_s=0.0) == 0 and cell.sim_time == t  # refused calls did not step
    finally:
        cell.close()


def test_cell_passes_its_stud_fit_to_every_block():
    with Cell(stud_fit=False) as cell:
        assert cell.stud_fit is False
        body = _add(cell, "x", "X2-Y2-Z2", X0, Y0, 0.0, TABLE_TOP_Z, False)
        shapes = p.getCollisionShapeData(body, -1, physicsClientId=cell.client)
        assert all(s[2] != p.GEOM_CYLINDER for s in shapes)  # no studs
    with Cell() as cell:
        assert cell.stud_fit is True
        body = _add(cell, "x", "X2-Y2-Z2", X0, Y0, 0.0, TABLE_TOP_Z, False)
        shapes = p.getCollisionShapeData(body, -1, physicsClientId=cell.client)
        assert sum(s[2] == p.GEOM_CYLINDER for s in shapes) == 4
