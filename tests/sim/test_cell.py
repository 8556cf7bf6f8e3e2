"""The pybullet work cell: geometry at the reference coordinates, robot FK, arm tracking, scenarios, CLI."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from megapick.cli import main
from megapick.errors import MegapickError
from megapick.model import workcell
from megapick.model.scenario import SCENARIOS_DIR, list_scenarios, load_scenario
from megapick.sim.cell import Cell
from planning import RobotModel


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


@pytest.fixture(scope="module")
def cell():
    c = Cell()
    yield c
    c.close()


def _ray(cell: Cell, a, b) -> tuple[int, np.ndarray]:
    hit = p.rayTest(list(a), list(b), physicsClientId=cell.client)[0]
    return hit[0], np.asarray(hit[3])


def test_static_geometry_is_at_the_reference_coordinates(cell):
    body, pt = _ray(cell, (0.2, 0.7, 2.0), (0.2, 0.7, 0.0))
    assert body == cell.statics["table"] and pt[2] == pytest.approx(0.87, abs=1e-4)
    body, pt = _ray(cell, (0.9, 0.08, 2.0), (0.9, 0.08, 0.0))
    assert body == cell.statics["ledge"] and pt[2] == pytest.approx(1.025, abs=1e-4)
    body, pt = _ray(cell, (0.9, 0.5, 1.5), (0.9, -0.5, 1.5))  # above the ledge, towards the wall
    assert body == cell.statics["wall"] and pt[1] == pytest.approx(-0.02, abs=1e-4)
    body, pt = _ray(cell, (1.2, 0.4, 0.86), (-0.2, 0.4, 0.86))  # the table's side face at x = 1
    assert body == cell.statics["table"] and pt[0] == pytest.approx(1.0, abs=1e-4)
    assert cell.static_boxes() == workcell.STATIC_BOXES


def test_tcp_at_home_matches_pinocchio(cell, robot):
    q, _ = cell.arm_state()
    np.testing.assert_allclose(q, workcell.HOME_Q, atol=1e-9)
    T_pb, T_pin = cell.tcp_pose(), robot.fk(np.asarray(workcell.HOME_Q))
    assert np.linalg.norm(T_pb[:3, 3] - T_pin[:3, 3]) < 1e-3
    assert np.abs(T_pb[:3, :3] - T_pin[:3, :3]).max() < 1e-3


def test_tcp_matches_pinocchio_at_random_configurations(cell, robot):
    rng = np.random.default_rng(7)
    try:
        for _ in range(10):
            q = robot.random_configuration(rng)
            cell.reset_arm(q)
            T_pb, T_pin = cell.tcp_pose(), robot.fk(q)
            assert np.linalg.norm(T_pb[:3, 3] - T_pin[:3, 3]) < 1e-3
            assert np.abs(T_pb[:3, :3] - T_pin[:3, :3]).max() < 1e-3
    finally:
        cell.reset_arm(np.asarray(workcell.HOME_Q))


def test_a_wrong_configuration_does_not_match(cell, robot):
    """The FK comparison can fail: a 0.01 rad shoulder offset moves the tcp by millimetres."""
    q = np.asarray(workcell.HOME_Q)
    dq = np.zeros(6)
    dq[0] = 0.01
    assert np.linalg.norm(cell.tcp_pose()[:3, 3] - robot.fk(q + dq)[:3, 3]) > 1e-3


def test_arm_tracks_a_fast_joint_move():
    c = Cell()
    try:
        q0 = c.arm_state()[0]
        A = np.array([1.0, -0.8, 0.9, 1.0, 1.0, 1.0])  # rad, every joint at once
        T = 0.8
        worst = 0.0
        for k in range(1, round(T / c.time_step) + 60):
            s = min(1.0, k * c.time_step / T)
            q = q0 + A * (10 * s**3 - 15 * s**4 + 6 * s**5)
            qd = A * (30 * s**2 - 60 * s**3 + 30 * s**4) / T  # peak 2.3 rad/s
            c.command_arm(q, qd)
            c.step()
            worst = max(worst, float(np.abs(c.arm_state()[0] - q).max()))
        assert worst < 0.01
        assert c.sim_time == pytest.approx((k) * c.time_step)
    finally:
        c.close()


def test_arm_command_misuse_is_an_error(cell):
    with pytest.raises(MegapickError, match="shape"):
        cell.command_arm(np.zeros(5), np.zeros(5))
    with pytest.raises(MegapickError, match="finite"):
        cell.reset_arm(np.full(6, np.nan))


def test_block_rests_where_it_was_placed(cell):
    yaw = 0.4
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    pl = SimpleNamespace(id="t1", cls="X1-Y3-Z2", position=np.array([0.25, 0.6, 0.87]), rotation=R, color=(0, 0, 1, 1))
    cell.add_block(pl)
    try:
        cell.settle(480)
        pos, rot = cell.block_pose("t1")
        assert np.linalg.norm(pos - pl.position) < 1e-3
        angle = np.arccos(np.clip((np.trace(rot.T @ R) - 1) / 2, -1, 1))
        assert angle < np.radians(1.0)
        assert cell.contacts(cell.blocks["t1"].body, cell.statics["table"])
        with pytest.raises(MegapickError, match="already"):
            cell.add_block(pl)
    finally:
        cell.remove_block("t1")
    with pytest.raises(MegapickError, match="no block"):
        cell.block_pose("t1")


def test_unknown_block_class_is_an_error(cell):
    pl = SimpleNamespace(id="u", cls="X9", position=np.zeros(3), rotation=np.eye(3), color=None)
    with pytest.raises(MegapickError, match="unknown block class"):
        cell.add_block(pl)


# --- scenarios ------------------------------------------------------------------------------------
def _scenario_files():
    if load_scenario is None:
        return []
    return list_scenarios(SCENARIOS_DIR)


@pytest.mark.parametrize("path", _scenario_files(), ids=lambda p: p.stem)
def test_every_scenario_loads_and_renders(path):
    scenario = load_scenario(path)
    cell = Cell.from_scenario(scenario)
    try:
        placements = scenario.layout(scenario.seed)
        assert len(cell.blocks) == len(placements) > 0
        frame = cell.capture()
        for pl in placements:
            body = cell.blocks[pl.id].body
            assert frame.pixels_of(body) > 300, f"{pl.id} ({pl.cls}) shows {frame.pixels_of(body)} px"
            pos, _ = cell.block_pose(pl.id)
            assert np.linalg.norm(pos[:2] - pl.position[:2]) < 0.005, f"{pl.id} moved while settling"
        assert np.isfinite(frame.depth).mean() > 0.9
    finally:
        cell.close()


# --- CLI -----------------------------------------------------------------------------------------
def test_render_command_writes_the_images(tmp_path, capsys):
    import imageio.v2 as imageio

    out = tmp_path / "a2.png"
    assert main(["render", str(SCENARIOS_DIR / "assignment2.yaml"), "--out", str(out), "--seed", "1"]) == 0
    img = imageio.imread(out)
    ov = imageio.imread(tmp_path / "a2_overview.png")
    region = load_scenario(SCENARIOS_DIR / "assignment2.yaml").camera.region
    w, h = region[2] - region[0], region[3] - region[1]
    assert img.shape == (h, 3 * w, 3)
    assert ov.shape == (720, 1280, 3)
    printed = capsys.readouterr().out
    assert "wrote" in printed and "render" in printed
    assert img[:, :w].std() > 10 and img[:, 2 * w :].std() > 10  # not blank


def test_render_command_reports_a_missing_scenario(tmp_path, capsys):
    code = main(["render", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "x.png")])
    assert code == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_render_command_rejects_a_bad_region(tmp_path, capsys):
    code = main(
        ["render", str(SCENARIOS_DIR / "assignment1.yaml"), "--out", str(tmp_path / "x.png"), "--region", "1,2"]
    )
    assert code == 2
    assert "region" in capsys.readouterr().err


def test_list_command_prints_classes_and_scenarios(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("X1-Y1-Z2", "X2-Y2-Z2-FILLET", "31 x 63 x 57"):
        assert name in out
    if load_scenario is not None:
        assert "assignment2" in out


def test_gui_without_a_display_is_an_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(MegapickError, match="display"):
        Cell(gui=True)


def test_refresh_pad_contacts_without_a_touching_body_does_nothing(cell):
    t0 = cell.sim_time
    assert cell.pad_contact_bodies() == []
    assert cell.refresh_pad_contacts() == []
    assert cell.sim_time == t0
    assert cell.friction_anchors  # the cell's default (see megapick.sim.cell.FRICTION_ANCHORS)
