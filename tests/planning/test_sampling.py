"""OMPL planning: a wall the straight line crosses, invalid goals, every registered planner, the tuned defaults,
the timing of a call and its parts, per-query seeding, step budgets and the wall-clock caps that report firing."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from megapick.eval.bench import mbm as mbm_bench
from planning.collision import CollisionChecker, CollisionWorld
from planning.errors import PlanningError
from planning.registry import PLANNERS, make_planner
from planning.robot import RobotModel
from planning.sampling import PlannerConfig, PlanStatus, SamplingPlanner, path_length

Q_START = np.array([-0.9, -1.2, -1.8, -1.7, 1.57, 0.0])
Q_GOAL = np.array([0.9, -1.2, -1.8, -1.7, 1.57, 0.0])


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


@pytest.fixture(scope="module")
def wall_problem(robot: RobotModel) -> tuple[CollisionWorld, CollisionChecker]:
    """A wall around the tool position halfway along the straight joint line."""
    mid = (Q_START + Q_GOAL) / 2
    p = robot.fk(mid)[:3, 3]
    w = CollisionWorld()
    T = np.eye(4)
    T[:3, 3] = p
    w.add_box("wall", (0.12, 0.12, 0.25), T)
    ck = CollisionChecker(robot, w)
    assert ck.is_valid(Q_START) and ck.is_valid(Q_GOAL), "test set-up: start and goal must be free"
    assert not ck.check_path(np.vstack([Q_START, Q_GOAL])).ok, "test set-up: the straight line must be blocked"
    return w, ck


def test_rrtconnect_goes_around_the_wall(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    res = SamplingPlanner(robot, ck, PlannerConfig(time_limit=5.0, seed=1)).plan(Q_START, Q_GOAL)
    assert res.ok, res.reason
    assert np.allclose(res.path[0], Q_START) and np.allclose(res.path[-1], Q_GOAL)
    check = ck.check_path(res.path, resolution=0.01)
    assert check.ok, check
    if res.repaired == 0:
        # simplification never lengthens a path; a segment re-planned at the fine resolution (the raw path failed
        # the dense re-check there) may, so the comparison only holds for unrepaired paths
        assert res.length <= res.raw_length + 1e-9
    assert res.length == pytest.approx(path_length(res.path))
    assert res.checks > 0


def test_goal_in_collision_names_the_pair(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    res = make_planner("rrtconnect", robot, ck, time_limit=1.0).plan(Q_START, (Q_START + Q_GOAL) / 2)
    assert res.status is PlanStatus.GOAL_INVALID
    assert "wall" in res.reason and res.path.shape == (0, robot.n)
    bad = Q_START.copy()
    bad[0] = robot.upper[0] + 0.1
    res = make_planner("rrtconnect", robot, ck, time_limit=1.0).plan(bad, Q_GOAL)
    assert res.status is PlanStatus.START_INVALID and "shoulder_pan_joint" in res.reason


def test_sigma_min_margin_rejects_singular_goal(robot: RobotModel) -> None:
    ck = CollisionChecker(robot, CollisionWorld())
    q = Q_GOAL.copy()
    q[4] = 0.0  # wrist singularity: wrist_2 = 0 aligns the wrist axes
    assert robot.sigma_min(q) < 1e-6
    res = make_planner("rrtconnect", robot, ck, time_limit=1.0, sigma_min_margin=0.02).plan(Q_START, q)
    assert res.status is PlanStatus.GOAL_INVALID and "sigma_min" in res.reason


# Known limitation: OMPL's single-tree RRT family (RRT, RRT*, Informed RRT*, SORRT*) reaches the exact goal only
# through goal-biased extensions (5 %); in this +-2 pi 6-D space it needed ~1e5 validity checks even around a
# synthetic joint-space box, far beyond this test's budget with a ~60 us collision check (RRTConnect: ~300).
KNOWN_FAILING = {"rrt", "rrtstar", "informedrrtstar", "sorrtstar"}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(reason="single-tree RRT family: too slow for the test budget"))
        if n in KNOWN_FAILING
        else n
        for n in sorted(PLANNERS)
    ],
)
def test_every_registered_planner_solves_the_wall(robot: RobotModel, wall_problem, name: str) -> None:
    _, ck = wall_problem
    budget = 2.0 if PLANNERS[name].optimal else 5.0
    res = make_planner(name, robot, ck, time_limit=budget, resolution=0.05, seed=2).plan(Q_START, Q_GOAL)
    assert res.ok, f"{name}: {res.status} {res.reason}"
    assert ck.check_path(res.path, 0.01).ok


def test_ompl_simplifier_also_gives_checked_paths(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    res = make_planner("rrtconnect", robot, ck, simplifier="ompl", simplify_time=0.5).plan(Q_START, Q_GOAL)
    assert res.ok and ck.check_path(res.path, 0.01).ok


def test_misuse_raises(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    with pytest.raises(PlanningError, match="unknown planner"):
        make_planner("astar", robot, ck)
    with pytest.raises(PlanningError, match="unknown planner option"):
        make_planner("rrtconnect", robot, ck, speed=3)
    with pytest.raises(PlanningError, match="time_limit"):
        PlannerConfig(time_limit=0)
    with pytest.raises(PlanningError, match="shape"):
        make_planner("rrtconnect", robot, ck).plan(np.zeros(5), Q_GOAL)


def test_restarts_still_return_a_checked_path(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    res = make_planner("rrtconnect", robot, ck, time_limit=5.0, restart=0.2, range=0.5, resolution=0.1).plan(
        Q_START, Q_GOAL
    )
    assert res.ok, res.reason
    assert ck.check_path(res.path, 0.01).ok
    with pytest.raises(PlanningError, match="restart"):
        PlannerConfig(restart=0.0)


def test_defaults_are_the_benchmark_tuned_settings() -> None:
    cfg = PlannerConfig()
    # the simplification stops on its step budget; its wall-clock cap is well above what the budget takes
    assert (cfg.resolution, cfg.range, cfg.simplify_steps, cfg.simplify_time) == (0.1, 0.5, 200, 3.0)
    parser = argparse.ArgumentParser()
    mbm_bench.add_arguments(parser)
    bench = parser.parse_args([])
    assert cfg.time_limit == bench.time_limit and cfg.resolution == bench.resolution and cfg.range == bench.range
    assert cfg.simplifier == bench.simplifier
    assert cfg.restart == bench.restart
    assert (cfg.simplify_steps, cfg.simplify_time) == (bench.simplify_steps, bench.simplify_time)


def _assert_parts_within_total(res) -> None:
    parts = (res.search_s, res.simplify_s, res.check_s)
    assert all(p >= 0.0 for p in parts), parts
    assert sum(parts) <= res.total_s, (parts, res.total_s)
    assert res.planning_time == res.total_s


def test_timing_parts_add_up_to_no_more_than_the_whole_call(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    around = make_planner("rrtconnect", robot, ck, seed=4).plan(Q_START, Q_GOAL)
    assert around.ok, around.reason
    _assert_parts_within_total(around)
    assert around.search_s > 0.0 and around.simplify_s > 0.0 and around.check_s > 0.0
    near = Q_START + 0.05
    direct = make_planner("rrtconnect", robot, ck, seed=4).plan(Q_START, near)
    assert direct.ok and direct.reason == "direct line"
    _assert_parts_within_total(direct)
    assert direct.search_s == 0.0 and direct.simplify_s == 0.0 and direct.check_s > 0.0
    blocked = make_planner("rrtconnect", robot, ck).plan(Q_START, (Q_START + Q_GOAL) / 2)
    assert blocked.status is PlanStatus.GOAL_INVALID
    _assert_parts_within_total(blocked)
    assert blocked.search_s == 0.0 and blocked.check_s > 0.0


def test_same_problem_same_path_whatever_ran_before(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    # a large simplification budget, so that no time limit cuts the shortcutting short
    planner = make_planner("rrtconnect", robot, ck, seed=5, simplify_time=30.0)
    first = planner.plan(Q_START, Q_GOAL)
    # other queries draw from OMPL's process-wide generators in between: another seed, no seed, the reverse problem
    other = make_planner("rrtconnect", robot, ck, seed=9, simplify_time=30.0).plan(Q_START, Q_GOAL)
    make_planner("rrtconnect", robot, ck).plan(Q_GOAL, Q_START)
    again = planner.plan(Q_START, Q_GOAL)
    fresh = make_planner("rrtconnect", robot, ck, simplify_time=30.0).plan(Q_START, Q_GOAL, seed=5)
    assert first.ok and other.ok and again.ok and fresh.ok
    assert first.raw_path.shape[0] > 2, "test set-up: the path must come from OMPL, not the direct line"
    assert not np.array_equal(other.raw_path, first.raw_path), "test set-up: the seed must change the answer"
    for res in (again, fresh):
        np.testing.assert_array_equal(res.raw_path, first.raw_path)
        np.testing.assert_array_equal(res.path, first.path)


def test_a_negative_seed_is_refused(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    with pytest.raises(PlanningError, match="seed"):
        PlannerConfig(seed=-1)
    with pytest.raises(PlanningError, match="seed"):
        make_planner("rrtconnect", robot, ck).plan(Q_START, Q_GOAL, seed=-3)


@pytest.mark.parametrize("simplifier", ["shortcut", "ompl"])
def test_a_step_budget_gives_the_same_path_whatever_the_wall_clock_cap(
    robot: RobotModel, wall_problem, simplifier: str
) -> None:
    _, ck = wall_problem
    answers = [
        make_planner("rrtconnect", robot, ck, seed=6, simplifier=simplifier, simplify_time=cap).plan(Q_START, Q_GOAL)
        for cap in (3.0, 30.0)
    ]
    for res in answers:
        assert res.ok and res.capped == (), (res.reason, res.capped)
        assert res.raw_path.shape[0] > 2, "test set-up: the path must come from OMPL, not the direct line"
        assert ck.check_path(res.path, 0.01).ok
    np.testing.assert_array_equal(answers[0].path, answers[1].path)


def test_no_steps_no_shortcuts(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    lengths = [
        make_planner("rrtconnect", robot, ck, seed=6, simplify_steps=steps, simplify_time=30.0).plan(Q_START, Q_GOAL)
        for steps in (0, 200)
    ]
    assert all(res.ok for res in lengths)
    unsimplified, simplified = lengths
    assert unsimplified.reason.startswith("simplifier none") and simplified.reason.startswith("simplifier shortcut")
    assert simplified.length < unsimplified.length


def test_a_simplification_cut_short_by_its_cap_is_reported(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    res = make_planner("rrtconnect", robot, ck, seed=6, simplify_time=1e-9).plan(Q_START, Q_GOAL)
    assert res.ok, res.reason
    assert res.capped == ("simplify",)
    assert ck.check_path(res.path, 0.01).ok


def test_a_search_cut_short_by_its_cap_is_reported(robot: RobotModel, wall_problem) -> None:
    _, ck = wall_problem
    res = make_planner("rrtconnect", robot, ck, seed=6, time_limit=1e-6).plan(Q_START, Q_GOAL)
    assert res.status is PlanStatus.TIMEOUT
    assert res.capped[0] == "search"


def test_a_negative_step_budget_is_refused() -> None:
    with pytest.raises(PlanningError, match="simplify_steps"):
        PlannerConfig(simplify_steps=-1)
    with pytest.raises(PlanningError, match="simplify_steps"):
        PlannerConfig(simplify_steps=2.5)


def test_a_check_budget_ends_a_search_without_the_wall_clock(robot: RobotModel, wall_problem) -> None:
    """The repair's search stops on a count of state checks: the same answer on any machine, not reported as a
    wall-clock cap; the wall clock still caps it (and is reported) when it fires first."""
    _, ck = wall_problem
    planner = make_planner("rrtconnect", robot, ck, seed=6)
    valid = ck.validity_function()
    path, _, reason, holder, capped = planner._ompl_solve(Q_START, Q_GOAL, valid, 30.0, 0.005, check_budget=40)
    planner._release(holder)
    assert path is None and "within 40 state checks" in reason and capped is False
    path, _, reason, holder, capped = planner._ompl_solve(Q_START, Q_GOAL, valid, 1e-6, 0.005, check_budget=10**9)
    planner._release(holder)
    assert path is None and "s (OMPL" in reason and capped is True
    path, _, _, holder, capped = planner._ompl_solve(Q_START, Q_GOAL, valid, 30.0, 0.005, check_budget=10**6)
    planner._release(holder)
    assert path is not None and capped is False
