"""A small MotionBenchMaker-format suite of a robot that is not a UR5, written for the tests.

``write_panda_suite(folder)`` copies the Franka Panda of ``example-robot-data`` into ``folder`` (its URDF
without visuals and with its mesh paths pointing into the folder, its collision meshes, its SRDF) and writes
``problems.tar.bz2`` in the file format of the UR5 suite: a top-level ``problems/`` with ``<scene>_panda/``
folders of ``sceneNNNN.yaml`` (a couple of boxes) and ``requestNNNN.yaml`` (a start state of the seven arm
joints and the two fingers, goal constraints on the arm joints). Starts and goals are drawn from a seeded
generator until both are collision-free under the library's checker.

The suite carries no ``suite.yaml``: the loader must find the robot, its joints and its tool frame itself.
"""

from __future__ import annotations

import importlib.metadata
import shutil
import tarfile
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from planning.collision import CollisionChecker, CollisionWorld
from planning.robot import RobotModel

ROBOT = "panda"
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
TOOL_FRAME = "panda_hand_tcp"  # the parent link of the SRDF's end effector
GROUP = "arm"  # the SRDF group of the seven arm joints (listed as <joint> elements)
MIN_TRAVEL = 1.5  # rad: the least L2 distance between a start and its goal


@dataclass(frozen=True)
class Box:
    """A box obstacle as the generator writes it.

    Attributes:
        name: the collision object's id.
        size: (3,) full sizes (m).
        position: (3,) centre in the robot's base frame (m).
        yaw: rotation about z (rad).
    """

    name: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    yaw: float = 0.0

    def pose(self) -> np.ndarray:
        """The (4, 4) pose of the box centre."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        T = np.eye(4)
        T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        T[:3, 3] = self.position
        return T

    def quaternion_xyzw(self) -> list[float]:
        """The box orientation as MoveIt writes it: (x, y, z, w)."""
        return [0.0, 0.0, float(np.sin(self.yaw / 2)), float(np.cos(self.yaw / 2))]


TABLE = Box("table", (1.2, 1.2, 0.04), (0.3, 0.0, -0.03))
# "table_pick" is an MBM scene name, "box_wall" is not: the loader lists the MBM scenes first
SCENE_BOXES: dict[str, tuple[Box, ...]] = {
    "box_wall": (TABLE, Box("wall", (0.06, 0.5, 0.5), (0.55, 0.0, 0.25), yaw=0.3)),
    "table_pick": (TABLE, Box("shelf", (0.4, 0.4, 0.04), (0.45, 0.1, 0.75), yaw=-0.4)),
}
# a pair the scenes' allowed-collision matrix allows (the base sits next to the table top)
ACM_PAIR = ("panda_link0", "panda_link1")


@dataclass(frozen=True)
class GeneratedProblem:
    """What the generator wrote for one problem.

    Attributes:
        scene: the scene's name.
        index: the problem number (1-based, as in the file names).
        boxes: the obstacles.
        start: (7,) start of the arm joints (rad), in ``ARM`` order.
        goal: (7,) goal of the arm joints (rad).
    """

    scene: str
    index: int
    boxes: tuple[Box, ...]
    start: np.ndarray
    goal: np.ndarray


def panda_description() -> tuple[Path, Path, Path]:
    """The Panda of ``example-robot-data``: its URDF, its SRDF and the folder its ``package://`` paths start in."""
    share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
    robot = share / "example-robot-data" / "robots" / "panda_description"
    return robot / "urdf" / "panda.urdf", robot / "srdf" / "panda.srdf", share


def copy_robot(urdf: Path, srdf: Path, package_root: Path, folder: Path, name: str) -> None:
    """Copy a robot into a suite folder as ``<name>.urdf`` and ``<name>.srdf``, with its collision meshes.

    The copy drops every ``<visual>`` and points each collision mesh at ``package://meshes/...`` (resolved
    against the suite folder, as in the UR5 suite).

    Args:
        urdf: the robot's URDF.
        srdf: the robot's SRDF.
        package_root: the folder ``package://`` paths of the URDF start in.
        folder: the suite folder (created when missing).
        name: the robot's name in the suite.
    """
    folder.mkdir(parents=True, exist_ok=True)
    tree = ET.parse(urdf)
    for link in tree.getroot().iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        for mesh in link.iterfind("collision/geometry/mesh"):
            source = package_root / mesh.get("filename", "").removeprefix("package://")
            target = folder / "meshes" / source.name
            target.parent.mkdir(exist_ok=True)
            shutil.copyfile(source, target)
            mesh.set("filename", f"package://meshes/{source.name}")
    tree.write(folder / f"{name}.urdf", encoding="utf-8", xml_declaration=True)
    shutil.copyfile(srdf, folder / f"{name}.srdf")


def _scene_yaml(scene: str, boxes: tuple[Box, ...]) -> dict:
    return {
        "name": scene,
        "robot_model_name": ROBOT,
        "robot_state": {"joint_state": {"name": [*ARM, *FINGERS], "position": [0.0] * (len(ARM) + len(FINGERS))}},
        "world": {
            "collision_objects": [
                {
                    "id": b.name,
                    "primitives": [{"type": "box", "dimensions": list(b.size)}],
                    "primitive_poses": [{"position": list(b.position), "orientation": b.quaternion_xyzw()}],
                }
                for b in boxes
            ]
        },
        "allowed_collision_matrix": {"entry_names": list(ACM_PAIR), "entry_values": [[False, True], [True, False]]},
    }


def _request_yaml(start: np.ndarray, goal: np.ndarray) -> dict:
    return {
        "group_name": GROUP,
        "start_state": {
            "joint_state": {"name": [*ARM, *FINGERS], "position": [float(x) for x in start] + [0.0] * len(FINGERS)}
        },
        "goal_constraints": [
            {"joint_constraints": [{"joint_name": j, "position": float(x)} for j, x in zip(ARM, goal, strict=True)]}
        ],
        "allowed_planning_time": 5,
    }


def _free_configuration(robot: RobotModel, checker: CollisionChecker, rng: np.random.Generator) -> np.ndarray:
    while True:
        q = robot.random_configuration(rng)
        if checker.is_valid(q):
            return q


def write_panda_suite(folder: Path, per_scene: int = 2, seed: int = 0) -> list[GeneratedProblem]:
    """Write a Panda suite of ``per_scene`` problems in each scene of ``SCENE_BOXES`` into ``folder``.

    Args:
        folder: the suite folder (created when missing).
        per_scene: problems per scene.
        seed: seed of the generator that draws the starts and goals.

    Returns:
        The problems written, scene by scene (scenes in ``SCENE_BOXES`` order).
    """
    urdf, srdf, share = panda_description()
    copy_robot(urdf, srdf, share, folder, ROBOT)
    robot = RobotModel(
        folder / f"{ROBOT}.urdf",
        folder / f"{ROBOT}.srdf",
        arm_joints=list(ARM),
        tool_frame=TOOL_FRAME,
        package_dirs=[folder],
    )
    rng = np.random.default_rng(seed)
    written: list[GeneratedProblem] = []
    with tempfile.TemporaryDirectory(prefix="mbm-panda-") as staging:
        root = Path(staging) / "problems"
        for scene, boxes in SCENE_BOXES.items():
            world = CollisionWorld()
            for b in boxes:
                world.add_box(b.name, b.size, b.pose())
            checker = CollisionChecker(robot, world)
            scene_folder = root / f"{scene}_{ROBOT}"
            scene_folder.mkdir(parents=True)
            for index in range(1, per_scene + 1):
                start = _free_configuration(robot, checker, rng)
                goal = _free_configuration(robot, checker, rng)
                while np.linalg.norm(goal - start) < MIN_TRAVEL:
                    goal = _free_configuration(robot, checker, rng)
                (scene_folder / f"scene{index:04d}.yaml").write_text(yaml.safe_dump(_scene_yaml(scene, boxes)))
                (scene_folder / f"request{index:04d}.yaml").write_text(yaml.safe_dump(_request_yaml(start, goal)))
                written.append(GeneratedProblem(scene=scene, index=index, boxes=boxes, start=start, goal=goal))
        pack_problems(root, folder / "problems.tar.bz2")
    return written


def pack_problems(problems: Path, archive: Path) -> None:
    """Write the folder ``problems`` as the top-level ``problems/`` of a bz2 tar archive."""
    with tarfile.open(archive, "w:bz2") as tar:
        tar.add(problems, arcname="problems")
