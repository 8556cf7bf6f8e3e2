"""End-to-end runs of the pipeline (megapick.run.pipeline, `megapick run`), measured in the simulator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from megapick.task.transfer_planners import get_planner


def one_block(cls: str, x: float = 0.30, y: float = 0.55, yaw: float = 0.5):
    from megapick.model.scenario import parse_scenario

    return parse_scenario(
        {
            "version": 1,
            "name": f"one-{cls}",
            "seed": 0,
            "perception": "oracle",  # these tests are about the motion; the detector has its own
            "blocks": [{"class": cls, "id": "b", "pose": {"x": x, "y": y, "yaw": yaw}}],
        },
        source=f"<test one-{cls}>",
    )


def test_cli_unknown_planner_exits_2(repo: Path, capsys) -> None:
    from megapick.cli import main

    rc = main(["run", str(repo / "scenarios" / "assignment1.yaml"), "--planner", "teleport"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "teleport" in err and "rrtconnect" in err


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["rrtconnect", "seed-linear"])
@pytest.mark.parametrize("cls", ["X1-Y1-Z2", "X2-Y2-Z2", "X1-Y3-Z2-FILLET"])
def test_one_block_reaches_its_target(cls: str, planner: str, tmp_path: Path) -> None:
    from megapick.eval.report import run_and_report
    from megapick.run.kpis import validate_kpis

    scenario = one_block(cls)
    events = []
    rec = run_and_report(scenario, planner=planner, out_dir=tmp_path, progress=events.append)
    b = rec.block("b")
    assert rec.success, b.failure
    assert b.success and b.failure is None
    tol = scenario.tolerances
    assert b.placement_error_m <= tol.position
    assert b.yaw_error_rad <= tol.yaw
    target = scenario.targets[cls]
    np.testing.assert_allclose(b.final_position[:2], [target.x, target.y], atol=tol.position)
    assert b.collisions == 0 or planner == "seed-linear"  # the seed's lines are not collision-checked
    assert b.kpi_1_2_motion_s > 0 and b.kpi_1_2_planning_s > 0 and b.path_length_rad > 0
    assert b.min_sigma > 0
    phases = [e.phase for e in events if e.block == "b"]
    for p in ("approach", "descend", "close", "lift", "transfer", "place", "open", "retreat", "done"):
        assert p in phases
    data = json.loads((tmp_path / "kpis.json").read_text())
    assert validate_kpis(data) == []
    assert (tmp_path / "report.md").is_file()


@pytest.mark.slow
def test_unreachable_target_fails_that_block_and_moves_the_other(repo: Path, tmp_path: Path) -> None:
    from megapick.cli import main
    from megapick.run.kpis import validate_kpis

    rc = main(["run", str(repo / "scenarios" / "unreachable.yaml"), "--out", str(tmp_path)])
    assert rc == 1
    data = json.loads((tmp_path / "kpis.json").read_text())
    assert validate_kpis(data) == []
    assert data["success"] is False
    blocks = {b["id"]: b for b in data["blocks"]}
    assert blocks["unreachable"]["success"] is False
    assert blocks["unreachable"]["failure"]
    assert blocks["reachable"]["success"] is True
    assert blocks["reachable"]["placement_error_m"] <= 0.005
    assert data["blocks_placed"] == 1 and data["blocks_total"] == 2


@pytest.mark.slow
def test_a_failed_grasp_is_retried_from_a_fresh_frame(monkeypatch, tmp_path: Path) -> None:
    """The first frame reports the block 10 cm off: the fingers close on air, the step fails, a new frame is taken."""
    import dataclasses

    from megapick.run import perception_step as sensing
    from megapick.run.pipeline import run_scenario

    original = sensing.Perception._oracle
    frames = {"n": 0}

    def misreporting_oracle(self):
        blocks = original(self)
        frames["n"] += 1
        if frames["n"] == 1:
            blocks = [dataclasses.replace(b, position=b.position + np.array([0.0, 0.10, 0.0])) for b in blocks]
        return blocks

    monkeypatch.setattr(sensing.Perception, "_oracle", misreporting_oracle)
    rec = run_scenario(one_block("X1-Y2-Z2"), planner="rrtconnect", out_dir=tmp_path)
    b = rec.block("b")
    assert frames["n"] >= 2
    assert b.retries == 1
    assert "missed the block" in rec.extras["retry_reasons"]["b"][0]
    assert rec.success and b.placement_error_m <= 0.005


@pytest.mark.slow
def test_a_block_not_seen_again_after_a_failed_attempt_says_so(monkeypatch, tmp_path: Path) -> None:
    """The first frame reports the block 10 cm off (the grasp misses), later frames do not show it: the
    failure names the attempt that failed and that no retry was possible."""
    import dataclasses

    from megapick.run import perception_step as sensing
    from megapick.run.pipeline import run_scenario

    original = sensing.Perception._oracle
    frames = {"n": 0}

    def vanishing_oracle(self):
        blocks = original(self)
        frames["n"] += 1
        if frames["n"] > 1:
            return []
        return [dataclasses.replace(b, position=b.position + np.array([0.0, 0.10, 0.0])) for b in blocks]

    monkeypatch.setattr(sensing.Perception, "_oracle", vanishing_oracle)
    rec = run_scenario(one_block("X1-Y2-Z2"), planner="rrtconnect", out_dir=tmp_path)
    b = rec.block("b")
    assert frames["n"] >= 2 and b.retries == 1 and not rec.success
    assert "no retry was possible" in b.failure and "missed the block" in b.failure, b.failure


@pytest.mark.slow
def test_a_grasp_that_does_not_close_backs_off_before_the_retry(monkeypatch, tmp_path: Path) -> None:
    """The first grasp reports its fingers still moving (as one did in a detector run): the gripper opens and
    the tool rises clear before the next frame, so the retry is planned from a configuration free of the
    block (planned from the block itself, a retry once started in contact and was refused), with the fingers
    opened wider, and it places the block."""
    from megapick.run import executor as executor_mod
    from megapick.run.executor import StepResult, StepStatus
    from megapick.run.pipeline import run_scenario
    from megapick.task import motion

    original = executor_mod.Executor.close_gripper
    calls = {"n": 0}

    def stuck_once(self, force, expected_width=None):
        res = original(self, force, expected_width=expected_width)
        calls["n"] += 1
        if calls["n"] == 1:
            return StepResult(StepStatus.GRIPPER_TIMEOUT, res.duration, res.collisions, "fingers still moving")
        return res

    plan = motion.MotionPlanner.plan
    starts = []

    def spy(self, q_start, block, others, target, target_yaw, clearance=None, **kw):
        res = plan(self, q_start, block, others, target, target_yaw, clearance, **kw)
        starts.append((self, np.array(q_start, dtype=float), block, res))
        return res

    monkeypatch.setattr(executor_mod.Executor, "close_gripper", stuck_once)
    monkeypatch.setattr(motion.MotionPlanner, "plan", spy)
    rec = run_scenario(one_block("X1-Y2-Z2"), planner="rrtconnect", out_dir=tmp_path)
    b = rec.block("b")
    assert calls["n"] == 2 and b.retries == 1 and len(starts) == 2
    assert "fingers still moving" in rec.extras["retry_reasons"]["b"][0]
    mp, q_retry, block, retry_plan = starts[1]
    # the retry opens wider than the first grasp (a finger that touched the block on the way down keeps clear)
    first, again = starts[0][3].grasp.pick.candidate, retry_plan.grasp.pick.candidate
    assert first.opening - first.width == pytest.approx(mp.grasp_config.clearance, abs=1e-6)
    assert again.opening - again.width == pytest.approx(0.022, abs=1e-6)
    scene = motion.Scene(mp.static_boxes, [block], mp.models, mp.config.block_padding, mp.config.static_padding)
    assert scene.checker(0.0).colliding_pairs(q_retry) == []  # clear of the block even with the fingers shut
    assert mp.robot.fk(q_retry)[2, 3] - block.position[2] >= 0.08
    assert rec.extras["back_offs"] == 1 and b.phases["back_off"] > 0.0
    assert b.collisions == 0  # leaving the block the fingers were on is no collision
    assert rec.success and b.placement_error_m <= 0.005


def test_back_off_rises_straight_and_clear() -> None:
    """From a grasp with the fingers around a block, the back-off is a straight vertical tool line of the
    given rise, free of every other block when re-checked densely (the grasped block left out); with a
    block hanging over the tool it is refused, and so it is when the fingers start in the ledge (only blocks
    touched at the start are left out)."""
    from megapick.model.detected_block import DetectedBlock
    from megapick.model.geometry import pose
    from megapick.model.workcell import STATIC_BOXES, TABLE_TOP_Z
    from megapick.task.grasps import top_down_rotation
    from megapick.task.motion import MotionPlanner, Scene

    sc = one_block("X1-Y2-Z2")
    mp = MotionPlanner(get_planner("rrtconnect"), sc.robot, STATIC_BOXES)
    held = DetectedBlock(None, "X1-Y2-Z2", np.array([0.6, 0.5, TABLE_TOP_Z]), 0.0)
    near = DetectedBlock(None, "X1-Y4-Z2", np.array([0.66, 0.5, TABLE_TOP_Z]), 0.0)  # 6 cm to the side
    T = pose(top_down_rotation(0.0), [0.6, 0.5, TABLE_TOP_Z + 0.03])  # the tool between the fingers' pads
    r = mp.ik.solve(T, q_current=mp.robot.home)
    assert r.ok
    opening = 0.02  # narrower than the block either way: the closed fingers are in its box
    assert Scene(STATIC_BOXES, [held], mp.models).checker(opening).colliding_pairs(r.q)  # starts touching it
    seg, why = mp.back_off(r.q, [held, near], opening, rise=0.08)
    assert seg is not None, why
    _, q, _, _ = seg.trajectory.sample_uniform(500.0)
    T0, T1 = mp.robot.fk(q[0]), mp.robot.fk(q[-1])
    np.testing.assert_allclose(T1[:3, 3] - T0[:3, 3], [0.0, 0.0, 0.08], atol=1e-3)
    for qi in q[:: max(1, len(q) // 60)]:
        p = mp.robot.fk(qi)[:3, 3]
        assert np.hypot(*(p[:2] - T0[:2, 3])) <= 2e-3
    clear = Scene(STATIC_BOXES, [near], mp.models).checker(opening)
    assert clear.check_path(q, resolution=0.005).ok
    # a block held in the air just over the wrist (the arm reaches 27 cm over the table here): in the way
    hanging = DetectedBlock(None, "X1-Y4-Z2", np.array([0.6, 0.5, TABLE_TOP_Z + 0.30]), np.pi / 2)
    seg, why = mp.back_off(r.q, [held, hanging], opening, rise=0.08)
    assert seg is None and "collides" in why, why
    Tw = pose(top_down_rotation(0.0), [0.6, 0.17, TABLE_TOP_Z + 0.12])  # the fingers in the (padded) ledge
    rw = mp.ik.solve(Tw, q_current=mp.robot.home)
    assert rw.ok
    assert (
        Scene(STATIC_BOXES, [], mp.models, static_padding=mp.config.static_padding)
        .checker(opening)
        .colliding_pairs(rw.q)
    )
    seg, why = mp.back_off(rw.q, [held], opening, rise=0.08)
    assert seg is None and "in contact" in why and "ledge" in why, why


def test_back_off_rises_off_the_table() -> None:
    """An arm stopped with its fingertips pressed into the table (a stop on contact during a descent) is
    touching: the back-off rises off the table, whose pair is left out only for that, and ends clear of
    everything; a neighbouring block in the way still refuses it."""
    from megapick.model.detected_block import DetectedBlock
    from megapick.model.geometry import pose
    from megapick.model.workcell import STATIC_BOXES, TABLE, TABLE_TOP_Z
    from megapick.task.grasps import top_down_rotation
    from megapick.task.motion import MotionPlanner, Scene

    sc = one_block("X1-Y2-Z2")
    mp = MotionPlanner(get_planner("rrtconnect"), sc.robot, STATIC_BOXES)
    opening = 0.05
    bare = Scene(STATIC_BOXES, [], mp.models).checker(opening)
    q_in = None
    for dz in np.arange(0.03, -0.02, -0.001):  # lower the tool until the fingertips are 1 mm into the table
        r = mp.ik.solve(pose(top_down_rotation(0.0), [0.6, 0.5, TABLE_TOP_Z + dz]), q_current=mp.robot.home)
        assert r.ok
        if bare.colliding_pairs(r.q):
            r = mp.ik.solve(pose(top_down_rotation(0.0), [0.6, 0.5, TABLE_TOP_Z + dz - 0.001]), q_current=r.q)
            q_in = r.q
            break
    assert q_in is not None
    pairs = mp.touching(q_in, [], opening)
    assert pairs and all(TABLE.name in p for p in pairs), pairs
    seg, why = mp.back_off(q_in, [], opening, rise=0.08)
    assert seg is not None, why
    _, q, _, _ = seg.trajectory.sample_uniform(500.0)
    np.testing.assert_allclose(mp.robot.fk(q[-1])[:3, 3] - mp.robot.fk(q[0])[:3, 3], [0, 0, 0.08], atol=1e-3)
    assert bare.colliding_pairs(q[-1]) == [] and mp.touching(q[-1], [], opening) == []
    heights = [mp.robot.fk(qi)[2, 3] for qi in q]
    assert min(np.diff(heights)) >= -1e-5  # it never goes deeper
    # a block hanging over the tool is not left out: in the way
    hanging = DetectedBlock(None, "X1-Y4-Z2", np.array([0.6, 0.5, TABLE_TOP_Z + 0.27]), np.pi / 2)
    seg, why = mp.back_off(q_in, [hanging], opening, rise=0.08)
    assert seg is None and "collides" in why, why


def test_near_line_fallback_stays_on_the_line() -> None:
    """The joint-interpolation fallback of a straight descent keeps the tool on the line, or is refused."""
    from megapick.model.geometry import pose
    from megapick.model.workcell import STATIC_BOXES
    from megapick.task.grasps import above, top_down_rotation
    from megapick.task.motion import MotionPlanner

    sc = one_block("X1-Y2-Z2")
    mp = MotionPlanner(get_planner("rrtconnect"), sc.robot, STATIC_BOXES)
    T_low = pose(top_down_rotation(0.3), [0.6, 0.55, 0.90])
    r = mp.ik.solve(above(T_low, 0.10), q_current=mp.robot.home)
    assert r.ok
    path = mp.tool_lines.near_line(r.q, T_low)
    assert path is not None
    p0, p1 = mp.robot.fk(path[0])[:3, 3], T_low[:3, 3]
    for q in path:
        p = mp.robot.fk(q)[:3, 3]
        assert np.linalg.norm(np.cross(p - p0, p1 - p0)) / np.linalg.norm(p1 - p0) <= mp.config.line_tolerance + 1e-9
    np.testing.assert_allclose(mp.robot.fk(path[-1])[:3, 3], p1, atol=1e-3)
    # a goal 40 cm away along a curve: the interpolated tool leaves the line, so no fallback
    T_far = pose(top_down_rotation(0.3), [0.2, 0.70, 0.95])
    assert mp.tool_lines.near_line(r.q, T_far) is None


def test_a_detection_where_the_arm_is_is_the_arm() -> None:
    """A block box that the arm's fingers occupy (a finger read as a block) is found by under_the_arm; a
    block on the table beside the tool or under it, one far away, and one between the open fingers are not."""
    import math

    from megapick.model.detected_block import DetectedBlock
    from megapick.model.geometry import pose
    from megapick.model.workcell import STATIC_BOXES, TABLE_TOP_Z
    from megapick.task.grasps import top_down_rotation
    from megapick.task.motion import MotionPlanner

    sc = one_block("X1-Y2-Z2")
    mp = MotionPlanner(get_planner("rrtconnect"), sc.robot, STATIC_BOXES)
    T = pose(top_down_rotation(0.0), [0.6, 0.5, TABLE_TOP_Z + 0.12])  # the tool 12 cm above the table
    r = mp.ik.solve(T, q_current=mp.robot.home)
    assert r.ok
    tcp = mp.robot.fk(r.q)[:3, 3]
    # a 1x4 across the open fingers, around their tips; along them it fits between the fingers (it could be held)
    ghost = DetectedBlock(None, "X1-Y4-Z2", np.array([tcp[0], tcp[1], tcp[2] - 0.03]), math.pi / 2)
    between = DetectedBlock(None, "X1-Y4-Z2", np.array([tcp[0], tcp[1], tcp[2] - 0.03]), 0.0)
    beside = DetectedBlock(None, "X1-Y2-Z2", np.array([tcp[0] + 0.12, tcp[1], TABLE_TOP_Z]), 0.0)
    below = DetectedBlock(None, "X1-Y2-Z2", np.array([tcp[0], tcp[1], TABLE_TOP_Z]), 0.0)  # 12 cm under the tool
    far = DetectedBlock(None, "X2-Y2-Z2", np.array([0.2, 0.3, TABLE_TOP_Z]), 0.4)
    assert mp.under_the_arm(r.q, [beside, ghost, below, far, between]) == [ghost]
    assert mp.under_the_arm(r.q, []) == []


def test_scene_block_names_read_back() -> None:
    """The collision world names each detected block so that its index comes back from a colliding pair;
    the cell's boxes and the held block are not blocks."""
    from megapick.model.detected_block import DetectedBlock
    from megapick.model.workcell import STATIC_BOXES
    from megapick.task.motion import Scene

    blocks = [DetectedBlock(None, c, np.array([0.2 * k, 0.4, 0.87]), 0.0) for k, c in enumerate(["X1-Y2-Z2"] * 12)]
    scene = Scene(STATIC_BOXES, blocks, None, 0.0, 0.0)
    for i in (0, 1, 11):
        assert Scene.block_index(scene.block_name(i)) == i
    for other in ("table", "held_block", "wall", "blockade", "block_x"):
        assert Scene.block_index(other) is None


@pytest.mark.slow
def test_the_trajopt_planner_places_a_block_and_reports_every_free_move_it_optimised(tmp_path: Path) -> None:
    from megapick.eval.report import run_and_report
    from megapick.run.kpis import validate_kpis

    rec = run_and_report(one_block("X1-Y2-Z2"), planner="trajopt", out_dir=tmp_path)
    b = rec.block("b")
    assert rec.success, b.failure
    assert b.collisions == 0 and b.min_sigma > 0
    data = json.loads((tmp_path / "kpis.json").read_text())
    assert validate_kpis(data) == []
    t = data["extras"]["trajopt"]
    assert t["moves"] >= 2, "the approach and the transfer of each attempt"
    assert sum(t["by_status"].values()) == t["moves"]
    assert t["by_status"]["invalid_start"] == 0, "the TOPP-RA trajectories it starts from are free"
    assert t["saved_s"] >= 0 and t["solve_s_median"] > 0
