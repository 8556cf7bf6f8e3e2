"""megapick: vision-guided pick-and-place of Megablocks with a UR5 in pybullet.

The application in layers, lowest first; imports only point down (tests/test_layers.py):

- ``megapick.model``: what the world is (block classes, work cell, scenarios, geometry), numpy only;
- ``megapick.sim``: the pybullet world (cell, gripper, camera, video), the only layer that imports pybullet;
- ``megapick.task``: decisions (task planner, grasps, motion of one pick and place), never ``sim``;
- ``megapick.run``: one scenario run (perception step, executor, pipeline, the KPI record);
- ``megapick.data``: synthetic frames and training records;
- ``megapick.eval``: reports, sweeps, benchmarks;
- ``megapick.cli``: the ``megapick`` command.

This package holds the robot files' paths and names; ``megapick.errors`` and ``megapick.console`` (terminal
output) serve every layer. The libraries ``planning`` and ``perception`` never import megapick.
"""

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
