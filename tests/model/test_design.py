"""Design files: the shipped designs, heights and supports, and every mistake named by file, field and value."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from megapick.model.catalog import PITCH, STACK_PITCH_Z2
from megapick.model.scenario import SCENARIOS_DIR, load_scenario, parse_scenario
from megapick.model.scenario.design_file import DesignError, load_design, parse_design
from megapick.model.workcell import TABLE_TOP_Z

DESIGNS = SCENARIOS_DIR / "designs"


def wall() -> dict:
    return {
        "version": 1,
        "name": "t",
        "origin": {"x": 0.64, "y": 0.60, "yaw": 0},
        "bricks": [
            {"id": "a", "class": "X1-Y4-Z2", "at": [0, 0, 0], "yaw": 90},
            {"id": "b", "class": "X1-Y4-Z2", "at": [4, 0, 0], "yaw": 90},
            {"id": "c", "class": "X1-Y4-Z2", "at": [2, 0, 1], "yaw": 90},
        ],
    }


@pytest.mark.parametrize("name, count", [("tower", 4), ("wall", 7), ("castle", 14), ("pyramid", 6)])
def test_shipped_designs_load(name: str, count: int) -> None:
    d = load_design(DESIGNS / f"{name}.yaml")
    assert len(d) == count and d.name == name
    assert all(b.level == 0 or b.supports for b in d.bricks)


def test_heights_follow_the_stacking_pitch() -> None:
    d = parse_design(wall())
    c = d.brick("c")
    assert c.supports == ("a", "b")
    assert c.z == pytest.approx(STACK_PITCH_Z2, abs=1e-9)
    pos, yaw = d.pose(c)
    # cells 2..5 along x, cell 0 along y: centre (4 P, P / 2) from the origin
    assert pos == pytest.approx([0.64 + 4 * PITCH, 0.60 + PITCH / 2, TABLE_TOP_Z + STACK_PITCH_Z2], abs=1e-9)
    assert yaw == pytest.approx(math.pi / 2, abs=1e-9)


def test_the_design_yaw_turns_the_grid_about_its_corner() -> None:
    data = wall()
    data["origin"] = {"x": 0.84, "y": 0.45, "yaw": 90}
    d = parse_design(data)
    pos, yaw = d.pose(d.brick("a"))
    assert pos[:2] == pytest.approx([0.84 - PITCH / 2, 0.45 + 2 * PITCH], abs=1e-9)
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < 1e-9


def test_studs_of_shaped_classes_cover_part_of_the_top() -> None:
    data = wall()
    data["bricks"] = [{"id": "k", "class": "X1-Y2-Z2-CHAMFER", "at": [0, 0, 0]}]
    k = parse_design(data).brick("k")
    assert k.cells == {(0, 0), (0, 1)} and k.stud_cells == {(0, 1)}  # the stud on the +Y half


def _bad(mutate, field: str, words: str) -> None:
    data = copy.deepcopy(wall())
    mutate(data)
    with pytest.raises(DesignError) as e:
        parse_design(data, source="x.yaml")
    assert e.value.file == "x.yaml" and e.value.field == field, str(e.value)
    assert words in str(e.value)


@pytest.mark.parametrize(
    "mutate, field, words",
    [
        (lambda d: d.update(color="red"), "color", "unknown key"),
        (lambda d: d.update(version=2), "version", "unsupported design version"),
        (lambda d: d.pop("origin"), "origin", "missing required key"),
        (lambda d: d.update(bricks=[]), "bricks", "at least one brick"),
        (lambda d: d["bricks"][0].update({"class": "X9"}), "bricks[0].class", "unknown block class"),
        (lambda d: d["bricks"][0].update(yaw=45), "bricks[0].yaw", "quarter turn"),
        (lambda d: d["bricks"][0].update(at=[0, 0]), "bricks[0].at", "[x, y, level]"),
        (lambda d: d["bricks"][0].update(at=[0.5, 0, 0]), "bricks[0].at[0]", "integer"),
        (lambda d: d["bricks"][0].update(at=[0, 0, -1]), "bricks[0].at[2]", ">= 0"),
        (lambda d: d["bricks"][1].update(id="a"), "bricks[1].id", "same id"),
        (lambda d: d["bricks"][1].update(at=[3, 0, 0]), "bricks[1].at", "overlaps a"),
        (lambda d: d["bricks"][2].update(at=[2, 3, 1]), "bricks[2].at", "no brick of level 0 under it"),
        (lambda d: d["bricks"][0].update(color="mauve"), "bricks[0].color", "unknown colour"),
        (lambda d: d["origin"].update(x=0.95), "bricks[0].at", "off the table"),
        (lambda d: d["origin"].update(x=0.40, y=0.30), "bricks[0].at", "below the robot base"),
        (lambda d: d["origin"].update(y=0.10), "bricks[0].at", "off the table top in front of the ledge"),
    ],
)
def test_mistakes_are_named(mutate, field: str, words: str) -> None:
    _bad(mutate, field, words)


def test_a_brick_on_a_slope_without_studs_is_refused() -> None:
    # the chamfer's stud is on its +Y half; a brick over only its -Y half (the slope) is held by nothing
    data = wall()
    data["bricks"] = [
        {"id": "k", "class": "X1-Y2-Z2-CHAMFER", "at": [0, 0, 0]},
        {"id": "u", "class": "X1-Y1-Z2", "at": [0, 0, 1]},
    ]
    with pytest.raises(DesignError, match="covers no stud"):
        parse_design(data, source="x.yaml")
    data["bricks"][1]["at"] = [0, 1, 1]
    assert parse_design(data).brick("u").supports == ("k",)


def test_bricks_that_hold_one_at_different_heights_are_refused() -> None:
    data = wall()
    data["bricks"] = [
        {"id": "lo", "class": "X1-Y2-Z1", "at": [0, 0, 0], "yaw": 90},
        {"id": "hi", "class": "X1-Y2-Z2", "at": [2, 0, 0], "yaw": 90},
        {"id": "top", "class": "X1-Y4-Z2", "at": [0, 0, 1], "yaw": 90},
    ]
    with pytest.raises(DesignError, match="different heights"):
        parse_design(data, source="x.yaml")


def test_out_of_reach_is_refused() -> None:
    data = wall()
    data["origin"] = {"x": 0.006, "y": 0.76}
    data["bricks"] = [{"class": "X1-Y1-Z2", "at": [0, 0, 0]}]  # 0.64 m from the base, on the table
    with pytest.raises(DesignError, match="reach"):
        parse_design(data, source="x.yaml")


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(DesignError, match="file not found"):
        load_design(tmp_path / "none.yaml")
    p = tmp_path / "d.yaml"
    p.write_text("bricks: [\n", encoding="utf-8")
    with pytest.raises(DesignError, match="not valid YAML"):
        load_design(p)
    p.write_text("- 1\n", encoding="utf-8")
    with pytest.raises(DesignError, match="a design must be a YAML mapping"):
        load_design(p)


def test_a_scenario_spawns_the_bricks_of_its_construction_and_spares() -> None:
    s = load_scenario(SCENARIOS_DIR / "assignment4.yaml")
    assert s.construction is not None and s.construction.name == "castle"
    needed = s.construction.classes
    for seed in range(5):
        lay = s.layout(seed)
        assert len(lay) == len(s.construction) + 2
        got: dict[str, int] = {}
        for p in lay:
            got[p.cls] = got.get(p.cls, 0) + 1
            assert p.cls in needed  # spares are drawn from the design's classes
        assert all(got[c] >= n for c, n in needed.items())
        # no spawned block within the construction's outline
        hull = s.keep_clear()[0]
        for p in lay:
            assert (
                not np.all((hull.max(axis=0) > p.position[:2]) & (p.position[:2] > hull.min(axis=0)))
                or p.position[1] < hull.min(axis=0)[1]
            )


def test_a_scenario_names_a_missing_design(tmp_path: Path) -> None:
    data = {"construction": "designs/none.yaml", "random": {}}
    with pytest.raises(Exception, match="construction.*design file .*none.yaml: file not found"):
        parse_scenario(data, source=str(tmp_path / "s.yaml"))
    with pytest.raises(Exception, match="distinct must be false"):
        parse_scenario(
            {"construction": str(DESIGNS / "wall.yaml"), "random": {"distinct": True}}, source=str(tmp_path / "s.yaml")
        )
