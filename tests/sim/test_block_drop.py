"""Blocks in pybullet: dropped in each stable pose they stay put; unstable poses tip; Z2 blocks stack."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from megapick.errors import MegapickError
from megapick.model.catalog import (
    _CANDIDATE_ROTATIONS,
    CATALOG,
    CLASS_NAMES,
    STACK_PITCH_Z2,
    _all_resting_poses,
    block_pose,
    rot_z,
)
from megapick.model.workcell import TABLE, TABLE_TOP_Z
from megapick.sim.block_bodies import block_pose_of, reset_block_pose, spawn_block

RATE = 240
SETTLE_S = 2.0
DROP = 0.0015  # m above the table
POS_TOL = 0.001  # m
ANG_TOL = 1.0  # deg


@pytest.fixture(scope="module")
def sim():
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.setTimeStep(1.0 / RATE, physicsClientId=client)
    half = [s / 2 for s in TABLE.size]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    table = p.createMultiBody(0, shape, basePosition=list(TABLE.center), physicsClientId=client)
    p.changeDynamics(table, -1, lateralFriction=0.8, physicsClientId=client)
    yield client
    p.disconnect(client)


def _settle(client: int, seconds: float = SETTLE_S) -> None:
    for _ in range(int(round(seconds * RATE))):
        p.stepSimulation(physicsClientId=client)


def _angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1.0, 1.0))))


CASES = [(name, pose.name) for name in CLASS_NAMES for pose in CATALOG[name].resting_poses]


@pytest.mark.parametrize(("name", "resting"), CASES)
def test_block_stays_in_its_stable_pose(sim, name, resting):
    cls = CATALOG[name]
    yaw = 0.37 * (1 + CLASS_NAMES.index(name))
    pos, R = block_pose(cls, 0.5, 0.45, yaw, resting)
    body = spawn_block(sim, cls, pos + [0.0, 0.0, DROP], R)
    try:
        _settle(sim)
        q, Rq = block_pose_of(sim, body)
        assert np.linalg.norm(q - pos) < POS_TOL, q - pos
        assert _angle_deg(R, Rq) < ANG_TOL
    finally:
        p.removeBody(body, physicsClientId=sim)


UNSTABLE = [
    (name, pose.name) for name in CLASS_NAMES for pose in _all_resting_poses(CATALOG[name]) if pose.margin < -0.003
]


@pytest.mark.parametrize(("name", "resting"), UNSTABLE)
def test_block_tips_over_from_a_pose_called_unstable(sim, name, resting):
    """The stability call is not vacuous: where the centre of mass is outside the support, the block falls over."""
    cls = CATALOG[name]
    pose = next(p_ for p_ in _all_resting_poses(cls) if p_.name == resting)
    R = rot_z(0.2) @ _CANDIDATE_ROTATIONS[resting]
    pos = np.array([0.5, 0.45, TABLE_TOP_Z + pose.height + DROP])
    body = spawn_block(sim, cls, pos, R)
    try:
        _settle(sim)
        _, Rq = block_pose_of(sim, body)
        assert _angle_deg(R, Rq) > 10.0
    finally:
        p.removeBody(body, physicsClientId=sim)


def test_there_are_unstable_candidates_to_check():
    assert len(UNSTABLE) >= 5


@pytest.mark.parametrize(
    ("lower", "upper", "y_offset"),
    [
        ("X1-Y2-Z2", "X1-Y2-Z2", 0.0),
        ("X2-Y2-Z2", "X2-Y2-Z2", 0.0),
        ("X1-Y4-Z2", "X1-Y1-Z2", 0.016),  # on the stud at y = +16 mm
        ("X1-Y2-Z2", "X1-Y2-Z2-TWINFILLET", 0.0),
    ],
)
def test_upright_block_stacks_on_a_z2_block(sim, lower, upper, y_offset):
    """The studs go into the hollow underside: the upper block sits one body height up, aligned."""
    yaw = 0.4
    lp, lR = block_pose(CATALOG[lower], 0.5, 0.45, yaw)
    a = spawn_block(sim, CATALOG[lower], lp, lR)
    off = rot_z(yaw) @ [0.0, y_offset, 0.0]
    up, uR = block_pose(CATALOG[upper], 0.5 + off[0], 0.45 + off[1], yaw, surface_z=TABLE_TOP_Z + 0.0375)
    b = spawn_block(sim, CATALOG[upper], up + [0.0, 0.0, 0.002], uR)
    try:
        _settle(sim)
        qa, Ra = block_pose_of(sim, a)
        qb, Rb = block_pose_of(sim, b)
        rel = Ra.T @ (qb - qa)
        assert abs(rel[2] - STACK_PITCH_Z2) < 0.0008, rel  # rests at about +0.0379 m (the studs did not hold it up)
        assert abs(rel[0]) < 0.0012 and abs(rel[1] - y_offset) < 0.0012, rel  # kept in place by the studs
        assert _angle_deg(Ra, Rb) < ANG_TOL
        assert np.linalg.norm(qa - lp) < POS_TOL
    finally:
        p.removeBody(a, physicsClientId=sim)
        p.removeBody(b, physicsClientId=sim)


def test_block_off_the_studs_does_not_sink_in(sim):
    """Must-fail counterpart: a block dropped onto the stud tops across the grid does not seat at +0.0375 m."""
    lp, lR = block_pose(CATALOG["X2-Y2-Z2"], 0.5, 0.45, 0.0)
    a = spawn_block(sim, CATALOG["X2-Y2-Z2"], lp, lR)
    # rotated 45 degrees about z, its walls land on the stud tops
    up, uR = block_pose(CATALOG["X2-Y2-Z2"], 0.5, 0.45, np.pi / 4, surface_z=TABLE_TOP_Z + 0.057)
    b = spawn_block(sim, CATALOG["X2-Y2-Z2"], up + [0.0, 0.0, 0.002], uR)
    try:
        _settle(sim, 0.5)
        qb, _ = block_pose_of(sim, b)
        assert qb[2] - lp[2] > 0.05
    finally:
        p.removeBody(a, physicsClientId=sim)
        p.removeBody(b, physicsClientId=sim)


def test_pose_helpers_convert_between_block_and_inertial_frames(sim):
    cls = CATALOG["X1-Y3-Z2-FILLET"]  # centre of mass well off the origin
    pos, R = block_pose(cls, 0.3, 0.5, 1.1, "side_x_pos")
    body = spawn_block(sim, cls, pos + [0, 0, 0.05], R)
    try:
        q, Rq = block_pose_of(sim, body)
        assert np.allclose(q, pos + [0, 0, 0.05], atol=1e-7) and np.allclose(Rq, R, atol=1e-7)
        com_w, _ = p.getBasePositionAndOrientation(body, physicsClientId=sim)
        assert np.allclose(com_w, q + Rq @ cls.center_of_mass, atol=1e-7)  # pybullet reports the COM frame
        R2 = rot_z(-0.5)
        reset_block_pose(sim, body, [0.6, 0.3, 1.0], R2)
        q2, Rq2 = block_pose_of(sim, body)
        assert np.allclose(q2, [0.6, 0.3, 1.0], atol=1e-7) and np.allclose(Rq2, R2, atol=1e-7)
        info = p.getDynamicsInfo(body, -1, physicsClientId=sim)
        assert info[0] == pytest.approx(0.1)
        assert np.allclose(info[2], np.diag(cls.inertia), rtol=1e-6)
    finally:
        p.removeBody(body, physicsClientId=sim)


def test_spawn_colour_override_and_bad_input(sim):
    cls = CATALOG["X1-Y2-Z2"]
    pos, R = block_pose(cls, 0.5, 0.5, 0.0)
    body = spawn_block(sim, cls, pos, R, color=(0.1, 0.2, 0.3, 1.0), friction=0.6)
    try:
        rgba = p.getVisualShapeData(body, physicsClientId=sim)[0][7]
        assert np.allclose(rgba, (0.1, 0.2, 0.3, 1.0), atol=1e-6)
        assert p.getDynamicsInfo(body, -1, physicsClientId=sim)[1] == pytest.approx(0.6)
    finally:
        p.removeBody(body, physicsClientId=sim)
    default = spawn_block(sim, cls, pos, R)
    try:
        assert np.allclose(p.getVisualShapeData(default, physicsClientId=sim)[0][7], cls.color, atol=1e-6)
    finally:
        p.removeBody(default, physicsClientId=sim)
    with pytest.raises(MegapickError, match="rotation"):
        spawn_block(sim, cls, pos, np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(MegapickError, match="position"):
        spawn_block(sim, cls, [0.0, np.nan, 1.0], R)
    with pytest.raises(MegapickError, match="colour"):
        spawn_block(sim, cls, pos, R, color=(1.0, 0.0, 0.0))
