"""Executor against the pybullet cell: tracking, friction grasp, verification, collision counting; the oracle."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from megapick.model.catalog import CATALOG
from megapick.model.workcell import TABLE_TOP_Z
from megapick.run.executor import Executor, StepStatus
from megapick.run.perception_step import Perception
from megapick.task.grasps import GraspPlanner, yaw_symmetry

BLOCK = "X1-Y2-Z2"
POS = np.array([0.3, 0.5, TABLE_TOP_Z])
YAW = 0.4


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _move(q0: np.ndarray, q1: np.ndarray, duration: float):
    """A smooth (quintic-blend) joint move, as a SampledTrajectory."""
    from planning.trajectory import SampledTrajectory

    s = np.linspace(0.0, 1.0, 40)
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    return SampledTrajectory(s * duration, q0 + np.outer(blend, q1 - q0), np.outer(dblend, q1 - q0))


@pytest.fixture()
def setup():
    from megapick.sim.cell import Cell
    from megapick.task.motion import ArmModels
    from planning.ik import IKConfig, IKSolver

    cell = Cell()
    cell.add_block(SimpleNamespace(id="b", cls=BLOCK, position=POS, rotation=_rz(YAW), color=(0.9, 0.2, 0.2, 1.0)))
    cell.settle()
    models = ArmModels()
    planner = GraspPlanner(models.base, IKSolver(models.base, IKConfig(), frame="tcp"))
    yield cell, models.base, planner
    cell.close()


def test_oracle_reports_the_true_pose(setup) -> None:
    cell, _, _ = setup
    res = Perception("oracle", cell, capture=False).detect()
    assert len(res.blocks) == 1
    b = res.blocks[0]
    assert b.cls == BLOCK and b.id == "b" and b.source_id == "b" and b.resting == "upright"
    np.testing.assert_allclose(b.position[:2], POS[:2], atol=1e-3)
    assert abs(b.position[2] - TABLE_TOP_Z) < 1e-3  # bottom-face centre on the table
    assert abs(b.yaw - YAW) < 1e-3
    assert res.wall_s >= 0 and res.render_s == 0.0
    from megapick.errors import MegapickError

    with pytest.raises(MegapickError, match="unknown perception mode"):
        Perception("telepathy", cell)


def test_pick_and_place_by_friction(setup) -> None:
    cell, robot, planner = setup
    ex = Executor(cell, robot)
    target = np.array([0.79, 0.774, TABLE_TOP_Z])
    choice = planner.choose(BLOCK, POS, YAW, target, 0.0, cell.arm_state()[0])
    assert choice.ok, choice.reason
    g, p = choice.pick, choice.place
    cell.gripper.open(g.candidate.opening)
    r = ex.run(_move(cell.arm_state()[0], g.q_above, 1.2))
    assert r.ok and r.collisions == 0
    # the arm tracked the trajectory to its end
    assert np.abs(cell.arm_state()[0] - g.q_above).max() < 0.01
    assert ex.open_gripper(g.candidate.opening).ok
    assert abs(cell.gripper.width() - g.candidate.opening) < 1e-3
    assert ex.run(_move(g.q_above, g.q, 0.8)).collisions == 0
    ex.allowed_bodies.add(cell.blocks["b"].body)
    closed = ex.close_gripper(20.0, expected_width=g.candidate.width)
    assert closed.ok, closed.reason
    assert abs(cell.gripper.width() - g.candidate.width) < 2e-3  # fingers stopped on the block
    z0, tz0, T0 = cell.block_pose("b")[0][2], cell.tcp_pose()[2, 3], ex.block_in_tcp("b")
    ex.run(_move(g.q, g.q_above, 0.8))
    held = ex.verify_held("b", z0, tz0, T0)
    assert held.ok, held.reason
    assert held.details["rise_block"] > 0.09
    ex.run(_move(g.q_above, p.q_above, 1.5))
    ex.run(_move(p.q_above, p.q, 0.8))
    assert ex.open_gripper(g.candidate.opening).ok
    ex.run(_move(p.q, p.q_above, 0.8))
    ok, m = ex.verify_placed("b", target, 0.0, yaw_symmetry(CATALOG[BLOCK]), 0.005, math.radians(3))
    assert ok.ok, ok.reason
    assert m.position_error < 0.005 and m.yaw_error < math.radians(3)
    # the same placement against a target 2 cm away must fail
    bad, _ = ex.verify_placed("b", target + [0.02, 0, 0], 0.0, yaw_symmetry(CATALOG[BLOCK]), 0.005, math.radians(3))
    assert bad.status is StepStatus.MISPLACED
    t, q, qd, sigma = ex.recorder.arrays()
    assert len(t) > 100 and q.shape == (len(t), 6) and np.all(np.diff(t) > 0) and np.all(sigma > 0)


def test_closing_on_nothing_and_lifting_nothing_fail(setup) -> None:
    cell, robot, planner = setup
    ex = Executor(cell, robot)
    # a grasp 10 cm beside the block: the fingers close on air
    choice = planner.choose(
        BLOCK, POS + [0.1, 0.0, 0.0], YAW, np.array([0.79, 0.774, TABLE_TOP_Z]), 0.0, cell.arm_state()[0]
    )
    assert choice.ok, choice.reason
    g = choice.pick
    cell.gripper.open(g.candidate.opening)
    ex.run(_move(cell.arm_state()[0], g.q_above, 1.2))
    ex.run(_move(g.q_above, g.q, 0.8))
    closed = ex.close_gripper(20.0, expected_width=g.candidate.width)
    assert closed.status is StepStatus.NOT_HELD
    z0, tz0, T0 = cell.block_pose("b")[0][2], cell.tcp_pose()[2, 3], ex.block_in_tcp("b")
    ex.run(_move(g.q, g.q_above, 0.8))
    assert ex.verify_held("b", z0, tz0, T0).status is StepStatus.NOT_HELD


def _into_table(cell, planner):
    """A top-down grasp 2 cm below the table top: its descent drives the fingers into the table."""
    choice = planner.choose(
        BLOCK,
        np.array([0.6, 0.6, TABLE_TOP_Z - 0.035]),
        0.0,
        np.array([0.79, 0.774, TABLE_TOP_Z]),
        0.0,
        cell.arm_state()[0],
    )
    assert choice.ok, choice.reason
    return choice.pick


def test_contacts_with_the_table_are_counted(setup) -> None:
    cell, robot, planner = setup
    ex = Executor(cell, robot)
    # a top-down pose 2 cm below the table top: the fingers hit the table
    g = _into_table(cell, planner)
    ex.run(_move(cell.arm_state()[0], g.q_above, 1.2))
    r = ex.run(_move(g.q_above, g.q, 0.8))
    assert r.collisions >= 1
    assert any(other == "table" for _, _, other in ex.collision_log)


def test_an_unexpected_contact_stops_the_arm_at_once(setup) -> None:
    """The fingers meet the table on the way down: the arm stops there (jerk-limited), short of the pose."""
    from megapick.run.executor import ExecutorConfig
    from planning.timing import Limits

    cell, robot, planner = setup
    limits = Limits(robot.velocity, np.full(robot.n, 5.0), np.full(robot.n, 200.0))
    g = _into_table(cell, planner)
    ex = Executor(cell, robot, stop_limits=limits)
    ex.run(_move(cell.arm_state()[0], g.q_above, 1.2))
    r = ex.run(_move(g.q_above, g.q, 0.8))
    assert r.status is StepStatus.STOPPED and "unexpected contact" in r.reason and "table" in r.reason
    assert "Ruckig" in r.reason and r.collisions >= 1
    assert r.duration - r.details["stop_s"] < 0.8  # stopped before the move's end
    assert np.max(np.abs(cell.arm_state()[1])) < 0.05  # at rest
    # with the stop switched off the arm goes on into the table
    cell.reset_arm(g.q_above)
    go_on = Executor(cell, robot, ExecutorConfig(stop_on_contact=False), stop_limits=limits)
    r2 = go_on.run(_move(g.q_above, g.q, 0.8))
    assert r2.status is not StepStatus.STOPPED and r2.collisions >= 1


def _arc(q0: np.ndarray, duration: float, radius: float = 0.6):
    """A fast move of the first two joints around a quarter circle (the path bends), as a SampledTrajectory."""
    from planning.trajectory import SampledTrajectory

    t = np.linspace(0.0, duration, 200)
    s = t / duration
    phase = (10 * s**3 - 15 * s**4 + 6 * s**5) * math.pi / 2
    dphase = (30 * s**2 - 60 * s**3 + 30 * s**4) * math.pi / 2 / duration
    q = np.repeat(q0[None, :], len(t), axis=0)
    q[:, 0] += radius * np.sin(phase)
    q[:, 1] += radius * (1.0 - np.cos(phase))
    qd = np.zeros_like(q)
    qd[:, 0] = radius * np.cos(phase) * dphase
    qd[:, 1] = radius * np.sin(phase) * dphase
    return SampledTrajectory(t, q, qd)


def test_a_stop_on_the_path_stays_on_it_where_a_ruckig_stop_leaves_it(setup) -> None:
    """A watch stops a fast bending move halfway: braked along the path, the arm comes to rest on the path
    (within the tracking error); braked by Ruckig from its state, it runs off along the tangent."""
    from planning.timing import Limits

    cell, robot, _ = setup
    limits = Limits(robot.velocity, np.full(robot.n, 5.0), np.full(robot.n, 200.0))
    q_home = cell.arm_state()[0].copy()
    traj = _arc(q_home, 1.0)
    dense = traj.sample_uniform(2000.0)[1]

    def off_path(q: np.ndarray) -> float:
        return float(np.min(np.linalg.norm(dense - q, axis=1)))

    def halfway(t: float) -> str | None:
        return "stop here" if t >= 0.5 else None

    results = {}
    for on_path in (True, False):
        cell.reset_arm(q_home)
        ex = Executor(cell, robot, stop_limits=limits)
        r = ex.run(traj, watch=halfway, watch_stops_on_path=on_path)
        assert r.status is StepStatus.STOPPED and r.reason.startswith("stop here")
        assert np.max(np.abs(cell.arm_state()[1])) < 0.05  # at rest
        results[on_path] = (off_path(cell.arm_state()[0]), r)
    (on, r_on), (ruckig, r_ruckig) = results[True], results[False]
    assert "stopped on its path" in r_on.reason and "Ruckig" in r_ruckig.reason
    assert r_on.details["stop_s"] >= 0.3 - 1e-9
    assert on <= 0.01, on
    assert ruckig >= 3 * on and ruckig >= 0.02, (on, ruckig)
