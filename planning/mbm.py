"""MotionBenchMaker (MBM) UR5 problems: MoveIt scene + request YAMLs -> CollisionWorld + start/goal.

The suite folder holds ``problems.tar.bz2`` (7 scenes x 100 problems, folders ``<scene>_ur5/`` with
``sceneNNNN.yaml`` and ``requestNNNN.yaml``), ``ur5.urdf``, ``ur5.srdf`` and ``meshes/``. The archive is
extracted once into a cache folder outside the repository (``$PLANNING_CACHE``, else
``<tempdir>/planning-cache``), keyed by the archive's size and modification time, so repeated runs are fast.

Scene conventions (MoveIt): box ``dimensions`` are full sizes, cylinder ``[length, radius]`` (along z),
sphere ``[radius]``; quaternions are (x, y, z, w); a primitive's world pose is the object ``pose`` (identity
when absent) times its ``primitive_pose``.

Example:
    >>> suite = MBMSuite("../shared/benchmarks/mbm-ur5")
    >>> robot = suite.robot()
    >>> problems = suite.problems(per_scene=2)
"""

from __future__ import annotations

import logging
import os
import shutil
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from planning.collision import CollisionWorld
from planning.errors import PlanningError
from planning.robot import RobotModel

log = logging.getLogger(__name__)

__all__ = ["ARM_JOINTS", "SCENES", "MBMProblem", "MBMSuite", "quaternion_xyzw_to_matrix"]

SCENES = (
    "table_pick",
    "table_under_pick",
    "box",
    "bookshelf_small",
    "bookshelf_tall",
    "bookshelf_thin",
    "cage",
)
ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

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


@dataclass(frozen=True)
class MBMProblem:
    """One MBM problem.

    Attributes:
        scene: scene family, e.g. "cage".
        index: problem number (1-based, as in the file names).
        world: the obstacles.
        start: (6,) start configuration (rad), arm joints in ``ARM_JOINTS`` order.
        goal: (6,) goal configuration (rad).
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
    """The MBM UR5 suite folder.

    Args:
        folder: the suite folder (holds problems.tar.bz2, ur5.urdf, ur5.srdf, meshes/).
        cache_dir: where to extract the archive; default ``$PLANNING_CACHE`` or ``<tempdir>/planning-cache``.
    """

    def __init__(self, folder: str | Path, cache_dir: str | Path | None = None) -> None:
        self.folder = Path(folder)
        self.archive = self.folder / "problems.tar.bz2"
        for f in (self.archive, self.folder / "ur5.urdf", self.folder / "ur5.srdf"):
            if not f.is_file():
                raise PlanningError(f"MBM suite file missing: {f}")
        base = cache_dir or os.environ.get("PLANNING_CACHE") or Path(tempfile.gettempdir()) / "planning-cache"
        self.cache_dir = Path(base)

    def robot(self) -> RobotModel:
        """The MBM UR5 (robotiq 85, FT sensor), collision geometry only, arm joints only."""
        return RobotModel(
            self.folder / "ur5.urdf",
            self.folder / "ur5.srdf",
            arm_joints=list(ARM_JOINTS),
            tool_frame="ee_link",
            package_dirs=[self.folder],
        )

    def extracted(self) -> Path:
        """Folder with the extracted ``<scene>_ur5/`` folders (extracting on first use)."""
        st = self.archive.stat()
        target = self.cache_dir / f"mbm-ur5-{st.st_size}-{int(st.st_mtime)}"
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
            scenes: scene names (default all of ``SCENES``).
            per_scene: the first K problems of each scene (default all 100).
        """
        scenes = tuple(scenes) if scenes else SCENES
        unknown = [s for s in scenes if s not in SCENES]
        if unknown:
            raise PlanningError(f"unknown MBM scene(s) {unknown}; known: {SCENES}")
        root = self.extracted()
        out: list[MBMProblem] = []
        for scene in scenes:
            folder = root / f"{scene}_ur5"
            requests = sorted(folder.glob("request*.yaml"))
            if per_scene is not None:
                requests = requests[:per_scene]
            for req in requests:
                idx = int(req.stem.removeprefix("request"))
                out.append(self.load(scene, idx, folder / f"scene{idx:04d}.yaml", req))
        return out

    @staticmethod
    def load(scene: str, index: int, scene_file: Path, request_file: Path) -> MBMProblem:
        """Parse one scene + request pair."""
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
            start = np.array([float(pos[j]) for j in ARM_JOINTS])
            goals = {c["joint_name"]: float(c["position"]) for c in rd["goal_constraints"][0]["joint_constraints"]}
            goal = np.array([goals[j] for j in ARM_JOINTS])
        except KeyError as exc:
            raise PlanningError(f"{request_file}: missing joint {exc}") from exc
        acm = sd.get("allowed_collision_matrix") or {}
        names = acm.get("entry_names", []) or []
        values = acm.get("entry_values", []) or []
        pairs = []
        for i, row in enumerate(values):
            for j in range(i + 1, len(row)):
                if row[j]:
                    pairs.append((names[i], names[j]))
        return MBMProblem(scene, index, world, start, goal, tuple(pairs))
