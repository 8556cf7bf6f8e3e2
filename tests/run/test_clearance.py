"""Clearance measured after a run: free-move windows from the events, distances to the static boxes."""

from __future__ import annotations

import numpy as np
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from megapick.model import workcell
from megapick.run.clearance import FREE_PHASES, free_move_mask, free_move_windows, static_clearance
from planning.robot import RobotModel


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


def test_free_phases_are_the_planners_moves() -> None:
    assert {"approach", "transfer"} == FREE_PHASES


def test_windows_follow_the_events() -> None:
    events = [
        (0.0, "a", "approach"),
        (1.0, "a", "descend"),
        (2.0, "a", "transfer"),
        (3.5, "a", "place"),
        (4.0, "b", "approach"),
    ]
    w = free_move_windows(events, end=5.0)
    assert w == {"a": [(0.0, 1.0), (2.0, 3.5)], "b": [(4.0, 5.0)]}
    assert free_move_windows([], end=1.0) == {}
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 4.5])
    assert free_move_mask(t, w["a"]).tolist() == [True, True, True, False, True, False]
    assert not free_move_mask(t, []).any()


def test_clearance_is_positive_above_the_table_and_not_inside_it(robot: RobotModel) -> None:
    home = robot.home
    d = static_clearance(robot, workcell.STATIC_BOXES, np.vstack([home, home]))
    assert d.shape == (2,) and np.all(d > 0.05) and d[0] == pytest.approx(d[1], abs=1e-6)
    # the tool pushed down into the table: distance 0 or a penetration (negative)
    table = workcell.TABLE
    rng = np.random.default_rng(1)
    low = None
    for _ in range(2000):
        q = robot.random_configuration(rng)
        if robot.fk(q)[2, 3] < table.upper[2] - 0.02:
            low = q
            break
    assert low is not None
    assert static_clearance(robot, workcell.STATIC_BOXES, low[None])[0] <= 0.0
