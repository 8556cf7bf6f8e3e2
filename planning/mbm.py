"""MotionBenchMaker (MBM) suites of any robot: MoveIt scene + request YAMLs -> CollisionWorld + start/goal.

A suite folder holds ``problems.tar.bz2`` (a top-level ``problems/`` folder with one folder per scene,
``<scene>_<robot>/``, of ``sceneNNNN.yaml`` and ``requestNNNN.yaml``), the robot's ``<robot>.urdf`` and
``<robot>.srdf``, and the meshes the URDF references (``package://`` roots resolve against the suite folder).
The MBM UR5 suite (../shared/benchmarks/mbm-ur5: 7 scenes x 100 problems, folders ``<scene>_ur5/``) is one.

What a suite says about its robot, without being told:
- the robot: the stem of the folder's only SRDF (the UR5 suite's ``ur5.srdf``); a folder that holds the SRDFs
  of several robots, or none, is refused;
- the planned joints: those the requests' goal constraints name, in the order of their start state (the
  UR5's are ``ARM_JOINTS``); every other joint of the URDF is locked at 0 (clamped into its limits);
- the tool frame: the tip link of the planning group's ``<chain>`` in the SRDF (the group is the requests'
  ``group_name``), else the parent link of the SRDF's end effector; refused when end effectors of several
  links leave it open;
- the scenes: the archive's ``<scene>_<robot>`` folders, the MBM scenes first in ``SCENES`` order, then any
  others by name; a folder of another robot is refused.

A suite may carry ``suite.yaml`` to name these itself: ``robot`` (required in the file), ``urdf`` and ``srdf``
(file names in the suite folder; default ``<robot>.urdf`` and ``<robot>.srdf``), ``tool_frame``, ``group``,
``joints`` (a list, the planned joints in order) and ``scenes`` (a list). Unknown keys are errors.

The archive is extracted once into a cache folder outside the repository (``$PLANNING_CACHE``, else
``<tempdir>/planning-cache``), keyed by the robot and the archive's size and modification time, so repeated
runs are fast.

Scene conventions (MoveIt): box ``dimensions`` are full sizes, cylinder ``[length, radius]`` (along z),
sphere ``[radius]``; quaternions are (x, y, z, w); a primitive's world pose is the object ``pose`` (identity
when absent) times its ``primitive_pose``.

Example:
    >>> suite = MBMSuite("../shared/benchmarks/mbm-ur5")
    >>> suite.robot_name, suite.tool_frame
    ('ur5', 'ee_link')
    >>> robot = suite.robot()
    >>> problems = suite.problems(per_scene=2)
"""

from __future__ import annotations

import logging
import os
import shutil
import tarfile
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from planning.collision import CollisionWorld
from planning.errors import PlanningError
from planning.robot import RobotModel

log = logging.getLogger(__name__)

__all__ = [
    "ARM_JOINTS",
    "SCENES",
    "SUITE_FILE",
    "MBMProblem",
    "MBMSuite",
    "MBMSuiteSpec",
    "quaternion_xyzw_to_matrix",
]

SCENES = (
    "table_pick",
    "table_under_pick",
    "box",
    "bookshelf_small",
    "bookshelf_tall",
    "bookshelf_thin",
    "cage",
)
# the MBM UR5's planned joints, as its requests name them
ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
SUITE_FILE = "suite.yaml"
_SUITE_KEYS = ("robot", "urdf", "srdf", "tool_frame", "group", "joints", "scenes")

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def quaternion_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion given as (x, y, z, w) (normalised here)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _pose(d: dict | None, where: str) -> np.ndarray:
    T = np.eye(4)
    if d is None:
        return T
    try:
        T[:3, 3] = np.asarray(d.get("position", [0, 0, 0]), dtype=float)
        T[:3, :3] = quaternion_xyzw_to_matrix(np.asarray(d.get("orientation", [0, 0, 0, 1]), dtype=float))
    except (TypeError, ValueError) as exc:
        raise PlanningError(f"{where}: bad pose {d} ({exc})") from exc
    return T


def _robot_from_files(folder: Path) -> str:
    """The robot a suite folder without ``suite.yaml`` holds: the stem of its only SRDF."""
    srdfs = sorted(p.stem for p in folder.glob("*.srdf"))
    if not srdfs:
        urdfs = sorted(p.name for p in folder.glob("*.urdf"))
        raise PlanningError(
            f"MBM suite {folder}: no SRDF file (URDFs here: {urdfs}); a suite holds <robot>.urdf and "
            f"<robot>.srdf, or names its files in {SUITE_FILE}"
        )
    if len(srdfs) > 1:
        raise PlanningError(
            f"MBM suite {folder}: the SRDFs of several robots {srdfs}; name the suite's robot in "
            f"{folder / SUITE_FILE} (robot: NAME)"
        )
    return srdfs[0]


def _text(data: dict, key: str, path: Path) -> str | None:
    value = data.get(key)
    if value is not None and (not isinstance(value, str) or not value):
        raise PlanningError(f"{path}: '{key}' must be a non-empty string, got {value!r}")
    return value


def _names(data: dict, key: str, path: Path) -> tuple[str, ...] | None:
    value = data.get(key)
    if value is None:
        return None
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise PlanningError(f"{path}: '{key}' must be a non-empty list of names, got {value!r}")
    if len(set(value)) != len(value):
        raise PlanningError(f"{path}: '{key}' names some entries twice: {value}")
    return tuple(value)


@dataclass(frozen=True)
class MBMSuiteSpec:
    """What a suite folder states about its robot: from ``suite.yaml``, else from its files.

    Attributes:
        robot: the robot's name, the suffix of the scene folders (``<scene>_<robot>``).
        urdf: the robot's URDF file.
        srdf: the robot's SRDF file.
        tool_frame: the tool frame, when ``suite.yaml`` names it (else found in the SRDF).
        group: the planning group, when ``suite.yaml`` names it (else the requests' ``group_name``).
        joints: the planned joints in order, when ``suite.yaml`` names them (else the requests' joints).
        scenes: the scenes in order, when ``suite.yaml`` names them (else the archive's folders).
    """

    robot: str
    urdf: Path
    srdf: Path
    tool_frame: str | None = None
    group: str | None = None
    joints: tuple[str, ...] | None = None
    scenes: tuple[str, ...] | None = None

    @classmethod
    def read(cls, folder: str | Path) -> MBMSuiteSpec:
        """Read ``<folder>/suite.yaml``, or infer the robot from the folder's files when there is none.

        Raises:
            PlanningError: the folder is missing, ``suite.yaml`` is malformed or has unknown keys, or the
                files leave the robot open (no SRDF, or the SRDFs of several robots).
        """
        folder = Path(folder)
        if not folder.is_dir():
            raise PlanningError(f"MBM suite folder not found: {folder}")
        path = folder / SUITE_FILE
        if not path.is_file():
            robot = _robot_from_files(folder)
            return cls(robot=robot, urdf=folder / f"{robot}.urdf", srdf=folder / f"{robot}.srdf")
        try:
            data = yaml.load(path.read_text(), Loader=_Loader)
        except yaml.YAMLError as exc:
            raise PlanningError(f"{path}: not valid YAML ({exc})") from exc
        if not isinstance(data, dict):
            raise PlanningError(f"{path}: expected a mapping of {list(_SUITE_KEYS)}, got {data!r}")
        unknown = sorted(str(k) for k in data if k not in _SUITE_KEYS)
        if unknown:
            raise PlanningError(f"{path}: unknown key(s) {unknown}; known: {list(_SUITE_KEYS)}")
        robot = _text(data, "robot", path)
        if robot is None:
            raise PlanningError(f"{path}: 'robot' is required (the suffix of the scene folders)")
        return cls(
            robot=robot,
            urdf=folder / (_text(data, "urdf", path) or f"{robot}.urdf"),
            srdf=folder / (_text(data, "srdf", path) or f"{robot}.srdf"),
            tool_frame=_text(data, "tool_frame", path),
            group=_text(data, "group", path),
            joints=_names(data, "joints", path),
            scenes=_names(data, "scenes", path),
        )


def _srdf_tool_frame(srdf: Path, group: str | None) -> str:
    """The tool frame an SRDF gives a planning group: its chain's tip link, else its end effector's parent link.

    Raises:
        PlanningError: the SRDF is not valid XML, or it names no such link or several.
    """
    try:
        root = ET.parse(srdf).getroot()
    except ET.ParseError as exc:
        raise PlanningError(f"{srdf}: not valid XML ({exc})") from exc
    if group is not None:
        for g in root.findall("group"):
            tips = {c.get("tip_link", "") for c in g.findall("chain")}
            if g.get("name") == group and len(tips) == 1:
                return tips.pop()
    effectors = root.findall("end_effector")
    own = [e for e in effectors if group is not None and e.get("parent_group") == group]
    links = sorted({e.get("parent_link", "") for e in own or effectors})
    if len(links) != 1:
        found = "no end effector" if not links else f"end effectors on links {links}"
        raise PlanningError(
            f"{srdf}: no tool frame for group {group!r} (no <chain> in the group, {found}); "
            f"name it in {srdf.parent / SUITE_FILE} (tool_frame: LINK)"
        )
    return links[0]


@dataclass(frozen=True)
class MBMProblem:
    """One MBM problem.

    Attributes:
        scene: scene family, e.g. "cage".
        index: problem number (1-based, as in the file names).
        world: the obstacles.
        start: (n,) start configuration (rad or m), the suite's planned joints in ``MBMSuite.joint_names``
            order (the UR5's: ``ARM_JOINTS``, n = 6).
        goal: (n,) goal configuration, same order.
        acm_pairs: robot link pairs the scene's allowed-collision matrix allows.
    """

    scene: str
    index: int
    world: CollisionWorld
    start: np.ndarray
    goal: np.ndarray
    acm_pairs: tuple[tuple[str, str], ...]

    @property
    def name(self) -> str:
        return f"{self.scene}/{self.index:04d}"


class MBMSuite:
    """An MBM suite folder of any robot (see the module docstring for what it holds and what is inferred).

    Args:
        folder: the suite folder (holds problems.tar.bz2, ``<robot>.urdf``, ``<robot>.srdf``, the meshes and
            optionally ``suite.yaml``).
        cache_dir: where to extract the archive; default ``$PLANNING_CACHE`` or ``<tempdir>/planning-cache``.

    Attributes:
        folder: the suite folder.
        spec: what the folder states about its robot.
        robot_name: the robot's name (``spec.robot``), e.g. "ur5".
        urdf: the robot's URDF file.
        srdf: the robot's SRDF file.
        archive: the problems archive.
        cache_dir: the extraction cache.

    Raises:
        PlanningError: the folder leaves the robot open, or the archive, URDF or SRDF is missing.
    """

    def __init__(self, folder: str | Path, cache_dir: str | Path | None = None) -> None:
        self.folder = Path(folder)
        self.spec = MBMSuiteSpec.read(self.folder)
        self.robot_name = self.spec.robot
        self.urdf = self.spec.urdf
        self.srdf = self.spec.srdf
        self.archive = self.folder / "problems.tar.bz2"
        for f in (self.archive, self.urdf, self.srdf):
            if not f.is_file():
                raise PlanningError(f"MBM suite file missing: {f}")
        base = cache_dir or os.environ.get("PLANNING_CACHE") or Path(tempfile.gettempdir()) / "planning-cache"
        self.cache_dir = Path(base)

    # --- what the suite says about its robot ------------------------------------------------------
    @cached_property
    def scenes(self) -> tuple[str, ...]:
        """The suite's scenes in order: ``suite.yaml``'s, else the archive's ``<scene>_<robot>`` folders.

        Raises:
            PlanningError: the archive holds folders of another robot, none of this one, or lacks a named scene.
        """
        root = self.extracted()
        suffix = f"_{self.robot_name}"
        folders = sorted(p.name for p in root.iterdir() if p.is_dir())
        found = [f.removesuffix(suffix) for f in folders if f.endswith(suffix) and f != suffix]
        if self.spec.scenes is not None:
            missing = [s for s in self.spec.scenes if s not in found]
            if missing:
                raise PlanningError(f"{self.archive}: no folder for scene(s) {missing} (expected <scene>{suffix}/)")
            return self.spec.scenes
        foreign = [f for f in folders if not f.endswith(suffix) or f == suffix]
        if foreign:
            raise PlanningError(
                f"{self.archive}: folder(s) {foreign} are not scenes of robot {self.robot_name!r} "
                f"(expected <scene>{suffix}/); a suite holds one robot's problems"
            )
        if not found:
            raise PlanningError(f"{self.archive}: no scene folders <scene>{suffix}/ under problems/")
        return tuple(s for s in SCENES if s in found) + tuple(s for s in found if s not in SCENES)

    @cached_property
    def _first_request(self) -> tuple[Path, dict]:
        folder = self.extracted() / f"{self.scenes[0]}_{self.robot_name}"
        requests = sorted(folder.glob("request*.yaml"))
        if not requests:
            raise PlanningError(f"{folder}: no requestNNNN.yaml files")
        with open(requests[0]) as f:
            return requests[0], yaml.load(f, Loader=_Loader)

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        """The planned joints in order: ``suite.yaml``'s, else the goal constraints' joints of the first request
        in the order of its start state.

        Raises:
            PlanningError: the first request names a goal joint that its start state lacks.
        """
        if self.spec.joints is not None:
            return self.spec.joints
        path, request = self._first_request
        try:
            start = [str(n) for n in request["start_state"]["joint_state"]["name"]]
            goal = {str(c["joint_name"]) for c in request["goal_constraints"][0]["joint_constraints"]}
        except (KeyError, IndexError, TypeError) as exc:
            raise PlanningError(f"{path}: no start state names or goal joint constraints ({exc!r})") from exc
        missing = sorted(goal - set(start))
        if missing:
            raise PlanningError(f"{path}: goal joint(s) {missing} are not in the start state {start}")
        return tuple(n for n in start if n in goal)

    @cached_property
    def group(self) -> str | None:
        """The planning group: ``suite.yaml``'s, else the first request's ``group_name`` (None when absent)."""
        if self.spec.group is not None:
            return self.spec.group
        name = self._first_request[1].get("group_name")
        return str(name) if name else None

    @cached_property
    def tool_frame(self) -> str:
        """The tool frame: ``suite.yaml``'s, else the SRDF's for the planning group (see the module docstring)."""
        if self.spec.tool_frame is not None:
            return self.spec.tool_frame
        return _srdf_tool_frame(self.srdf, self.group)

    def robot(self) -> RobotModel:
        """The suite's robot, collision geometry only, reduced to the planned joints (e.g. the MBM UR5 with its
        robotiq 85 and FT sensor, 6 joints, tool frame ``ee_link``)."""
        return RobotModel(
            self.urdf,
            self.srdf,
            arm_joints=list(self.joint_names),
            tool_frame=self.tool_frame,
            package_dirs=[self.folder],
        )

    # --- problems ---------------------------------------------------------------------------------
    def extracted(self) -> Path:
        """Folder with the extracted ``<scene>_<robot>/`` folders (extracting on first use)."""
        st = self.archive.stat()
        target = self.cache_dir / f"mbm-{self.robot_name}-{st.st_size}-{int(st.st_mtime)}"
        done = target / ".complete"
        if done.is_file():
            return target / "problems"
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix="mbm-extract-", dir=self.cache_dir))
        try:
            with tarfile.open(self.archive, "r:bz2") as tar:
                tar.extractall(tmp, filter="data")
            if not (tmp / "problems").is_dir():
                raise PlanningError(f"{self.archive}: expected a top-level 'problems/' folder")
            (tmp / ".complete").write_text("ok\n")
            try:
                tmp.rename(target)
            except OSError:
                if not done.is_file():  # someone else finished first: keep theirs
                    raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
        log.info("extracted %s into %s", self.archive, target)
        return target / "problems"

    def problems(
        self, scenes: tuple[str, ...] | list[str] | None = None, per_scene: int | None = None
    ) -> list[MBMProblem]:
        """Load problems.

        Args:
            scenes: scene names (default all of the suite's ``scenes``, in that order).
            per_scene: the first K problems of each scene (default all: 100 per scene in the UR5 suite).

        Returns:
            The problems, scene by scene, in the order of their file numbers.

        Raises:
            PlanningError: an unknown scene, or a problem file that does not parse.
        """
        known = self.scenes
        scenes = tuple(scenes) if scenes else known
        unknown = [s for s in scenes if s not in known]
        if unknown:
            raise PlanningError(f"unknown MBM scene(s) {unknown}; known: {known}")
        root = self.extracted()
        joints = self.joint_names
        out: list[MBMProblem] = []
        for scene in scenes:
            folder = root / f"{scene}_{self.robot_name}"
            requests = sorted(folder.glob("request*.yaml"))
            if per_scene is not None:
                requests = requests[:per_scene]
            for req in requests:
                idx = int(req.stem.removeprefix("request"))
                out.append(self.load(scene, idx, folder / f"scene{idx:04d}.yaml", req, joint_names=joints))
        return out

    @staticmethod
    def load(
        scene: str,
        index: int,
        scene_file: Path,
        request_file: Path,
        joint_names: Sequence[str] = ARM_JOINTS,
    ) -> MBMProblem:
        """Parse one scene + request pair.

        Args:
            scene: the scene's name.
            index: the problem's number.
            scene_file: the ``sceneNNNN.yaml`` (obstacles, allowed-collision matrix).
            request_file: the ``requestNNNN.yaml`` (start state, goal joint constraints).
            joint_names: the planned joints, in the order of ``start`` and ``goal`` (default the UR5's).

        Raises:
            PlanningError: a bad pose, an unsupported primitive, a planned joint the request lacks, or a goal
                constraint on a joint that is not planned.
        """
        with open(scene_file) as f:
            sd = yaml.load(f, Loader=_Loader)
        with open(request_file) as f:
            rd = yaml.load(f, Loader=_Loader)
        world = CollisionWorld()
        for obj in sd.get("world", {}).get("collision_objects", []) or []:
            oid = str(obj.get("id", "object"))
            T_obj = _pose(obj.get("pose"), f"{scene_file}:{oid}")
            prims = obj.get("primitives", []) or []
            poses = obj.get("primitive_poses", []) or []
            if len(prims) != len(poses):
                raise PlanningError(f"{scene_file}: object {oid} has {len(prims)} primitives and {len(poses)} poses")
            if obj.get("meshes"):
                raise PlanningError(f"{scene_file}: object {oid} has meshes (not supported by this loader)")
            for k, (prim, pp) in enumerate(zip(prims, poses, strict=True)):
                name = oid if len(prims) == 1 else f"{oid}/{k}"
                T = T_obj @ _pose(pp, f"{scene_file}:{name}")
                dims = [float(x) for x in prim.get("dimensions", [])]
                kind = prim.get("type")
                if kind == "box":
                    world.add_box(name, dims, T)
                elif kind == "cylinder":
                    world.add_cylinder(name, dims[1], dims[0], T)
                elif kind == "sphere":
                    world.add_sphere(name, dims[0], T)
                else:
                    raise PlanningError(f"{scene_file}: object {name} has unsupported primitive type {kind!r}")
        start_js = rd["start_state"]["joint_state"]
        pos = dict(zip(start_js["name"], start_js["position"], strict=True))
        try:
            start = np.array([float(pos[j]) for j in joint_names])
            goals = {c["joint_name"]: float(c["position"]) for c in rd["goal_constraints"][0]["joint_constraints"]}
            goal = np.array([goals[j] for j in joint_names])
        except KeyError as exc:
            raise PlanningError(f"{request_file}: missing joint {exc}") from exc
        unplanned = sorted(set(goals) - set(joint_names))
        if unplanned:
            raise PlanningError(
                f"{request_file}: goal constraints on joint(s) {unplanned} that are not planned {list(joint_names)}"
            )
        acm = sd.get("allowed_collision_matrix") or {}
        names = acm.get("entry_names", []) or []
        values = acm.get("entry_values", []) or []
        pairs = []
        for i, row in enumerate(values):
            for j in range(i + 1, len(row)):
                if row[j]:
                    pairs.append((names[i], names[j]))
        return MBMProblem(scene=scene, index=index, world=world, start=start, goal=goal, acm_pairs=tuple(pairs))
