"""Build order: support first, fingers clear of the bricks already built, and a reason for a design that cannot be
built."""

from __future__ import annotations

import pytest

from megapick.model.catalog import BODY_Z2, STACK_PITCH_Z2, STUD_HEIGHT
from megapick.model.scenario import SCENARIOS_DIR
from megapick.model.scenario.design_file import load_design, parse_design
from megapick.task.build_order import BuildOrderConfig, brick_grips, plan_build_order

CAMERA_XY = (-0.40, 0.59)


def _design(bricks: list[dict]) -> object:
    return parse_design({"origin": {"x": 0.64, "y": 0.56}, "bricks": bricks})


@pytest.mark.parametrize("name", ["tower", "wall", "castle", "pyramid"])
def test_shipped_designs_have_an_order_that_keeps_every_rule(name: str) -> None:
    design = load_design(SCENARIOS_DIR / "designs" / f"{name}.yaml")
    order = plan_build_order(design, CAMERA_XY)
    assert order.ok, order.problem
    ids = [s.brick.id for s in order.steps]
    assert sorted(ids) == sorted(b.id for b in design.bricks)
    for i, step in enumerate(order.steps):
        assert set(step.brick.supports) <= set(ids[:i]), f"{step.brick.id} before what holds it"
        prior = [s.brick for s in order.steps[:i]]
        grips, _ = brick_grips(step.brick, prior)
        assert step.grips and step.grips == grips  # the grips given clear every brick built before it


def test_farther_bricks_from_the_camera_go_first_among_equals() -> None:
    order = plan_build_order(load_design(SCENARIOS_DIR / "designs" / "wall.yaml"), CAMERA_XY)
    ids = [s.brick.id for s in order.steps]
    assert ids.index("a1") < ids.index("a0")  # a1 stands at larger x, farther from the camera at x = -0.4


def test_fingertips_are_raised_over_the_studs_of_a_lower_neighbour() -> None:
    order = plan_build_order(load_design(SCENARIOS_DIR / "designs" / "castle.yaml"), CAMERA_XY)
    tower = order.step("tsw")
    assert all(g.fingertip_height is not None for g in tower.grips)
    lo = STUD_HEIGHT - (STACK_PITCH_Z2 - BODY_Z2) + BuildOrderConfig().tip_margin  # stud tops beside it, + margin
    for g in tower.grips:
        assert g.fingertip_height == pytest.approx(lo, abs=1e-4)
        assert g.fingertip_height <= BODY_Z2 - BuildOrderConfig().min_pad_contact
    # a free brick keeps the usual fingertips
    assert order.step("s0").grips[0].fingertip_height is None


def test_a_brick_whose_neighbour_would_block_its_fingers_goes_before_it() -> None:
    # "z" (long along y) is gripped across x only; "a" (long along x) lies beside it across that axis, and its
    # own fingers (across y) clear "z": the search, which would try "a" first by name, must put "z" first
    bricks = [
        {"id": "z", "class": "X1-Y2-Z2", "at": [0, 0, 0]},
        {"id": "a", "class": "X1-Y2-Z2", "at": [1, 0, 0], "yaw": 90},
    ]
    order = plan_build_order(_design(bricks))
    assert order.ok and [s.brick.id for s in order.steps] == ["z", "a"]
    assert order.nodes > 2  # it backtracked


def test_a_design_that_cannot_be_built_gets_the_reason() -> None:
    # two bricks side by side across their only grip axis: whichever goes second has a finger slot filled
    bricks = [
        {"id": "A", "class": "X1-Y2-Z2", "at": [0, 0, 0]},
        {"id": "B", "class": "X1-Y2-Z2", "at": [1, 0, 0]},
    ]
    order = plan_build_order(_design(bricks))
    assert not order.ok
    assert "cannot be gripped" in order.problem and "fingers would meet" in order.problem
    assert len(order.steps) == 1  # as far as the search got


def test_bad_settings_are_refused() -> None:
    from megapick.errors import MegapickError

    with pytest.raises(MegapickError):
        BuildOrderConfig(max_nodes=0)
