"""The scenario package's seams: its public names, the folder of shipped scenarios, the table check,
the layout entry point and the field-path reads that the section parsers build on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import megapick.model.scenario as scenario_pkg
from megapick.errors import ScenarioError
from megapick.model.geometry import box_polygon
from megapick.model.scenario import SCENARIOS_DIR, list_scenarios, load_scenario
from megapick.model.scenario.fields import Node, number_range
from megapick.model.scenario.layout import lay_out, spawn_random
from megapick.model.scenario.table import LEDGE_FRONT_Y, check_on_table

REPO = Path(__file__).resolve().parents[2]


# What code and tests import from megapick.model.scenario (the CLI reads PERCEPTION_MODES by name).
IMPORTED_TODAY = (
    "BlockPlacement", "BlockSpec", "CameraSpec", "KeepOutBox", "KeepOutDisc", "PERCEPTION_MODES", "RandomSpawn",
    "RobotLimits", "Scenario", "SCENARIOS_DIR", "TargetSpec", "Tolerances", "VERSION", "list_scenarios",
    "load_scenario", "parse_scenario", "table_region",
)  # fmt: skip


def test_the_names_in_use_are_exported() -> None:
    assert set(IMPORTED_TODAY) <= set(scenario_pkg.__all__)


@pytest.mark.parametrize("name", scenario_pkg.__all__)
def test_every_public_name_resolves(name: str) -> None:
    assert getattr(scenario_pkg, name) is not None


def test_scenarios_dir_is_the_repository_folder() -> None:
    assert SCENARIOS_DIR == REPO / "scenarios"
    assert list_scenarios() == sorted((REPO / "scenarios").glob("*.yaml"))
    assert list_scenarios()  # the shipped scenarios are found, not an empty folder


def test_check_on_table_passes_a_footprint_on_the_free_table_top() -> None:
    check_on_table(box_polygon((0.4, 0.5), (0.3, 0.4)), "f.yaml", "blocks[0].pose", {}, "the X", "its footprint", "x")


def test_check_on_table_names_the_field_when_off_the_table() -> None:
    with pytest.raises(ScenarioError) as err:
        check_on_table(box_polygon((0.95, 1.02), (0.3, 0.4)), "f.yaml", "targets.Y", 7, "the target", "a Y there", "t")
    assert err.value.field == "targets.Y"
    assert err.value.value == 7
    assert err.value.problem.startswith("the target is off the table: a Y there spans x 0.950..1.020")


def test_check_on_table_refuses_the_ledge() -> None:
    poly = box_polygon((0.4, 0.5), (LEDGE_FRONT_Y - 0.01, 0.3))
    with pytest.raises(ScenarioError, match="on the ledge: its footprint spans .*; blocks need y >= 0.155"):
        check_on_table(poly, "f.yaml", "blocks[1].pose", {}, "the X", "its footprint", "blocks")


def test_lay_out_is_the_scenario_layout_and_repeats_for_a_seed() -> None:
    s = load_scenario(SCENARIOS_DIR / "random_layout.yaml")
    first = lay_out(s.blocks, s.random, s.targets, 5, s.source)
    assert first == s.layout(5)
    assert first == lay_out(s.blocks, s.random, s.targets, 5, s.source)
    assert first != lay_out(s.blocks, s.random, s.targets, 6, s.source)


def test_spawn_random_draws_only_from_the_generator_it_is_given() -> None:
    s = load_scenario(SCENARIOS_DIR / "random_layout.yaml")
    assert s.random is not None
    a = spawn_random(s.random, [], s.targets, np.random.default_rng(11), s.source, 11)
    np.random.default_rng(0).random(100)  # another generator's draws change nothing
    b = spawn_random(s.random, [], s.targets, np.random.default_rng(11), s.source, 11)
    assert a == b
    assert len(a) == s.random.count


def test_node_reads_name_the_nested_field_path() -> None:
    top = Node({"random": {"region": {"x": [0.5, 0.2]}}, "blocks": [{"pose": "no"}]}, "", "f.yaml")
    region = top.child("random", {}).child("region", {})
    with pytest.raises(ScenarioError) as err:
        number_range(region.source, "random.region.x", region.get("x"))
    assert err.value.field == "random.region.x"
    assert region.path == "random.region"
    assert [n.path for n in top.items("blocks")] == ["blocks[0]"]
    with pytest.raises(ScenarioError) as err:
        top.child("blocks", [])
    assert err.value.field == "blocks"


def test_node_refuses_an_unknown_key_by_its_path() -> None:
    n = Node({"x": 1.0, "colour": "red"}, "blocks[3]", "f.yaml")
    with pytest.raises(ScenarioError) as err:
        n.check_keys(required=("x",), optional=("color",))
    assert err.value.field == "blocks[3].colour"
    assert "unknown key; allowed here: x, color" in err.value.problem
