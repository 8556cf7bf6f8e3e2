"""The motion planner's strategies (megapick.task.motion, pick_strategy, sampling_strategy, seed_linear_strategy):
chosen by the planner spec's kind, both plan the stages of PICK_AND_PLACE in order, misuse is refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from megapick.errors import MegapickError
from megapick.model.detected_block import DetectedBlock
from megapick.model.scenario import parse_scenario
from megapick.model.workcell import STATIC_BOXES, TABLE_TOP_Z
from megapick.task.arm_models import ArmModels
from megapick.task.grasps import GraspConfig
from megapick.task.motion import MotionPlanner
from megapick.task.motion_config import MotionConfig
from megapick.task.motion_plan import MotionStatus
from megapick.task.pick_strategy import PickAndPlaceStrategy
from megapick.task.sampling_strategy import SamplingStrategy
from megapick.task.seed_linear_strategy import SeedLinearStrategy
from megapick.task.stages import PICK_AND_PLACE, GripperAction, Stage
from megapick.task.transfer_planners import get_planner

CLS = "X1-Y2-Z2"


@pytest.fixture(scope="module")
def scenario():
    data = {"version": 1, "name": "one", "seed": 0, "blocks": [{"class": CLS, "pose": {"x": 0.3, "y": 0.55}}]}
    return parse_scenario(data, source="<test one block>")


@pytest.fixture(scope="module")
def models() -> ArmModels:
    return ArmModels()


def planner(name: str, scenario, models: ArmModels, **kw) -> MotionPlanner:
    return MotionPlanner(get_planner(name), scenario.robot, STATIC_BOXES, models=models, **kw)


def test_the_spec_kind_chooses_the_strategy(scenario, models) -> None:
    config = MotionConfig(sampling_alternatives=3, seed_alternatives=2)
    sampling = planner("rrtconnect", scenario, models, config=config)
    seed = planner("seed-linear", scenario, models, config=config)
    assert type(sampling.strategy) is SamplingStrategy and type(seed.strategy) is SeedLinearStrategy
    assert isinstance(sampling.strategy, PickAndPlaceStrategy) and isinstance(seed.strategy, PickAndPlaceStrategy)
    assert type(planner("aorrtc", scenario, models).strategy) is SamplingStrategy
    assert (sampling.strategy.alternatives, seed.strategy.alternatives) == (3, 2)
    assert sampling.strategy.checks_grasps and not seed.strategy.checks_grasps
    # the seed approached the blocks from higher up
    assert sampling.grasp_config == GraspConfig(sigma_min_margin=config.sigma_min_margin)
    assert seed.grasp_config.approach_height == config.seed_approach_height
    assert seed.grasp_config.approach_height != sampling.grasp_config.approach_height
    # settings given are kept
    given = GraspConfig(approach_height=0.12)
    assert planner("seed-linear", scenario, models, grasp_config=given).grasp_config is given


def test_a_planner_of_unknown_kind_cannot_even_be_made() -> None:
    with pytest.raises(MegapickError, match="'teleport' has an unknown kind 'teleport'"):
        dataclasses.replace(get_planner("rrtconnect"), name="teleport", kind="teleport")


def test_a_sampling_planner_without_a_library_planner_cannot_be_made() -> None:
    with pytest.raises(MegapickError, match="'nothing'.*goes with the sampling kind only"):
        dataclasses.replace(get_planner("rrtconnect"), name="nothing", library_name=None)


def test_a_strategy_must_plan_a_pair() -> None:
    class Half(PickAndPlaceStrategy):
        checks_grasps = False

        @property
        def alternatives(self) -> int:
            return 1

    with pytest.raises(TypeError, match="plan_pair"):
        Half(None)  # type: ignore[abstract,arg-type]


@pytest.mark.parametrize("name", ["rrtconnect", "seed-linear"])
def test_both_strategies_plan_the_stages_in_order(name: str, scenario, models) -> None:
    mp = planner(name, scenario, models)
    block = DetectedBlock("b", CLS, np.array([0.30, 0.55, TABLE_TOP_Z]), 0.5)
    t = scenario.targets[CLS]
    plan = mp.plan(mp.robot.home, block, [], np.array([t.x, t.y, TABLE_TOP_Z]), t.yaw)
    assert plan.ok, plan.reason
    assert tuple(s.stage for s in plan.segments) == PICK_AND_PLACE
    opening = plan.grasp.pick.candidate.opening
    q = np.asarray(mp.robot.home, dtype=float)
    for seg in plan.segments:
        assert seg.holding == seg.stage.holding and seg.gripper is seg.stage.gripper
        if seg.gripper is not None:
            assert seg.opening == pytest.approx(opening)
        if seg.trajectory is None:
            continue
        # the moves join up: each starts where the previous one ended
        np.testing.assert_allclose(seg.trajectory.start, q, atol=1e-6)
        q = seg.trajectory.end
        assert seg.duration > 0 and seg.path_length > 0 and seg.min_sigma > 0
    # the descent ends at the grasp, the place at the release pose
    by = {s.stage: s for s in plan.segments}
    np.testing.assert_allclose(
        mp.robot.fk(by[Stage.DESCEND].trajectory.end)[:3, 3], plan.grasp.pick.candidate.T_tcp[:3, 3], atol=2e-3
    )
    np.testing.assert_allclose(
        mp.robot.fk(by[Stage.PLACE].trajectory.end)[:3, 3], plan.grasp.place.T_tcp[:3, 3], atol=2e-3
    )
    assert by[Stage.CLOSE].gripper is GripperAction.CLOSE and by[Stage.OPEN].gripper is GripperAction.OPEN
    assert plan.motion_time == pytest.approx(sum(s.duration for s in plan.segments))


@pytest.mark.parametrize("name", ["rrtconnect", "seed-linear"])
def test_a_target_out_of_reach_fails_with_a_reason(name: str, scenario, models) -> None:
    mp = planner(name, scenario, models)
    block = DetectedBlock("b", CLS, np.array([0.30, 0.55, TABLE_TOP_Z]), 0.5)
    plan = mp.plan(mp.robot.home, block, [], np.array([2.5, 0.5, TABLE_TOP_Z]), 0.0)
    assert not plan.ok and plan.status is MotionStatus.NO_GRASP
    assert plan.segments == () and "unreachable" in plan.reason
