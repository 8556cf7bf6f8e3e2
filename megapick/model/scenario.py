"""Scenario YAML (version 1) -> typed, validated, frozen objects.

A scenario says which blocks lie on the table (explicit poses and/or random spawning),
where each class goes, and how the camera, the robot's limits, the placement tolerances,
the planner and the perception mode are set. It is parsed once, at this boundary: every
problem (unknown key at any level, wrong type, out-of-range number, unknown class,
overlapping or off-table blocks, ...) raises :class:`megapick.errors.ScenarioError`
naming the file, the field path (``blocks[2].class``) and the bad value.

``Scenario.layout(seed)`` expands random spawning into concrete block placements,
deterministically from the seed (``numpy.random.default_rng(seed)``, rejection sampling).

The schema is documented for users in ``docs/scenario.md``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from megapick.errors import ScenarioError
from megapick.model import catalog, workcell
from megapick.model.geometry import (
    FootprintPolygon,
    box_polygon,
    convex_hull,
    points_polygon_distance,
    polygons_overlap,
    rot_z,
    rpy_matrix,
)

__all__ = [
    "BlockPlacement",
    "BlockSpec",
    "CameraSpec",
    "KeepOutBox",
    "KeepOutDisc",
    "RandomSpawn",
    "RobotLimits",
    "Scenario",
    "SCENARIOS_DIR",
    "TargetSpec",
    "Tolerances",
    "VERSION",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "table_region",
]

log = logging.getLogger(__name__)

VERSION = 1
SCENARIOS_DIR = Path(__file__).resolve().parents[2] / "scenarios"

ORIENTATION_MODES = ("upright", "any")
PERCEPTION_MODES = ("oracle", "detector")
RENDERERS = ("auto", "egl", "tiny")
DEFAULT_PLANNER = "rrtconnect"
N_JOINTS = 6

# The table top free for blocks: x in [0, 1], y in [ledge front, 0.8].
TABLE_X = (float(workcell.TABLE.lower[0]), float(workcell.TABLE.upper[0]))
TABLE_Y = (float(workcell.TABLE.lower[1]), float(workcell.TABLE.upper[1]))
LEDGE_FRONT_Y = float(workcell.LEDGE.upper[1])  # 0.155

# Yaw of the class targets unless a scenario says otherwise: the block's long side (Y) along the table's
# long side (x). At yaw 0 the Y2 blocks at the default targets on y = 0.774 would hang 5.5 mm over the
# table's edge and two pairs of default targets would overlap; at pi/2 every default target lies on the
# table and the closest two are 27 mm apart.
DEFAULT_TARGET_YAW = math.pi / 2
DEFAULT_MIN_SPACING = 0.04  # m, free gap between random blocks: room, with margin, for an open finger (~16 mm)
DEFAULT_TARGET_CLEARANCE = 0.05  # m, random blocks keep this far from every class target point
_EPS_OVERLAP = 1e-4  # m: explicit blocks may touch, not interpenetrate by more than this
_TRIES_PER_BLOCK = 40
_POSITIONS_PER_TRY = 32
_RESTARTS = 6
# Height band (m above the table top) that the "table" camera region must see: blocks and short towers.
_TABLE_REGION_HEIGHT = 0.12
_TABLE_REGION_MARGIN = 8  # px

COLOR_NAMES: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.10, 0.10, 1.0),
    "green": (0.10, 0.65, 0.15, 1.0),
    "blue": (0.10, 0.25, 0.85, 1.0),
    "yellow": (0.95, 0.85, 0.10, 1.0),
    "orange": (0.95, 0.50, 0.05, 1.0),
    "purple": (0.55, 0.20, 0.70, 1.0),
    "cyan": (0.10, 0.80, 0.85, 1.0),
    "magenta": (0.90, 0.15, 0.65, 1.0),
    "pink": (0.98, 0.60, 0.75, 1.0),
    "brown": (0.55, 0.35, 0.15, 1.0),
    "white": (0.95, 0.95, 0.95, 1.0),
    "grey": (0.50, 0.50, 0.50, 1.0),
    "gray": (0.50, 0.50, 0.50, 1.0),
    "black": (0.08, 0.08, 0.08, 1.0),
}
RGBA = tuple[float, float, float, float]
_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_.+-]*$")


# ---------------------------------------------------------------------------------------------
# Typed scenario objects
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TargetSpec:
    """Where the blocks of one class are put.

    Attributes:
        x, y: target position on the table (m, world); the block's bottom-face centre goes there.
        yaw: the block's yaw at the target (rad, about the world z); default pi/2: the block's long
            side along the table's long side (x).
        stack: further blocks of the class are stacked on the first (else a free slot is used).
    """

    x: float
    y: float
    yaw: float = DEFAULT_TARGET_YAW
    stack: bool = True


@dataclass(frozen=True, eq=False)
class CameraSpec:
    """The RGB-D camera.

    Attributes:
        width, height: full sensor resolution (px).
        hfov: horizontal field of view of the full sensor image (rad).
        region: crop ``(u0, v0, u1, v1)`` of the full image that is rendered (``u1``, ``v1``
            exclusive), None (or ``"full"``) for the full image, or ``"table"``: the crop that sees
            the whole table top, computed for this spec's resolution and pose when it is used
            (:meth:`resolved_region`). Scenario files get the computed tuple at parse time.
        depth_noise: depth noise sigma (m).
        position: (3,) optical centre in the world (m).
        rotation: (3, 3) world <- optical frame (z forward, x right, y down).
        renderer: ``"auto"`` (EGL when available, else TinyRenderer), ``"egl"`` or ``"tiny"``.
    """

    width: int = workcell.CAMERA_WIDTH
    height: int = workcell.CAMERA_HEIGHT
    hfov: float = workcell.CAMERA_HFOV
    region: tuple[int, int, int, int] | str | None = "table"
    depth_noise: float = workcell.CAMERA_DEPTH_NOISE
    position: np.ndarray = field(default_factory=lambda: _frozen_array(workcell.CAMERA_POSITION))
    rotation: np.ndarray = field(default_factory=lambda: _frozen_array(workcell.camera_rotation()))
    renderer: str = "auto"

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _frozen_array(self.position))
        object.__setattr__(self, "rotation", _frozen_array(self.rotation))
        if self.region == "full":
            object.__setattr__(self, "region", None)
        elif isinstance(self.region, list):
            object.__setattr__(self, "region", tuple(self.region))

    def __eq__(self, other: object) -> bool:
        return _fields_equal(self, other)

    __hash__ = None  # type: ignore[assignment]

    def resolved_region(self) -> tuple[int, int, int, int] | None:
        """The crop as pixels (``"table"`` computed with :func:`table_region`), or None for the full image."""
        if self.region == "table":
            return table_region(self.width, self.height, self.hfov, self.position, self.rotation)
        return self.region  # type: ignore[return-value]

    @property
    def fx(self) -> float:
        """Focal length of the full sensor image (px); square pixels."""
        return (self.width / 2.0) / math.tan(self.hfov / 2.0)

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) of the rendered image, after the region crop (px)."""
        region = self.resolved_region()
        if region is None:
            return self.width, self.height
        u0, v0, u1, v1 = region
        return u1 - u0, v1 - v0


@dataclass(frozen=True)
class RobotLimits:
    """Joint limits used for timing, and the gripper's force.

    Attributes:
        velocity: rad/s, one value for all joints or a tuple of 6.
        acceleration: rad/s^2, scalar or tuple of 6.
        jerk: rad/s^3, scalar or tuple of 6.
        holding_acceleration_scale: factor (0, 1] applied to the acceleration (and jerk) while a block is held.
        gripper_force: finger closing force (N).
    """

    velocity: float | tuple[float, ...] = 3.14
    acceleration: float | tuple[float, ...] = 5.0
    jerk: float | tuple[float, ...] = 50.0
    holding_acceleration_scale: float = 1.0
    gripper_force: float = 20.0

    def vector(self, name: str, n: int = N_JOINTS) -> np.ndarray:
        """One limit as a per-joint array (n,): ``name`` is "velocity", "acceleration" or "jerk"."""
        if name not in ("velocity", "acceleration", "jerk"):
            raise ScenarioError("<RobotLimits>", f"robot.{name}", name, "not one of velocity, acceleration, jerk")
        v = getattr(self, name)
        return np.full(n, float(v)) if isinstance(v, float | int) else np.asarray(v, dtype=float)


@dataclass(frozen=True)
class Tolerances:
    """Placement tolerances: a block counts as placed when within both.

    Attributes:
        position: horizontal distance of the block from its target (m).
        yaw: yaw error, modulo the class's symmetry (rad).
    """

    position: float = 0.005
    yaw: float = 0.0524


@dataclass(frozen=True)
class BlockSpec:
    """One explicit block of the YAML, as written (see ``Scenario.layout`` for the concrete pose).

    Attributes:
        cls: class name.
        x, y: position of the block-frame origin on the table (m).
        yaw: rotation about the world z (rad).
        resting: resting pose name (``"upright"`` by default), or None when ``rpy`` is given.
        rpy: full orientation (roll, pitch, yaw, rad; R = Rz(yaw) Ry(pitch) Rx(roll)), or None.
        id: block id, or None (then ``"<class>#<k>"``).
        color: RGBA in [0, 1], or None for the class colour.
    """

    cls: str
    x: float
    y: float
    yaw: float = 0.0
    resting: str | None = "upright"
    rpy: tuple[float, float, float] | None = None
    id: str | None = None
    color: RGBA | None = None


@dataclass(frozen=True)
class KeepOutDisc:
    """A disc on the table that random blocks keep off (m)."""

    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class KeepOutBox:
    """An axis-aligned rectangle on the table that random blocks keep off (m)."""

    x: tuple[float, float]
    y: tuple[float, float]


@dataclass(frozen=True)
class RandomSpawn:
    """Random spawning of blocks.

    Attributes:
        count: number of blocks.
        classes: classes to draw from (uniformly).
        distinct: every block of a different class (needs ``count <= len(classes)``).
        region: ((x0, x1), (y0, y1)) that each block's whole footprint lies in (m).
        min_spacing: smallest free gap between blocks (m).
        orientation: ``"upright"`` or ``"any"`` (a random stable resting pose of the class per block).
        yaw: (lo, hi) range of the uniform yaw (rad).
        keep_out_base: the disc below the robot base, or None (rule off).
        keep_out_area: the target area, or None (rule off).
        target_clearance: random blocks keep this far (m) from every class target point; None = rule off.
        color: RGBA for every random block, or None for the class colours.
    """

    count: int
    classes: tuple[str, ...] = catalog.CLASS_NAMES
    distinct: bool = False
    region: tuple[tuple[float, float], tuple[float, float]] = workcell.SPAWN_REGION
    min_spacing: float = DEFAULT_MIN_SPACING
    orientation: str = "upright"
    yaw: tuple[float, float] = (-math.pi, math.pi)
    keep_out_base: KeepOutDisc | None = KeepOutDisc(*workcell.BASE_KEEP_OUT_CENTER, workcell.BASE_KEEP_OUT_RADIUS)
    keep_out_area: KeepOutBox | None = KeepOutBox(*workcell.TARGET_AREA)
    target_clearance: float | None = DEFAULT_TARGET_CLEARANCE
    color: RGBA | None = None


@dataclass(frozen=True, eq=False)
class BlockPlacement:
    """A concrete block on the table.

    Attributes:
        id: unique block id.
        cls: class name.
        position: (3,) world position of the block-frame origin (bottom-face centre), m.
        rotation: (3, 3) world <- block rotation.
        yaw: rotation about the world z after the resting pose (rad).
        resting: resting pose name, or ``"custom"`` for an ``rpy`` orientation that is none of them.
        color: RGBA in [0, 1].
    """

    id: str
    cls: str
    position: np.ndarray
    rotation: np.ndarray
    yaw: float
    resting: str
    color: RGBA

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _frozen_array(self.position))
        object.__setattr__(self, "rotation", _frozen_array(self.rotation))

    def __eq__(self, other: object) -> bool:
        return _fields_equal(self, other)

    __hash__ = None  # type: ignore[assignment]

    @property
    def pose(self) -> np.ndarray:
        """(4, 4) world <- block."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, self.position
        return T

    def footprint(self) -> np.ndarray:
        """(k, 2) convex polygon (counter-clockwise) of the block's bounding box seen from above (m)."""
        return _footprint(catalog.CATALOG[self.cls], self.position, self.rotation)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring and docs/scenario.md)."""

    name: str
    seed: int
    source: str
    description: str
    blocks: tuple[BlockSpec, ...]
    random: RandomSpawn | None
    targets: dict[str, TargetSpec]
    camera: CameraSpec
    robot: RobotLimits
    tolerances: Tolerances
    planner: str = DEFAULT_PLANNER
    perception: str = "oracle"

    @property
    def block_count(self) -> int:
        """Number of blocks of a layout (explicit + random)."""
        return len(self.blocks) + (self.random.count if self.random else 0)

    def layout(self, seed: int | None = None) -> tuple[BlockPlacement, ...]:
        """Concrete blocks: the explicit ones (poses as written), then the random ones.

        Args:
            seed: seed of the random spawning; None -> ``self.seed``. The same seed gives the same layout.

        Raises:
            ScenarioError: the random count cannot be placed in the region (field ``random.count``).
        """
        seed = self.seed if seed is None else _check_seed(self.source, "seed", seed)
        placements = [_place_explicit(b) for b in self.blocks]
        ids = _assign_ids([(b.id, b.cls) for b in self.blocks])
        placements = [dataclasses.replace(p, id=i) for p, i in zip(placements, ids, strict=True)]
        if self.random is not None and self.random.count > 0:
            rng = np.random.default_rng(seed)
            placements += _spawn_random(self.random, placements, self.targets, rng, self.source, seed)
        return tuple(placements)

    def with_overrides(self, **kw: Any) -> Scenario:
        """A copy with some fields replaced (``planner=``, ``perception=``, ``seed=``, ``name=`` ...), validated."""
        allowed = {f.name for f in dataclasses.fields(self)} - {"source"}
        for key, value in kw.items():
            if key not in allowed:
                raise ScenarioError(self.source, key, value, f"unknown override; allowed: {', '.join(sorted(allowed))}")
        if "planner" in kw:
            kw["planner"] = _check_planner(self.source, "planner", kw["planner"])
        if "perception" in kw:
            _check_choice(self.source, "perception", kw["perception"], PERCEPTION_MODES)
        if "seed" in kw:
            kw["seed"] = _check_seed(self.source, "seed", kw["seed"])
        out = dataclasses.replace(self, **kw)
        if kw.keys() & {"blocks", "random", "targets"}:  # the layout may have changed: check it again
            if out.random is not None:
                _check_random_count(out.random, self.source)
            _check_explicit_layout(out)
            out.layout()
        return out


# ---------------------------------------------------------------------------------------------
# Public entry points
# ---------------------------------------------------------------------------------------------
def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file.

    Raises:
        ScenarioError: missing or unreadable file, invalid YAML, YAML that is not a mapping,
            or any schema problem (the message names the file, the field and the value).
    """
    p = Path(path)
    src = str(path)
    if not p.is_file():
        raise ScenarioError(src, "(file)", src, "file not found" if not p.exists() else "not a regular file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(src, "(file)", src, f"cannot read the file: {exc}") from exc
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(src, "(yaml)", where.rstrip(": ") or src, f"not valid YAML: {where}{problem}") from exc
    if not isinstance(data, dict):
        raise ScenarioError(src, "(top level)", data, f"a scenario must be a YAML mapping, got {_tname(data)}")
    data.setdefault("name", p.stem)
    return parse_scenario(data, source=src)


def parse_scenario(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a mapping (the parsed YAML).

    The layout for the scenario's own seed is expanded once, so impossible layouts fail here.

    Raises:
        ScenarioError: on any problem, naming ``source``, the field path and the value.
    """
    top = _Node(data, "", source)
    top.check_keys(
        required=(),
        optional=(
            "version",
            "name",
            "seed",
            "description",
            "blocks",
            "random",
            "targets",
            "camera",
            "robot",
            "tolerances",
            "planner",
            "perception",
        ),
    )
    version = top.int("version", VERSION)
    if version != VERSION:
        raise ScenarioError(source, "version", version, f"unsupported scenario version; this megapick reads {VERSION}")
    name = top.str("name", Path(source).stem if source != "<dict>" else "scenario")
    if not name.strip():
        raise ScenarioError(source, "name", name, "must not be empty")
    seed = _check_seed(source, "seed", top.get("seed", 0))
    description = top.str("description", "")
    planner = _check_planner(source, "planner", top.get("planner", DEFAULT_PLANNER))
    perception = top.choice("perception", "oracle", PERCEPTION_MODES)

    targets = _parse_targets(top.child("targets", {}))
    blocks = tuple(_parse_block(n) for n in top.items("blocks"))
    _check_unique_ids(blocks, source)
    random = _parse_random(top.child("random", None))
    camera = _parse_camera(top.child("camera", {}))
    robot = _parse_robot(top.child("robot", {}))
    tolerances = _parse_tolerances(top.child("tolerances", {}))

    if not blocks and (random is None or random.count == 0):
        raise ScenarioError(source, "blocks", [], "the scenario has no blocks: give `blocks` and/or `random.count` > 0")

    scenario = Scenario(
        name=name,
        seed=seed,
        source=source,
        description=description,
        blocks=blocks,
        random=random,
        targets=targets,
        camera=camera,
        robot=robot,
        tolerances=tolerances,
        planner=planner,
        perception=perception,
    )
    _check_explicit_layout(scenario)
    scenario.layout()  # impossible random layouts fail at load time, with the scenario's own seed
    return scenario


def list_scenarios(directory: str | Path = SCENARIOS_DIR) -> list[Path]:
    """The scenario files (``*.yaml``) of a folder, sorted by name."""
    d = Path(directory)
    return sorted(d.glob("*.yaml")) if d.is_dir() else []


def table_region(
    width: int = workcell.CAMERA_WIDTH,
    height: int = workcell.CAMERA_HEIGHT,
    hfov: float = workcell.CAMERA_HFOV,
    position: Sequence[float] = workcell.CAMERA_POSITION,
    rotation: np.ndarray | None = None,
) -> tuple[int, int, int, int]:
    """The crop ``(u0, v0, u1, v1)`` (``u1``, ``v1`` exclusive) of a full sensor image that sees the table.

    The table top's corners at z = 0.87 and 0.12 m above are projected with a centred pinhole
    (``fx = fy = (width / 2) / tan(hfov / 2)``, principal point ``((W - 1) / 2, (H - 1) / 2)``, as
    ``perception.camera.CameraModel.from_fov``), their bounding box gets a margin of 8 px and is
    clipped to the image.
    """
    R = workcell.camera_rotation() if rotation is None else np.asarray(rotation, dtype=float)
    t = np.asarray(position, dtype=float)
    fx = (width / 2.0) / math.tan(hfov / 2.0)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    z0 = workcell.TABLE_TOP_Z
    pts = np.array([(x, y, z) for x in TABLE_X for y in TABLE_Y for z in (z0, z0 + _TABLE_REGION_HEIGHT)], dtype=float)
    pc = (pts - t) @ R  # optical-frame coordinates, rows
    front = pc[:, 2] > 1e-6
    if not np.all(front):
        return (0, 0, int(width), int(height))  # the table is partly behind the camera: use everything
    u = fx * pc[:, 0] / pc[:, 2] + cx
    v = fx * pc[:, 1] / pc[:, 2] + cy
    m = _TABLE_REGION_MARGIN
    u0 = int(np.clip(math.floor(u.min() - m), 0, width - 1))
    v0 = int(np.clip(math.floor(v.min() - m), 0, height - 1))
    u1 = int(np.clip(math.ceil(u.max() + m) + 1, u0 + 1, width))
    v1 = int(np.clip(math.ceil(v.max() + m) + 1, v0 + 1, height))
    return (u0, v0, u1, v1)


# ---------------------------------------------------------------------------------------------
# YAML reading helpers
# ---------------------------------------------------------------------------------------------
class _StrictLoader(yaml.SafeLoader):
    """A SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in out:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _tname(v: object) -> str:
    if v is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean", int: "an integer",
            float: "a number"}.get(type(v), type(v).__name__)  # fmt: skip


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


class _Node:
    """A mapping of the YAML with its field path, for typed, validated reads."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.path, self.source = path, source
        if not isinstance(data, Mapping):
            raise ScenarioError(source, path or "(top level)", data, f"expected a mapping, got {_tname(data)}")
        self.data = data

    def err(self, key: str | int | None, value: object, problem: str) -> ScenarioError:
        return ScenarioError(self.source, self.path if key is None else _join(self.path, key), value, problem)

    def check_keys(self, required: Sequence[str], optional: Sequence[str]) -> None:
        allowed = (*required, *optional)
        for k in self.data:
            if not isinstance(k, str) or k not in allowed:
                raise self.err(str(k), k, f"unknown key; allowed here: {', '.join(allowed)}")
        for k in required:
            if k not in self.data:
                raise self.err(k, None, "missing required key")

    def get(self, key: str, default: Any = None) -> Any:
        return self.data.get(key, default)

    def has(self, key: str) -> bool:
        return key in self.data

    def child(self, key: str, default: Any) -> _Node | None:
        v = self.data.get(key, default)
        if v is None and default is None:
            return None
        return _Node(v, _join(self.path, key), self.source)

    def items(self, key: str) -> list[_Node]:
        v = self.data.get(key, [])
        if v is None:
            v = []
        if not isinstance(v, list):
            raise self.err(key, v, f"expected a list, got {_tname(v)}")
        p = _join(self.path, key)
        return [_Node(item, f"{p}[{i}]", self.source) for i, item in enumerate(v)]

    def str(self, key: str, default: str | None = None) -> str:
        v = self.data.get(key, default)
        if not isinstance(v, str):
            raise self.err(key, v, f"expected a string, got {_tname(v)}")
        return v

    def bool(self, key: str, default: bool) -> bool:
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise self.err(key, v, f"expected true or false, got {_tname(v)}")
        return v

    def int(self, key: str, default: int | None = None, lo: int | None = None, hi: int | None = None) -> int:
        v = self.data.get(key, default)
        if v is None:
            raise self.err(key, v, "missing required key")
        return _check_int(self.source, _join(self.path, key), v, lo, hi)

    def float(
        self,
        key: str,
        default: float | None = None,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
    ) -> float:
        v = self.data.get(key, default)
        if v is None:
            raise self.err(key, v, "missing required key")
        return _check_float(self.source, _join(self.path, key), v, lo, hi, lo_open)

    def choice(self, key: str, default: str, choices: Sequence[str]) -> str:
        v = self.data.get(key, default)
        return _check_choice(self.source, _join(self.path, key), v, choices)


def _check_int(source: str, path: str, v: object, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(source, path, v, f"expected an integer, got {_tname(v)}")
    if lo is not None and v < lo:
        raise ScenarioError(source, path, v, f"must be >= {lo}")
    if hi is not None and v > hi:
        raise ScenarioError(source, path, v, f"must be <= {hi}")
    return int(v)


def _check_float(
    source: str,
    path: str,
    v: object,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
) -> float:
    if not _is_number(v):
        raise ScenarioError(source, path, v, f"expected a number, got {_tname(v)}")
    f = float(v)  # type: ignore[arg-type]
    if not math.isfinite(f):
        raise ScenarioError(source, path, v, "must be a finite number")
    if lo is not None and (f <= lo if lo_open else f < lo):
        raise ScenarioError(source, path, v, f"must be {'>' if lo_open else '>='} {lo}")
    if hi is not None and f > hi:
        raise ScenarioError(source, path, v, f"must be <= {hi}")
    return f


def _check_choice(source: str, path: str, v: object, choices: Sequence[str]) -> str:
    if not isinstance(v, str) or v not in choices:
        raise ScenarioError(source, path, v, f"must be one of: {', '.join(choices)}")
    return v


def _check_seed(source: str, path: str, v: object) -> int:
    return _check_int(source, path, v, 0, 2**63 - 1)


def _check_planner(source: str, path: str, v: object) -> str:
    if not isinstance(v, str) or not _IDENT.match(v):
        raise ScenarioError(
            source, path, v, "a planner name is a non-empty identifier such as rrtconnect or seed-linear"
        )
    return v


def _check_class(source: str, path: str, v: object) -> str:
    if not isinstance(v, str) or v not in catalog.CATALOG:
        raise ScenarioError(source, path, v, f"unknown block class; known classes: {', '.join(catalog.CLASS_NAMES)}")
    return v


def _number_list(source: str, path: str, v: object, n: int | Sequence[int]) -> tuple[float, ...]:
    lengths = (n,) if isinstance(n, int) else tuple(n)
    if not isinstance(v, list) or len(v) not in lengths:
        want = " or ".join(str(k) for k in lengths)
        raise ScenarioError(source, path, v, f"expected a list of {want} numbers")
    return tuple(_check_float(source, f"{path}[{i}]", x) for i, x in enumerate(v))


def _range(source: str, path: str, v: object, lo: float | None = None, hi: float | None = None) -> tuple[float, float]:
    a, b = _number_list(source, path, v, 2)
    if not a < b:
        raise ScenarioError(source, path, v, "a range [lo, hi] needs lo < hi")
    if (lo is not None and a < lo) or (hi is not None and b > hi):
        raise ScenarioError(source, path, v, f"must lie within [{lo}, {hi}]")
    return (a, b)


def _parse_color(source: str, path: str, v: object) -> RGBA:
    if isinstance(v, str):
        s = v.strip().lower()
        if s in COLOR_NAMES:
            return COLOR_NAMES[s]
        if re.fullmatch(r"#[0-9a-f]{6}([0-9a-f]{2})?", s):
            vals = [int(s[i : i + 2], 16) / 255.0 for i in range(1, len(s), 2)]
            return (vals[0], vals[1], vals[2], vals[3] if len(vals) == 4 else 1.0)
        raise ScenarioError(
            source,
            path,
            v,
            f"unknown colour; use a name ({', '.join(COLOR_NAMES)}), '#rrggbb' or [r, g, b(, a)] in [0, 1]",
        )
    vals = _number_list(source, path, v, (3, 4))
    for i, c in enumerate(vals):
        if not 0.0 <= c <= 1.0:
            raise ScenarioError(source, f"{path}[{i}]", c, "colour components must be in [0, 1]")
    return (vals[0], vals[1], vals[2], vals[3] if len(vals) == 4 else 1.0)


# ---------------------------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------------------------
def _parse_block(n: _Node) -> BlockSpec:
    n.check_keys(required=("class", "pose"), optional=("id", "color"))
    cls = _check_class(n.source, _join(n.path, "class"), n.get("class"))
    bid = n.get("id")
    if bid is not None and (not isinstance(bid, str) or not bid.strip()):
        raise n.err("id", bid, "a block id is a non-empty string")
    color = None if n.get("color") is None else _parse_color(n.source, _join(n.path, "color"), n.get("color"))

    raw = n.get("pose")
    ppath = _join(n.path, "pose")
    if isinstance(raw, list):  # shorthand [x, y] or [x, y, yaw]
        vals = _number_list(n.source, ppath, raw, (2, 3))
        return BlockSpec(cls, vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0, "upright", None, bid, color)
    p = _Node(raw, ppath, n.source)
    p.check_keys(required=("x", "y"), optional=("yaw", "resting", "rpy"))
    x, y = p.float("x"), p.float("y")
    if p.has("rpy"):
        if p.has("yaw") or p.has("resting"):
            raise p.err("rpy", p.get("rpy"), "give either `rpy` or `resting`/`yaw`, not both")
        rpy = _number_list(n.source, _join(ppath, "rpy"), p.get("rpy"), 3)
        return BlockSpec(cls, x, y, rpy[2], None, (rpy[0], rpy[1], rpy[2]), bid, color)
    yaw = p.float("yaw", 0.0)
    resting = p.str("resting", "upright")
    names = _resting_names(catalog.CATALOG[cls])
    if resting not in names:
        raise p.err("resting", resting, f"not a stable resting pose of {cls}; its resting poses: {', '.join(names)}")
    return BlockSpec(cls, x, y, yaw, resting, None, bid, color)


def _check_unique_ids(blocks: Sequence[BlockSpec], source: str) -> None:
    seen: dict[str, int] = {}
    for i, b in enumerate(blocks):
        if b.id is None:
            continue
        if b.id in seen:
            raise ScenarioError(source, f"blocks[{i}].id", b.id, f"duplicate block id (also blocks[{seen[b.id]}])")
        seen[b.id] = i


def _parse_targets(n: _Node) -> dict[str, TargetSpec]:
    targets = {c: TargetSpec(float(x), float(y)) for c, (x, y) in workcell.DEFAULT_TARGETS.items()}
    given: list[str] = []
    for key, raw in n.data.items():
        path = _join(n.path, str(key))
        _check_class(n.source, path, key)
        if isinstance(raw, list):
            vals = _number_list(n.source, path, raw, (2, 3))
            t = TargetSpec(vals[0], vals[1], vals[2] if len(vals) == 3 else DEFAULT_TARGET_YAW)
        else:
            t_node = _Node(raw, path, n.source)
            t_node.check_keys(required=("x", "y"), optional=("yaw", "stack"))
            t = TargetSpec(
                t_node.float("x"),
                t_node.float("y"),
                t_node.float("yaw", DEFAULT_TARGET_YAW),
                t_node.bool("stack", True),
            )
        _check_target(t, key, path, n.source)
        targets[key] = t
        given.append(key)
    polys = {c: _target_footprint(c, t) for c, t in targets.items()}
    for c in given:  # a target given in the file must not overlap another class's target
        for other, q in polys.items():
            if other != c and polygons_overlap(polys[c], q, -_EPS_OVERLAP):
                t, o = targets[c], targets[other]
                raise ScenarioError(
                    n.source,
                    _join(n.path, c),
                    {"x": t.x, "y": t.y, "yaw": t.yaw},
                    f"a {c} at this target overlaps the target of {other} (x={o.x:g}, y={o.y:g}, yaw={o.yaw:g})",
                )
    return targets


def _target_footprint(cls: str, t: TargetSpec) -> np.ndarray:
    return _footprint(catalog.CATALOG[cls], np.array([t.x, t.y, workcell.TABLE_TOP_Z]), rot_z(t.yaw))


def _check_target(t: TargetSpec, cls: str, path: str, source: str) -> None:
    """A target lies wholly on the table top and off the ledge (an unreachable one is judged at run time)."""
    poly = _target_footprint(cls, t)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    value = {"x": t.x, "y": t.y, "yaw": t.yaw}
    where = f"x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f}"
    if lo[0] < TABLE_X[0] or hi[0] > TABLE_X[1] or hi[1] > TABLE_Y[1] or lo[1] < TABLE_Y[0]:
        raise ScenarioError(
            source, path, value, f"the target is off the table: a {cls} there spans {where}; the table is "
            f"x in [{TABLE_X[0]:g}, {TABLE_X[1]:g}], y in [{TABLE_Y[0]:g}, {TABLE_Y[1]:g}]",
        )  # fmt: skip
    if lo[1] < LEDGE_FRONT_Y:
        raise ScenarioError(
            source, path, value, f"the target is on the ledge: a {cls} there spans {where}; targets need y >= "
            f"{LEDGE_FRONT_Y} (the ledge covers y < {LEDGE_FRONT_Y})",
        )  # fmt: skip


def _parse_keep_out_rule(n: _Node, key: str, default: Any, parse: Any) -> Any:
    """One keep-out rule: ``true`` (the default rule), ``false`` (off) or a mapping for ``parse``."""
    v = n.get(key, True)
    if v is True:
        return default
    if v is False:
        return None
    if not isinstance(v, dict):
        raise n.err(key, v, f"expected true, false or a mapping, got {_tname(v)}")
    return parse(_Node(v, _join(n.path, key), n.source))


def _parse_random(n: _Node | None) -> RandomSpawn | None:
    if n is None:
        return None
    n.check_keys(
        required=("count",),
        optional=("classes", "distinct", "region", "min_spacing", "orientation", "yaw", "keep_out", "color"),
    )
    count = n.int("count", lo=0, hi=1000)
    raw_classes = n.get("classes", "all")
    if raw_classes == "all":
        classes = catalog.CLASS_NAMES
    elif isinstance(raw_classes, list) and raw_classes:
        classes = tuple(
            _check_class(n.source, f"{_join(n.path, 'classes')}[{i}]", c) for i, c in enumerate(raw_classes)
        )
        if len(set(classes)) != len(classes):
            raise n.err("classes", raw_classes, "a class is listed twice")
    else:
        raise n.err("classes", raw_classes, 'expected "all" or a non-empty list of class names')
    distinct = n.bool("distinct", False)

    region = workcell.SPAWN_REGION
    if n.has("region"):
        r = _Node(n.get("region"), _join(n.path, "region"), n.source)
        r.check_keys(required=("x", "y"), optional=())
        rx = _range(n.source, _join(r.path, "x"), r.get("x"), *TABLE_X)
        ry = _range(n.source, _join(r.path, "y"), r.get("y"), LEDGE_FRONT_Y, TABLE_Y[1])
        region = (rx, ry)
    min_spacing = n.float("min_spacing", DEFAULT_MIN_SPACING, lo=0.0, hi=0.5)
    orientation = n.choice("orientation", "upright", ORIENTATION_MODES)
    yaw = (-math.pi, math.pi)
    if n.has("yaw"):
        yaw = _range(n.source, _join(n.path, "yaw"), n.get("yaw"), -2 * math.pi, 2 * math.pi)
    color = None if n.get("color") is None else _parse_color(n.source, _join(n.path, "color"), n.get("color"))

    base = RandomSpawn.keep_out_base
    area = RandomSpawn.keep_out_area
    clearance: float | None = DEFAULT_TARGET_CLEARANCE
    if n.get("keep_out", True) is False:  # every rule off
        base = area = clearance = None
    elif n.get("keep_out", True) is not True:
        k = _Node(n.get("keep_out"), _join(n.path, "keep_out"), n.source)
        k.check_keys(required=(), optional=("base", "target_area", "targets"))

        def disc(d: _Node) -> KeepOutDisc:
            d.check_keys(required=(), optional=("center", "radius"))
            c = _number_list(d.source, _join(d.path, "center"), d.get("center", list(workcell.BASE_KEEP_OUT_CENTER)), 2)
            return KeepOutDisc(c[0], c[1], d.float("radius", workcell.BASE_KEEP_OUT_RADIUS, lo=0.0, hi=2.0))

        def box(b: _Node) -> KeepOutBox:
            b.check_keys(required=(), optional=("x", "y"))
            bx = _range(b.source, _join(b.path, "x"), b.get("x", list(workcell.TARGET_AREA[0])))
            by = _range(b.source, _join(b.path, "y"), b.get("y", list(workcell.TARGET_AREA[1])))
            return KeepOutBox(bx, by)

        def clear(c: _Node) -> float:
            c.check_keys(required=(), optional=("radius",))
            return c.float("radius", DEFAULT_TARGET_CLEARANCE, lo=0.0, hi=1.0)

        base = _parse_keep_out_rule(k, "base", base, disc)
        area = _parse_keep_out_rule(k, "target_area", area, box)
        clearance = _parse_keep_out_rule(k, "targets", DEFAULT_TARGET_CLEARANCE, clear)

    spawn = RandomSpawn(
        count=count,
        classes=classes,
        distinct=distinct,
        region=region,
        min_spacing=min_spacing,
        orientation=orientation,
        yaw=yaw,
        keep_out_base=base,
        keep_out_area=area,
        target_clearance=clearance,
        color=color,
    )
    _check_random_count(spawn, n.source)
    return spawn


def _check_random_count(spawn: RandomSpawn, source: str) -> None:
    """Refuse counts that distinct classes cannot give, or whose blocks cannot fit even if packed perfectly."""
    if spawn.distinct and spawn.count > len(spawn.classes):
        raise ScenarioError(
            source,
            "random.count",
            spawn.count,
            f"{spawn.count} blocks of distinct classes need at least {spawn.count} classes, got {len(spawn.classes)}",
        )
    (x0, x1), (y0, y1) = spawn.region
    area = (x1 - x0) * (y1 - y0)
    s = spawn.min_spacing
    smallest = min(
        (catalog.CATALOG[c].size[0] + s) * (catalog.CATALOG[c].size[1] + s) for c in spawn.classes
    )  # upright footprints are the smallest of a class's resting poses
    if spawn.count * smallest > area:
        raise ScenarioError(
            source,
            "random.count",
            spawn.count,
            f"{spawn.count} blocks cannot fit in the region x {x0}..{x1}, y {y0}..{y1} "
            f"({area:.3f} m^2; at least {smallest * 1e4:.1f} cm^2 per block with min_spacing {s} m)",
        )


def _parse_camera(n: _Node) -> CameraSpec:
    n.check_keys(
        required=(), optional=("width", "height", "hfov", "region", "depth_noise", "renderer", "position", "rotation")
    )
    width = n.int("width", workcell.CAMERA_WIDTH, lo=16, hi=8192)
    height = n.int("height", workcell.CAMERA_HEIGHT, lo=16, hi=8192)
    hfov = n.float("hfov", workcell.CAMERA_HFOV, lo=0.0, hi=3.1, lo_open=True)
    depth_noise = n.float("depth_noise", workcell.CAMERA_DEPTH_NOISE, lo=0.0, hi=0.1)
    renderer = n.choice("renderer", "auto", RENDERERS)
    position = np.asarray(
        _number_list(n.source, _join(n.path, "position"), n.get("position", list(workcell.CAMERA_POSITION)), 3)
    )
    rotation = workcell.camera_rotation()
    if n.has("rotation"):
        raw = n.get("rotation")
        rpath = _join(n.path, "rotation")
        if not isinstance(raw, list) or len(raw) != 3:
            raise ScenarioError(n.source, rpath, raw, "expected a 3x3 matrix (a list of 3 rows of 3 numbers)")
        rotation = np.array([_number_list(n.source, f"{rpath}[{i}]", row, 3) for i, row in enumerate(raw)])
        if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-3 or np.linalg.det(rotation) < 0:
            raise ScenarioError(n.source, rpath, raw, "not a rotation matrix (orthonormal, det +1, within 1e-3)")
        u, _, vt = np.linalg.svd(rotation)
        rotation = u @ vt
    raw_region = n.get("region", "table")
    rpath = _join(n.path, "region")
    region: tuple[int, int, int, int] | None
    if raw_region == "table":
        region = table_region(width, height, hfov, position, rotation)
    elif raw_region == "full":
        region = None
    elif isinstance(raw_region, list) and len(raw_region) == 4:
        u0, v0, u1, v1 = (_check_int(n.source, f"{rpath}[{i}]", c) for i, c in enumerate(raw_region))
        if not (0 <= u0 < u1 <= width and 0 <= v0 < v1 <= height):
            raise ScenarioError(
                n.source,
                rpath,
                raw_region,
                f"[u0, v0, u1, v1] must satisfy 0 <= u0 < u1 <= {width}, 0 <= v0 < v1 <= {height}",
            )
        region = (u0, v0, u1, v1)
    else:
        raise ScenarioError(
            n.source, rpath, raw_region, '"table", "full" or [u0, v0, u1, v1] (pixels of the full image)'
        )
    return CameraSpec(width, height, hfov, region, depth_noise, position, rotation, renderer)


def _parse_limit(n: _Node, key: str, default: float, hi: float) -> float | tuple[float, ...]:
    v = n.get(key, default)
    path = _join(n.path, key)
    if isinstance(v, list):
        if len(v) != N_JOINTS:
            raise ScenarioError(n.source, path, v, f"expected one number or a list of {N_JOINTS} (one per joint)")
        return tuple(_check_float(n.source, f"{path}[{i}]", x, 0.0, hi, lo_open=True) for i, x in enumerate(v))
    return _check_float(n.source, path, v, 0.0, hi, lo_open=True)


def _parse_robot(n: _Node) -> RobotLimits:
    n.check_keys(
        required=(), optional=("velocity", "acceleration", "jerk", "holding_acceleration_scale", "gripper_force")
    )
    return RobotLimits(
        velocity=_parse_limit(n, "velocity", 3.14, math.pi),  # the UR5's 3.14 rad/s is the ceiling
        acceleration=_parse_limit(n, "acceleration", 5.0, 100.0),
        jerk=_parse_limit(n, "jerk", 50.0, 10000.0),
        holding_acceleration_scale=n.float("holding_acceleration_scale", 1.0, lo=0.0, hi=1.0, lo_open=True),
        gripper_force=n.float("gripper_force", 20.0, lo=0.0, hi=200.0, lo_open=True),
    )


def _parse_tolerances(n: _Node) -> Tolerances:
    n.check_keys(required=(), optional=("position", "yaw"))
    return Tolerances(
        position=n.float("position", 0.005, lo=0.0, hi=0.1, lo_open=True),
        yaw=n.float("yaw", 0.0524, lo=0.0, hi=math.pi, lo_open=True),
    )


# ---------------------------------------------------------------------------------------------
# Geometry: poses, footprints, overlap
# ---------------------------------------------------------------------------------------------
def _frozen_array(v: Any) -> np.ndarray:
    a = np.array(v, dtype=float)
    a.setflags(write=False)
    return a


def _fields_equal(a: object, b: object) -> bool:
    if type(a) is not type(b):
        return NotImplemented  # type: ignore[return-value]
    for f in dataclasses.fields(a):  # type: ignore[arg-type]
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(np.asarray(x), np.asarray(y)):
                return False
        elif x != y:
            return False
    return True


def _resting_names(cls: catalog.BlockClass) -> tuple[str, ...]:
    return tuple(p.name for p in cls.resting_poses)


def _block_pose(cls: catalog.BlockClass, x: float, y: float, yaw: float, resting: str) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) and rotation (3, 3) world <- block resting on the table top, footprint centred on (x, y)."""
    p, R = catalog.block_pose(cls, x, y, yaw, resting)
    return np.asarray(p, dtype=float), np.asarray(R, dtype=float)


def _box_corners(cls: catalog.BlockClass) -> np.ndarray:
    sx, sy, sz = cls.size
    return np.array([(ax * sx / 2, ay * sy / 2, z) for ax in (-1, 1) for ay in (-1, 1) for z in (0.0, sz)])


def _footprint(cls: catalog.BlockClass, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    pts = (np.asarray(position)[None, :] + _box_corners(cls) @ np.asarray(rotation).T)[:, :2]
    return convex_hull(pts)


# ---------------------------------------------------------------------------------------------
# Layout
# ---------------------------------------------------------------------------------------------
def _class_color(cls: catalog.BlockClass) -> RGBA:
    r, g, b, a = (float(v) for v in cls.color)
    return (r, g, b, a)


def _place_explicit(b: BlockSpec) -> BlockPlacement:
    cls = catalog.CATALOG[b.cls]
    color = b.color if b.color is not None else _class_color(cls)
    if b.rpy is None:
        resting = b.resting or "upright"
        pos, R = _block_pose(cls, b.x, b.y, b.yaw, resting)
        return BlockPlacement(b.id or "", b.cls, pos, R, b.yaw, resting, color)
    R = rpy_matrix(*b.rpy)
    for name in _resting_names(cls):  # an rpy that is a resting pose + yaw is named as such
        M = R @ np.asarray(cls.resting_pose(name).rotation, dtype=float).T
        if M[2, 2] > 1.0 - 1e-6:
            yaw = math.atan2(M[1, 0], M[0, 0])
            pos, Rr = _block_pose(cls, b.x, b.y, yaw, name)
            return BlockPlacement(b.id or "", b.cls, pos, Rr, yaw, name, color)
    z = workcell.TABLE_TOP_Z - float((_box_corners(cls) @ R.T)[:, 2].min())  # lowest corner on the table
    yaw = math.atan2(R[1, 0], R[0, 0])
    return BlockPlacement(b.id or "", b.cls, np.array([b.x, b.y, z]), R, yaw, "custom", color)


def _assign_ids(wanted: Sequence[tuple[str | None, str]], taken: set[str] | None = None) -> list[str]:
    """Ids for (id or None, class) pairs: given ids kept, the others "<class>#<k>" with k = 1, 2, ... per class."""
    used = set(taken or ()) | {i for i, _ in wanted if i is not None}
    counters: dict[str, int] = {}
    out = []
    for bid, cls in wanted:
        if bid is not None:
            out.append(bid)
            continue
        k = counters.get(cls, 0)
        while True:
            k += 1
            cand = f"{cls}#{k}"
            if cand not in used:
                break
        counters[cls] = k
        used.add(cand)
        out.append(cand)
    return out


def _check_explicit_layout(s: Scenario) -> None:
    """Explicit blocks: on the table top, off the ledge, not overlapping each other."""
    placements = [_place_explicit(b) for b in s.blocks]
    polys = []
    for i, (b, p) in enumerate(zip(s.blocks, placements, strict=True)):
        path = f"blocks[{i}].pose"
        value = {"x": b.x, "y": b.y, "yaw": b.yaw} if b.rpy is None else {"x": b.x, "y": b.y, "rpy": list(b.rpy)}
        poly = p.footprint()
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        where = f"x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f}"
        if lo[0] < TABLE_X[0] or hi[0] > TABLE_X[1] or hi[1] > TABLE_Y[1] or lo[1] < TABLE_Y[0]:
            raise ScenarioError(
                s.source, path, value, f"the {b.cls} is off the table: its footprint spans {where}; the table is "
                f"x in [{TABLE_X[0]:g}, {TABLE_X[1]:g}], y in [{TABLE_Y[0]:g}, {TABLE_Y[1]:g}]",
            )  # fmt: skip
        if lo[1] < LEDGE_FRONT_Y:
            raise ScenarioError(
                s.source, path, value, f"the {b.cls} is on the ledge: its footprint spans {where}; blocks need y >= "
                f"{LEDGE_FRONT_Y} (the ledge covers y < {LEDGE_FRONT_Y})",
            )  # fmt: skip
        for j, q in enumerate(polys):
            if polygons_overlap(poly, q, -_EPS_OVERLAP):
                o = s.blocks[j]
                raise ScenarioError(
                    s.source, path, value, f"the {b.cls} overlaps blocks[{j}] ({o.cls} at x={o.x:g}, y={o.y:g})"
                )
        polys.append(poly)
        centre = np.array([workcell.BASE_KEEP_OUT_CENTER])
        if points_polygon_distance(centre, poly)[0] < workcell.BASE_KEEP_OUT_RADIUS:
            log.info("%s: %s lies in the disc below the robot base (allowed for explicit blocks)", s.source, path)


def _spawn_random(
    spawn: RandomSpawn,
    fixed: Sequence[BlockPlacement],
    targets: Mapping[str, TargetSpec],
    rng: np.random.Generator,
    source: str,
    seed: int,
) -> list[BlockPlacement]:
    """Rejection sampling of ``spawn.count`` blocks around the ``fixed`` ones.

    Per block, each try draws a resting pose and a yaw, then ``_POSITIONS_PER_TRY`` positions at
    once (with the whole footprint inside the region); the first that keeps every rule is taken.
    When a block finds no place, the whole draw starts again (``_RESTARTS`` times).
    """
    (x0, x1), (y0, y1) = spawn.region
    area_poly = box_polygon(spawn.keep_out_area.x, spawn.keep_out_area.y) if spawn.keep_out_area else None
    target_pts = np.array([(t.x, t.y) for t in targets.values()]) if spawn.target_clearance is not None else None
    disc = spawn.keep_out_base
    # Footprint at the origin and yaw 0 per (class, resting pose): other yaws rotate it about the origin,
    # because catalog.block_pose centres the footprint on (x, y).
    base: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def at_origin(c: str, resting: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if (c, resting) not in base:
            pos0, R0 = _block_pose(catalog.CATALOG[c], 0.0, 0.0, 0.0, resting)
            base[(c, resting)] = (pos0, R0, _footprint(catalog.CATALOG[c], pos0, R0))
        return base[(c, resting)]

    area_fp = FootprintPolygon.of(area_poly) if area_poly is not None else None
    fixed_fps = [FootprintPolygon.of(p.footprint()) for p in fixed]
    for _restart in range(_RESTARTS):
        classes = [str(c) for c in rng.choice(spawn.classes, size=spawn.count, replace=not spawn.distinct)]
        placed = list(fixed_fps)
        out: list[tuple[str, np.ndarray, np.ndarray, float, str]] = []
        for c in classes:
            poses = _resting_names(catalog.CATALOG[c]) if spawn.orientation == "any" else ("upright",)
            found = None
            for _try in range(_TRIES_PER_BLOCK):
                resting = poses[int(rng.integers(len(poses)))]
                yaw = float(rng.uniform(*spawn.yaw))
                pos0, R0, poly0 = at_origin(c, resting)
                Rz = rot_z(yaw)
                poly = poly0 @ Rz[:2, :2].T
                lo, hi = poly.min(axis=0), poly.max(axis=0)
                ax, bx, ay, by = x0 - lo[0], x1 - hi[0], y0 - lo[1], y1 - hi[1]
                if ax > bx or ay > by:
                    continue  # this footprint does not fit the region at this yaw
                shifts = np.stack(
                    [rng.uniform(ax, bx, _POSITIONS_PER_TRY), rng.uniform(ay, by, _POSITIONS_PER_TRY)], axis=1
                )
                fp = FootprintPolygon.of(poly)
                ok = np.ones(len(shifts), dtype=bool)
                if disc is not None:
                    ok &= points_polygon_distance(np.array([disc.x, disc.y]) - shifts, poly, fp.normals) >= disc.radius
                if area_fp is not None:
                    ok &= ~fp.overlaps_translated(shifts, area_fp, 0.0)
                if target_pts is not None and ok.any():
                    rel = (target_pts[:, None, :] - shifts[None, :, :]).reshape(-1, 2)
                    dist = points_polygon_distance(rel, poly, fp.normals).reshape(len(target_pts), -1)
                    ok &= np.all(dist >= spawn.target_clearance, axis=0)
                if ok.any() and placed:
                    centres = np.array([q.center for q in placed])
                    reach = np.array([q.radius for q in placed]) + fp.radius + spawn.min_spacing
                    cen = shifts + fp.center  # (m, 2) candidate centres
                    near = np.linalg.norm(cen[:, None, :] - centres[None, :, :], axis=2) < reach[None, :]  # (m, n)
                    for j in np.flatnonzero(near.any(axis=0)):
                        if not ok.any():
                            break
                        ok &= ~(near[:, j] & fp.overlaps_translated(shifts, placed[j], spawn.min_spacing))
                if ok.any():
                    dx, dy = shifts[int(np.argmax(ok))]
                    placed.append(FootprintPolygon.of(poly + (dx, dy)))
                    pos = Rz @ pos0 + (dx, dy, 0.0)
                    found = (c, pos, Rz @ R0, yaw, resting)
                    break
            if found is None:
                break
            out.append(found)
        else:
            ids = _assign_ids([(None, c) for c, *_ in out], taken={p.id for p in fixed})
            return [
                BlockPlacement(bid, c, pos, R, yaw, resting, spawn.color or _class_color(catalog.CATALOG[c]))
                for bid, (c, pos, R, yaw, resting) in zip(ids, out, strict=True)
            ]
    raise ScenarioError(
        source,
        "random.count",
        spawn.count,
        f"could not place {spawn.count} blocks in the region x {x0}..{x1}, y {y0}..{y1} with min_spacing "
        f"{spawn.min_spacing} m and the keep-out rules (seed {seed}, {_RESTARTS} restarts x {_TRIES_PER_BLOCK} "
        f"tries x {_POSITIONS_PER_TRY} positions per block); lower the count or the spacing, or widen the region",
    )
