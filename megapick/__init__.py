"""megapick: vision-guided pick-and-place of Megablocks with a UR5 in pybullet."""

from pathlib import Path

from megapick.errors import AssetError, MegapickError, ScenarioError

ASSETS = Path(__file__).resolve().parent / "assets"
ROBOT_URDF = ASSETS / "ur5_gripper.urdf"
ROBOT_SRDF = ASSETS / "ur5_gripper.srdf"
ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
FINGER_JOINTS = ("left_finger_joint", "right_finger_joint")
TCP_FRAME = "tcp"

__all__ = [
    "ARM_JOINTS",
    "ASSETS",
    "FINGER_JOINTS",
    "ROBOT_SRDF",
    "ROBOT_URDF",
    "TCP_FRAME",
    "AssetError",
    "MegapickError",
    "ScenarioError",
]
