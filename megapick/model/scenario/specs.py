"""The typed values of a scenario's sections, and the concrete block placements of a layout.

Every value is a frozen dataclass in metres and radians (world frame); array fields are read-only
copies compared by value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from megapick.errors import ScenarioError
from megapick.model import catalog, workcell
from megapick.model.scenario.array_fields import fields_equal, frozen_array
from megapick.model.scenario.block_footprint import bounding_box_footprint
from megapick.model.scenario.camera_crop import table_region
from megapick.model.scenario.colors import RGBA

N_JOINTS = 6

# Yaw of the class targets unless a scenario says otherwise: the block's long side (Y) along the table's
# long side (x). At yaw 0 the Y2 blocks at the default targets on y = 0.774 would hang 5.5 mm over the
# table's edge and two pairs of default targets would overlap; at pi/2 every default target lies on the
# table and the closest two are 27 mm apart.
DEFAULT_TARGET_YAW = math.pi / 2
DEFAULT_MIN_SPACING = 0.04  # m, free gap between random blocks: room, with margin, for an open finger (~16 mm)
DEFAULT_TARGET_CLEARANCE = 0.05  # m, random blocks keep this far from every class target point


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
    position: np.ndarray = field(default_factory=lambda: frozen_array(workcell.CAMERA_POSITION))
    rotation: np.ndarray = field(default_factory=lambda: frozen_array(workcell.camera_rotation()))
    renderer: str = "auto"

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", frozen_array(self.position))
        object.__setattr__(self, "rotation", frozen_array(self.rotation))
        if self.region == "full":
            object.__setattr__(self, "region", None)
        elif isinstance(self.region, list):
            object.__setattr__(self, "region", tuple(self.region))

    def __eq__(self, other: object) -> bool:
        return fields_equal(self, other)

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
        required: classes spawned once each before the ``count`` drawn ones (the bricks a construction needs).
    """

    count: int
    classes: tuple[str, ...] = catalog.CLASS_NAMES
    distinct: bool = False
    region: tuple[tuple[float, float], tuple[float, float]] = workcell.SPAWN_REGION
    min_spacing: float = DEFAULT_MIN_SPACING
    orientation: str = "upright"
    yaw: tuple[float, float] = (-math.pi, math.pi)
    keep_out_base: KeepOutDisc | None = KeepOutDisc(
        x=workcell.BASE_KEEP_OUT_CENTER[0], y=workcell.BASE_KEEP_OUT_CENTER[1], radius=workcell.BASE_KEEP_OUT_RADIUS
    )
    keep_out_area: KeepOutBox | None = KeepOutBox(x=workcell.TARGET_AREA[0], y=workcell.TARGET_AREA[1])
    target_clearance: float | None = DEFAULT_TARGET_CLEARANCE
    color: RGBA | None = None
    required: tuple[str, ...] = ()

    @property
    def total(self) -> int:
        """Blocks spawned: the required ones and the drawn ones."""
        return len(self.required) + self.count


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
        object.__setattr__(self, "position", frozen_array(self.position))
        object.__setattr__(self, "rotation", frozen_array(self.rotation))

    def __eq__(self, other: object) -> bool:
        return fields_equal(self, other)

    __hash__ = None  # type: ignore[assignment]

    @property
    def pose(self) -> np.ndarray:
        """(4, 4) world <- block."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, self.position
        return T

    def footprint(self) -> np.ndarray:
        """(k, 2) convex polygon (counter-clockwise) of the block's bounding box seen from above (m)."""
        return bounding_box_footprint(catalog.CATALOG[self.cls], self.position, self.rotation)
