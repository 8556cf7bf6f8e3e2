"""LDraw models as designs: parts mapped to classes, the stud grid, levels, yaw, and every refusal by line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from megapick.model.catalog import CATALOG
from megapick.model.scenario import SCENARIOS_DIR
from megapick.model.scenario.design_file import DesignError, load_design
from megapick.model.scenario.ldraw_file import BODY_LDU, PARTS, LdrawError, part_class, read_ldraw

DESIGNS = SCENARIOS_DIR / "designs"
_T = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # design <- LDraw
_PART_OF = {cls: (part, turn) for part, (cls, turn) in PARTS.items()}


def _ldraw_line(brick, colour: int = 16, by_name: bool = False) -> str:
    """The type 1 line that places a design brick (the inverse of the reader, written independently)."""
    part, turn = (brick.cls, 0) if by_name or brick.cls not in _PART_OF else _PART_OF[brick.cls]
    w, h = brick.span
    cx, cy = (brick.x + w / 2) * 20, (brick.y + h / 2) * 20
    top = brick.level * 24 + BODY_LDU["Z2"]  # Z2 bricks only in these tests
    a = math.radians(brick.yaw - turn)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    m = _T.T @ rz @ _T
    entries = " ".join(f"{v:.6g}" for v in m.round(9).ravel())
    return f"1 {colour} {cx:g} {-top:g} {cy:g} {entries} {part}.dat"


def _design_yaml(tmp_path: Path, lines: list[str], name: str = "m") -> Path:
    (tmp_path / f"{name}.ldr").write_text("0 test model\n" + "\n".join(lines) + "\n", encoding="utf-8")
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"version: 1\norigin: {{x: 0.6, y: 0.5}}\nldraw: {name}.ldr\n", encoding="utf-8")
    return path


def _same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a.bricks, b.bricks, strict=True):
        assert (x.cls, x.cells, x.level) == (y.cls, y.cells, y.level)
        assert x.z == pytest.approx(y.z, abs=1e-9)
        sym = 180 if CATALOG[x.cls].nx != CATALOG[x.cls].ny else 90
        assert (x.yaw - y.yaw) % sym == 0


def test_the_shipped_ldraw_wall_is_the_yaml_wall():
    _same(load_design(DESIGNS / "wall.yaml"), load_design(DESIGNS / "wall-ldraw.yaml"))


@pytest.mark.parametrize("name", ["castle", "pyramid", "tower", "wall"])
@pytest.mark.parametrize("by_name", [False, True])
def test_every_shipped_design_survives_a_round_trip_through_ldraw(tmp_path, name, by_name):
    design = load_design(DESIGNS / f"{name}.yaml")
    path = _design_yaml(tmp_path, [_ldraw_line(b, by_name=by_name) for b in design.bricks])
    _same(design, load_design(path))


def test_a_model_anywhere_in_ldraw_space_is_moved_to_the_grid_corner(tmp_path):
    design = load_design(DESIGNS / "pyramid.yaml")
    moved = [_ldraw_line(b).replace(f" {(b.x + 1) * 20:g} ", f" {(b.x + 1) * 20 - 400:g} ", 1) for b in design.bricks]
    _same(design, load_design(_design_yaml(tmp_path, moved)))


def test_colours_map_to_named_colours(tmp_path):
    design = load_design(DESIGNS / "tower.yaml")
    lines = [_ldraw_line(b, colour=4 if i == 0 else 16) for i, b in enumerate(design.bricks)]
    got = load_design(_design_yaml(tmp_path, lines))
    assert got.bricks[0].color is not None and got.bricks[0].color[0] > 0.8  # red
    assert all(b.color is None for b in got.bricks[1:])  # main colour: the class's


def test_part_names():
    assert part_class("3010.dat") == ("X1-Y4-Z2", 90)
    assert part_class("parts\\3005.DAT") == ("X1-Y1-Z2", 0)
    assert part_class("x1-y2-z2-chamfer.dat") == ("X1-Y2-Z2-CHAMFER", 0)
    assert part_class("3001.dat") is None  # a 2 x 4 brick: no class of ours


BRICK = "1 16 40 -24 10 1 0 0 0 1 0 0 0 1 3010.dat"


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ("1 16 40 -24 10 1 0 0 0 1 0 0 0 1 3001.dat", "none of ours"),
        ("1 16 40 -24 10 1 0 0 0 0 -1 0 1 0 3010.dat", "tilted"),  # on its side
        ("1 16 40 -24 10 -1 0 0 0 1 0 0 0 1 3010.dat", "tilted, mirrored"),
        ("1 16 40 -24 10 2 0 0 0 1 0 0 0 1 3010.dat", "tilted, mirrored or scaled"),
        ("1 16 40 -24 10 0.7071 0 0.7071 0 1 0 -0.7071 0 0.7071 3010.dat", "quarter turns"),
        ("1 16 40 -24 10 1 0 0 0 1 0 0 3010.dat", "15 fields"),
        ("1 red 40 -24 10 1 0 0 0 1 0 0 0 1 3010.dat", "integer"),
        ("1 16 40 -24 nan 1 0 0 0 1 0 0 0 1 3010.dat", "finite"),
        ("3 16 0 0 0 1 0 0 0 0 1 ", "geometry line"),
        ("7 16", "unknown line type"),
    ],
)
def test_lines_that_are_not_bricks_are_refused_by_line(tmp_path, line, problem):
    path = _design_yaml(tmp_path, [BRICK, line])
    with pytest.raises(DesignError) as e:
        load_design(path)
    assert "line 3" in e.value.field and problem in str(e.value)  # line 1 is the model's comment


def test_off_grid_and_unsupported_parts_are_refused(tmp_path):
    with pytest.raises(DesignError, match="off the stud grid"):
        load_design(_design_yaml(tmp_path, [BRICK, BRICK.replace(" 10 1 ", " 15 1 ", 1)], "a"))
    # a 1 x 1 high above the wall, with nothing under it: the design's own support check names its line
    floating = "1 16 210 -96 10 1 0 0 0 1 0 0 0 1 3005.dat"
    with pytest.raises(DesignError, match="no brick of level") as e:
        load_design(_design_yaml(tmp_path, [BRICK, floating], "b"))
    assert "line 3" in e.value.field


def test_a_design_names_bricks_or_a_model_not_both_nor_a_missing_one(tmp_path):
    (tmp_path / "m.ldr").write_text(BRICK + "\n", encoding="utf-8")
    both = tmp_path / "both.yaml"
    both.write_text(
        "version: 1\norigin: {x: 0.6, y: 0.5}\nldraw: m.ldr\nbricks: [{class: X1-Y1-Z2, at: [0, 0, 0]}]\n",
        encoding="utf-8",
    )
    with pytest.raises(DesignError, match="one"):
        load_design(both)
    missing = tmp_path / "missing.yaml"
    missing.write_text("version: 1\norigin: {x: 0.6, y: 0.5}\nldraw: nowhere.ldr\n", encoding="utf-8")
    with pytest.raises(DesignError, match="cannot read the LDraw model") as e:
        load_design(missing)
    assert e.value.field == "ldraw"
    empty = _design_yaml(tmp_path, ["0 only a comment"], "empty")
    with pytest.raises(DesignError, match="places no part"):
        load_design(empty)


@settings(derandomize=True, database=None, deadline=None, max_examples=150)
@given(
    tokens=st.lists(st.sampled_from([*"0123456789-.e", " ", " ", "\n", "1 ", "3010.dat", "nan", "1e999"]), max_size=120)
)
def test_any_text_is_a_model_or_a_refusal_by_line(tmp_path_factory, tokens):
    text = "".join(tokens)
    path = tmp_path_factory.mktemp("ldr") / "m.ldr"
    path.write_text(text, encoding="utf-8")
    try:
        bricks = read_ldraw(path)
    except LdrawError as exc:
        assert exc.problem
        return
    assert bricks and all(b["class"] in CATALOG for b in bricks)
