"""The project's robot files load in pinocchio; the mount and the home pose match the reference.

Any serial arm loads from its URDF and SRDF too: the SRDF's group forms, the joint order, locked joints,
limits and named states, on the Franka Panda of ``example-robot-data``, each with a case that must fail.
"""

import importlib.metadata
from pathlib import Path

import numpy as np
import pytest

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from megapick.model.workcell import HOME_Q
from planning import Limits, PlanningError, RobotModel

PANDA = (
    Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
    / "example-robot-data/robots/panda_description"
)
KINOVA_URDF = PANDA.parent / "kinova_description" / "robots" / "kinova.urdf"  # joints 1, 4 and 6 are continuous
PANDA_URDF = PANDA / "urdf" / "panda.urdf"
PANDA_SRDF = PANDA / "srdf" / "panda.srdf"  # groups of <joint> entries and a nested group; one state
PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]
READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
EXTENDED = [0.0, 0.0, 0.0, -0.1, 0.0, 0.5, 0.785]


def _state(name: str, group: str, q: list[float], extra: str = "") -> str:
    """A <group_state> giving the Panda's arm joints the values ``q`` (rad), plus ``extra`` entries."""
    joints = "".join(f'<joint name="{j}" value="{v}"/>' for j, v in zip(PANDA_ARM, q, strict=True))
    return f'<group_state name="{name}" group="{group}">{joints}{extra}</group_state>'


ARM_GROUP = '<group name="arm">' + "".join(f'<joint name="{j}"/>' for j in PANDA_ARM) + "</group>"

# The Panda as MoveIt configurations (and MotionBenchMaker's Panda) describe it, which the packaged SRDF
# does not: the arm as a chain, the hand by its links, both nested in a third group; a state of the bigger
# group comes first in the file, the arm group's own states after it.
MOVEIT_PANDA_SRDF = f"""<?xml version="1.0"?>
<robot name="panda">
  <group name="panda_arm"><chain base_link="panda_link0" tip_link="panda_link8"/></group>
  <group name="hand">
    <link name="panda_hand"/><link name="panda_leftfinger"/><link name="panda_rightfinger"/>
  </group>
  <group name="panda_arm_hand"><group name="panda_arm"/><group name="hand"/></group>
  <group_state name="open" group="hand"><joint name="panda_finger_joint1" value="0.035"/></group_state>
  {_state("stretched", "panda_arm_hand", EXTENDED, '<joint name="panda_finger_joint1" value="0.01"/>')}
  {_state("ready", "panda_arm", READY)}
  {_state("extended", "panda_arm", EXTENDED)}
  <disable_collisions link1="panda_link0" link2="panda_link1" reason="Adjacent"/>
</robot>
"""


def _srdf(folder: Path, body: str, name: str = "robot.srdf") -> Path:
    """An SRDF file in ``folder`` holding ``body`` (groups, states) inside its <robot> element."""
    path = folder / name
    path.write_text(f'<?xml version="1.0"?>\n<robot name="test">\n{body}\n</robot>\n')
    return path


def _panda(srdf: Path | None = PANDA_SRDF, **kwargs) -> RobotModel:
    return RobotModel(PANDA_URDF, srdf, load_geometry=False, **kwargs)


@pytest.fixture(scope="module")
def robot():
    return RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame=TCP_FRAME)


@pytest.fixture(scope="module")
def moveit_srdf(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("panda") / "panda.srdf"
    path.write_text(MOVEIT_PANDA_SRDF)
    return path


def test_arm_has_six_joints_and_ur5_velocity_limits(robot):
    assert robot.n == 6
    np.testing.assert_allclose(robot.velocity, 3.14)
    assert robot.upper[2] == pytest.approx(np.pi) and robot.upper[0] == pytest.approx(2 * np.pi)


def test_home_tool_points_down_near_reference(robot):
    T = robot.fk(robot.home)
    # reference: tool roughly down near (0.68, 0.55, 1.18) with the course's UR5e + gripper
    assert np.linalg.norm(T[:2, 3] - [0.68, 0.55]) < 0.05
    assert T[2, 2] < -0.95


def test_project_home_is_the_srdf_state_named_home(robot):
    assert robot.home_state == "home"
    np.testing.assert_array_equal(robot.home, HOME_Q)
    assert robot.locked_values == {"left_finger_joint": 0.0, "right_finger_joint": 0.0}


def test_base_frame_is_mounted_upside_down(robot):
    T = robot.fk(np.zeros(6), "base_link")
    np.testing.assert_allclose(T[:3, 3], [0.5, 0.35, 1.75], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-9)


def test_bad_configuration_shape_is_an_error(robot):
    with pytest.raises(PlanningError, match="shape"):
        robot.fk(np.zeros(5))


def test_missing_urdf_is_an_error(tmp_path):
    with pytest.raises(PlanningError, match="not found"):
        RobotModel(tmp_path / "nope.urdf")


# --- SRDF group forms --------------------------------------------------------------------------------
def test_chain_group_gives_the_seven_arm_joints_and_home_from_ready(moveit_srdf):
    panda = _panda(moveit_srdf, arm_group="panda_arm")
    assert panda.n == 7 and panda.joint_names == PANDA_ARM
    assert panda.home_state == "ready"  # the arm group's own state, before the bigger group's "stretched"
    np.testing.assert_array_equal(panda.home, READY)
    assert set(panda.locked_values) == {"panda_finger_joint1", "panda_finger_joint2"}


def test_joint_group_of_the_packaged_srdf():
    panda = _panda()
    assert panda.arm_group == "arm" and panda.joint_names == PANDA_ARM
    # its only state is written for the group "arm_and_hand" and gives every arm joint
    assert panda.home_state == "default"
    np.testing.assert_allclose(panda.home[[1, 3]], [-0.785398, -2.35619])


def test_nested_groups_and_links_add_their_joints(moveit_srdf):
    both = _panda(moveit_srdf, arm_group="panda_arm_hand")
    assert both.joint_names == [*PANDA_ARM, "panda_finger_joint1", "panda_finger_joint2"]
    hand = _panda(moveit_srdf, arm_group="hand")  # links: the joints that move them (panda_hand hangs on fixed ones)
    assert hand.joint_names == ["panda_finger_joint1", "panda_finger_joint2"]


def test_fixed_joints_an_srdf_lists_are_skipped(tmp_path):
    entries = "".join(f'<joint name="{j}"/>' for j in ["panda_joint8", *PANDA_ARM, "panda_hand_joint"])
    srdf = _srdf(tmp_path, f'<group name="arm">{entries}</group>')
    assert _panda(srdf).joint_names == PANDA_ARM


def test_missing_arm_group_is_an_error_naming_the_file_and_its_groups(moveit_srdf):
    with pytest.raises(PlanningError, match=r"panda\.srdf: no group 'arm'.*'hand', 'panda_arm', 'panda_arm_hand'"):
        _panda(moveit_srdf)


def test_group_without_moving_joints_is_an_error(tmp_path):
    srdf = _srdf(tmp_path, '<group name="arm"><joint name="panda_joint8"/><link name="panda_hand"/></group>')
    with pytest.raises(PlanningError, match="group 'arm' has no joint that moves"):
        _panda(srdf)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('<group name="arm"><chain base_link="panda_link8" tip_link="panda_link0"/></group>', "does not lie below"),
        ('<group name="arm"><chain base_link="panda_link0" tip_link="flange"/></group>', "unknown link 'flange'"),
        ('<group name="arm"><joint name="joint_x"/></group>', "unknown joint 'joint_x'"),
        ('<group name="arm"><group name="wrist"/></group>', "names group 'wrist', which the file lacks"),
        ('<group name="arm"><group name="b"/></group><group name="b"><group name="arm"/></group>', "arm -> b -> arm"),
        ('<group name="arm"><chain base_link="panda_link0"/></group>', "no 'tip_link' attribute"),
    ],
)
def test_bad_group_entries_are_errors(tmp_path, body, message):
    with pytest.raises(PlanningError, match=message):
        _panda(_srdf(tmp_path, body))


def test_urdf_alone_makes_every_moving_joint_an_arm_joint():
    panda = _panda(None)
    assert panda.n == 9 and panda.arm_group is None
    with pytest.raises(PlanningError, match="needs an SRDF"):
        _panda(None, arm_group="arm")


def test_continuous_joints_are_refused_as_arm_joints_and_lock_at_an_angle():
    with pytest.raises(PlanningError, match=r"'j2s6s200_joint_1' \(JointModelRUBZ\) has 2 coordinates"):
        RobotModel(KINOVA_URDF, load_geometry=False)
    arm = ["j2s6s200_joint_2", "j2s6s200_joint_3", "j2s6s200_joint_5"]
    kinova = RobotModel(KINOVA_URDF, arm_joints=arm, locked={"j2s6s200_joint_1": 0.5}, load_geometry=False)
    assert kinova.n == 3
    assert kinova.locked_values == pytest.approx(
        {"j2s6s200_joint_1": 0.5, "j2s6s200_joint_4": 0.0, "j2s6s200_joint_6": 0.0}
    )


# --- joint order --------------------------------------------------------------------------------------
def test_arm_joints_in_tree_order_give_q_in_that_order():
    panda = _panda(arm_joints=PANDA_ARM)
    assert panda.joint_names == PANDA_ARM
    q = np.zeros(7)
    q[0] = 0.5  # panda_joint1 turns about the base's vertical axis: the flange turns with it
    T0, T1 = panda.fk(np.zeros(7), "panda_link8"), panda.fk(q, "panda_link8")
    assert np.arctan2(T1[1, 3], T1[0, 3]) - np.arctan2(T0[1, 3], T0[0, 3]) == pytest.approx(0.5)


def test_arm_joints_in_another_order_are_refused_with_the_order_to_use():
    with pytest.raises(PlanningError, match=r"not in the order of the kinematic tree.*give \['panda_joint1'"):
        _panda(arm_joints=PANDA_ARM[::-1])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"arm_joints": [*PANDA_ARM, "panda_joint1"]}, "names a joint twice"),
        ({"arm_joints": [*PANDA_ARM, "panda_joint8"]}, "'panda_joint8' is fixed"),
        ({"arm_joints": ["panda_joint0"]}, "unknown arm joint 'panda_joint0'"),
        ({"arm_joints": PANDA_ARM, "arm_group": "arm"}, "not both"),
    ],
)
def test_bad_arm_joints_are_errors(kwargs, message):
    with pytest.raises(PlanningError, match=message):
        _panda(**kwargs)


# --- locked joints ------------------------------------------------------------------------------------
def test_locked_values_place_the_fingers():
    closed, opened = _panda(), _panda(locked={"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03})
    assert opened.locked_values == {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}
    q = closed.home
    gap = [
        np.linalg.norm(r.fk(q, "panda_leftfinger")[:3, 3] - r.fk(q, "panda_rightfinger")[:3, 3])
        for r in (closed, opened)
    ]
    assert gap[1] - gap[0] == pytest.approx(0.06)


@pytest.mark.parametrize(
    ("locked", "message"),
    [
        ({"panda_finger_joint1": 0.05}, r"'panda_finger_joint1': value 0.05 is outside its limits \[0.0, 0.04\]"),
        ({"panda_finger_joint2": -0.001}, r"value -0.001 is outside its limits"),
        ({"panda_finger_joint1": float("nan")}, "outside its limits"),
        ({"panda_hand_joint": 0.0}, "'panda_hand_joint' is fixed .*no value to lock"),
        ({"panda_joint3": 0.0}, "'panda_joint3' is an arm joint"),
        ({"gripper_joint": 0.0}, "'gripper_joint' is not a joint"),
    ],
)
def test_bad_locked_values_are_refused_not_clamped(locked, message):
    with pytest.raises(PlanningError, match=message):
        _panda(locked=locked)


# --- limits -------------------------------------------------------------------------------------------
def test_velocity_from_the_urdf_acceleration_and_jerk_as_given():
    panda = _panda(acceleration=[15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0], jerk=5000.0)
    np.testing.assert_allclose(panda.velocity, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(panda.acceleration, [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
    np.testing.assert_allclose(panda.jerk, 5000.0)
    limits = Limits.from_robot(panda, acceleration_scale=0.5)
    np.testing.assert_allclose(limits.velocity, panda.velocity)
    np.testing.assert_allclose(limits.acceleration, [7.5, 3.75, 5.0, 6.25, 7.5, 10.0, 10.0])
    np.testing.assert_allclose(limits.jerk, 5000.0)
    np.testing.assert_allclose(_panda(velocity=1.0).velocity, 1.0)


def test_acceleration_that_was_not_given_is_an_error_when_asked_for():
    panda = _panda()
    assert panda.jerk is None
    with pytest.raises(PlanningError, match=r"panda\.urdf: no acceleration limits .*pass acceleration="):
        panda.acceleration  # noqa: B018 - the property raises
    with pytest.raises(PlanningError, match="no acceleration limits"):
        Limits.from_robot(panda)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"acceleration": [1.0, 2.0]}, r"scalar or shape \(7,\)"),
        ({"acceleration": 0.0}, "acceleration limits .* must be positive"),
        ({"jerk": -1.0}, "jerk limits .* must be positive"),
        ({"velocity": float("inf")}, "velocity limits .* must be positive and finite"),
    ],
)
def test_bad_limits_are_errors(kwargs, message):
    with pytest.raises(PlanningError, match=message):
        _panda(**kwargs)


def test_acceleration_scale_must_be_positive():
    with pytest.raises(PlanningError, match="acceleration_scale"):
        Limits.from_robot(_panda(acceleration=5.0), acceleration_scale=0.0)


# --- named states -------------------------------------------------------------------------------------
def test_home_state_chooses_among_the_named_states(moveit_srdf):
    panda = _panda(moveit_srdf, arm_group="panda_arm", home_state="extended")
    assert panda.home_state == "extended"
    np.testing.assert_array_equal(panda.home, EXTENDED)
    np.testing.assert_array_equal(panda.named_state("ready"), READY)
    np.testing.assert_array_equal(panda.named_state("stretched"), EXTENDED)  # the finger's value is not the arm's


def test_a_state_named_home_comes_first(tmp_path):
    states = _state("ready", "arm", READY) + _state("home", "arm", EXTENDED)
    assert _panda(_srdf(tmp_path, ARM_GROUP + states)).home_state == "home"


def test_given_home_configuration():
    panda = _panda(home=READY)
    assert panda.home_state is None
    np.testing.assert_array_equal(panda.home, READY)
    panda.home[0] = 1.0  # a copy: the model's home stays
    assert panda.home[0] == 0.0


def test_no_home_is_an_error_when_asked_for(tmp_path):
    panda = _panda(_srdf(tmp_path, ARM_GROUP))
    assert panda.home_state is None
    with pytest.raises(PlanningError, match="no home configuration: .* names no state .*pass home_state= or home="):
        panda.home  # noqa: B018 - the property raises
    with pytest.raises(PlanningError, match="no SRDF was given"):
        _panda(None).home  # noqa: B018


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"home_state": "folded"}, r"no state 'folded'; its states are \['open', 'stretched', 'ready', 'extended'\]"),
        ({"home_state": "open"}, r"state 'open' gives no value for the arm joint\(s\) \['panda_joint1'"),
        ({"home": [0.0] * 7}, "outside the joint limits"),  # panda_joint4 lies in [-3.07, -0.07]
        ({"home": READY[:6]}, r"shape \(7,\)"),
        ({"home": READY, "home_state": "ready"}, "not both"),
    ],
)
def test_bad_home_is_an_error(moveit_srdf, kwargs, message):
    with pytest.raises(PlanningError, match=message):
        _panda(moveit_srdf, arm_group="panda_arm", **kwargs)


def test_state_outside_the_limits_is_an_error(tmp_path):
    panda = _panda(_srdf(tmp_path, ARM_GROUP + _state("zero", "other", [0.0] * 7)), home=READY)
    with pytest.raises(PlanningError, match=r"state 'zero': panda_joint4 = 0.0 is outside its limits"):
        panda.named_state("zero")
    with pytest.raises(PlanningError, match="state 'zero'"):  # chosen as home, as the only state for the arm
        _panda(_srdf(tmp_path, ARM_GROUP + _state("zero", "other", [0.0] * 7)))
