"""MotionBenchMaker UR5 loader and a small solved subset."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionChecker
from planning.mbm import SCENES, MBMSuite, quaternion_xyzw_to_matrix
from planning.registry import make_planner


def test_quaternion_convention_is_xyzw() -> None:
    # 90 degrees about z as (x, y, z, w)
    R = quaternion_xyzw_to_matrix(np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]))
    np.testing.assert_allclose(R @ np.array([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)


def test_loader_reads_every_scene(mbm_suite) -> None:
    suite = MBMSuite(mbm_suite)
    probs = suite.problems(per_scene=2)
    assert [p.scene for p in probs] == [s for s in SCENES for _ in range(2)]
    for p in probs:
        assert len(p.world) > 0 and p.start.shape == (6,) and p.goal.shape == (6,)
    assert not str(suite.extracted()).startswith(str(mbm_suite.parents[1] / "main"))


@pytest.mark.slow
def test_small_subset_solves_and_rechecks(mbm_suite) -> None:
    suite = MBMSuite(mbm_suite)
    robot = suite.robot()
    solved = 0
    probs = suite.problems(per_scene=2)
    for p in probs:
        ck = CollisionChecker(robot, p.world)
        assert ck.is_valid(p.start) and ck.is_valid(p.goal), p.name
        res = make_planner("rrtconnect", robot, ck, time_limit=5.0, resolution=0.05, seed=0).plan(p.start, p.goal)
        if res.ok:
            solved += 1
            assert ck.check_path(res.path, 0.01).ok, p.name
    assert solved >= len(probs) - 2  # the cage is hard; the rest must solve
