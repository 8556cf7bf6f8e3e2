"""The 11 Megablock classes and their geometry (../shared/reference/workcell.md).

Block frame: origin at the centre of the bottom face, X along the short side, Y along
the long side, Z up. Studs sit on a 32 mm grid; outer sizes are 32n - 1 mm.

Every shape is an extrusion along X of a convex side profile in the (y, z) plane (the
top of a CHAMFER, TWINFILLET or FILLET block is part of that profile), hollowed from
below by a shell ``SHELL`` thick, with hollow studs on top. From that one description
this module derives the collision pieces (convex, for pybullet compounds; they add the cross
walls that divide the underside of a plain brick into one cell per stud, and model the studs
as solid cylinders, see ``docs/physics.md``), the stable
resting poses and the grasp widths; :mod:`megapick.model.block_mesh` builds the visual mesh and
:mod:`megapick.sim.block_bodies` the pybullet body.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass

import numpy as np

from megapick.errors import MegapickError
from megapick.model.geometry import clip_polygon_x, hull_margin, rot_x, rot_y, rot_z, solid_mass_properties
from megapick.model.workcell import TABLE_TOP_Z

logger = logging.getLogger(__name__)

PITCH = 0.032
BODY_Z1 = 0.0185
BODY_Z2 = 0.0375
STUD_HEIGHT = 0.0195
STUD_OUTER_D = 0.0265
STUD_INNER_D = 0.0241
SHELL = 0.0012
MASS = 0.1
STACK_PITCH_Z2 = 0.0379
STACK_INTERFERENCE = STACK_PITCH_Z2 - BODY_Z2  # m: studs sink into the hollow underside except for this gap

CHAMFER_LOW_Z = 0.019  # z of the chamfer slope at the -Y end (m)
TWINFILLET_RADIUS = 0.018  # quarter-rounds at both Y ends, from z 0.0195 to 0.0375 (m)
FILLET_LONG_RADIUS = (
    0.116  # X1-Y3 fillet: convex arc from (y=-Y/2, z=FILLET_LONG_LOW_Z) to (y=FILLET_LONG_END_Y, z=top)
)
FILLET_LONG_LOW_Z = 0.0185
FILLET_LONG_END_Y = 0.006
FILLET_EDGE_RADIUS = 0.0185  # X2-Y2 fillet: quarter-round along the -Y edge (m)

#: A resting pose is called stable when the centre of mass projects at least this far inside the support polygon (m).
STABILITY_MARGIN = 0.003
RESTING_NAMES = ("upright", "upside_down", "side_x_pos", "side_x_neg", "side_y_pos", "side_y_neg")

_DEFAULT_COLORS: dict[str, tuple[float, float, float, float]] = {
    "X1-Y1-Z2": (0.90, 0.10, 0.10, 1.0),  # red
    "X1-Y2-Z1": (1.00, 0.55, 0.00, 1.0),  # orange
    "X1-Y2-Z2": (0.98, 0.85, 0.05, 1.0),  # yellow
    "X1-Y2-Z2-CHAMFER": (0.45, 0.80, 0.10, 1.0),  # lime
    "X1-Y2-Z2-TWINFILLET": (0.05, 0.55, 0.20, 1.0),  # green
    "X1-Y3-Z2": (0.00, 0.75, 0.80, 1.0),  # cyan
    "X1-Y3-Z2-FILLET": (0.10, 0.35, 0.95, 1.0),  # blue
    "X1-Y4-Z1": (0.45, 0.15, 0.80, 1.0),  # purple
    "X1-Y4-Z2": (0.95, 0.30, 0.75, 1.0),  # pink
    "X2-Y2-Z2": (0.55, 0.30, 0.10, 1.0),  # brown
    "X2-Y2-Z2-FILLET": (0.45, 0.75, 1.00, 1.0),  # sky blue
}


@dataclass(frozen=True, eq=False)
class ConvexPiece:
    """One convex piece of a block's collision geometry.

    Attributes:
        kind: ``"box"``, ``"cylinder"`` or ``"hull"``.
        pose: (4, 4) block <- piece transform.
        size: box: full sizes (x, y, z) m; cylinder: (radius, length) m along the piece z; hull: ().
        vertices: hull only: (k, 3) vertices in the piece frame (m); None otherwise.
    """

    kind: str
    pose: np.ndarray
    size: tuple[float, ...]
    vertices: np.ndarray | None = None

    def points(self) -> np.ndarray:
        """Points whose convex hull is this piece, in the block frame: (k, 3) m (a cylinder as a 32-gon prism)."""
        if self.kind == "box":
            h = np.asarray(self.size) / 2
            local = np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        elif self.kind == "cylinder":
            r, length = self.size
            a = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
            ring = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
            local = np.vstack([np.column_stack([ring, np.full(32, z)]) for z in (-length / 2, length / 2)])
        else:
            local = np.asarray(self.vertices)
        return local @ self.pose[:3, :3].T + self.pose[:3, 3]


@dataclass(frozen=True, eq=False)
class RestingPose:
    """A stable pose of a block on a flat surface.

    Attributes:
        name: one of ``RESTING_NAMES``.
        rotation: (3, 3) surface <- block rotation (before the yaw about the world z).
        height: z of the block-frame origin above the supporting surface (m).
        footprint: x, y extents (m) of the rotated bounding box, before yaw.
        center_offset: x, y (m) of the footprint centre relative to the block origin, before yaw.
        margin: how far (m) the centre of mass projects inside the support polygon.
    """

    name: str
    rotation: np.ndarray
    height: float
    footprint: tuple[float, float]
    center_offset: tuple[float, float] = (0.0, 0.0)
    margin: float = 0.0


@dataclass(frozen=True)
class GraspAxis:
    """A top-down grasp of an upright block: the fingers close along the block's ``axis``.

    Attributes:
        axis: ``"x"`` or ``"y"`` (block frame).
        width: the block's width between the finger pads (m).
        yaw: rotation (rad) about the block z from the block x axis to the closing direction.
    """

    axis: str
    width: float
    yaw: float


@dataclass(frozen=True)
class BlockClass:
    """One Megablock class.

    Attributes:
        name: class name, e.g. ``"X1-Y2-Z2"``.
        nx, ny: studs along X and Y (the grid size).
        body_height: height of the body without studs (m).
        shape: ``"plain"``, ``"chamfer"``, ``"twinfillet"`` or ``"fillet"``.
        studs: stud centres (x, y) in the block frame (m).
    """

    name: str
    nx: int
    ny: int
    body_height: float
    shape: str
    studs: tuple[tuple[float, float], ...]

    @property
    def size(self) -> tuple[float, float, float]:
        """Bounding box X, Y, Z (m), studs included."""
        return (PITCH * self.nx - 0.001, PITCH * self.ny - 0.001, self.body_height + STUD_HEIGHT)

    @property
    def mass(self) -> float:
        return MASS

    @property
    def color(self) -> tuple[float, float, float, float]:
        """Default RGBA colour (components 0..1)."""
        return _DEFAULT_COLORS[self.name]

    def top_profile(self, segments: int = 16) -> np.ndarray:
        """The top surface as a polyline z(y) from y = -Y/2 to y = +Y/2.

        Args:
            segments: line segments per curved stretch (fillets).

        Returns:
            (k, 2) array of (y, z) in m, y strictly increasing.
        """
        return _top_profile(self, segments)

    def side_profile(self, segments: int = 16) -> np.ndarray:
        """The convex outer side profile in the (y, z) plane, counter-clockwise: (k, 2) m."""
        top = self.top_profile(segments)
        y0, y1 = top[0, 0], top[-1, 0]
        return np.vstack([[[y0, 0.0], [y1, 0.0]], top[::-1]])

    @property
    def collision_pieces(self) -> tuple[ConvexPiece, ...]:
        """Convex pieces of the hollow block, in the block frame, in this order: side walls (+X, -X), end
        walls (-Y, +Y), top slices, studs, then the cross walls (:attr:`cross_walls`, last, so that the
        index of every other piece is the same with or without them)."""
        return _collision_pieces(self)

    @property
    def cross_walls(self) -> tuple[ConvexPiece, ...]:
        """The cross walls of the underside: boxes ``SHELL`` thick on the cell boundaries of the stud grid.

        Plain classes with more than one stud only (``()`` for X1-Y1 and the shaped classes): one wall
        between neighbouring stud rows along Y, and for X2 classes one wall between the two columns along
        X, each spanning the cavity from z = 0 to the underside of the top (``body_height - SHELL``). They
        divide the underside into one cell per stud, as on the real bricks (workcell.md), so a brick
        seated over a single stud cannot slide along its long axis inside its cavity. A stud of the brick
        below (radius 13.25 mm) clears a cross wall by ``PITCH / 2 - SHELL / 2 - STUD_OUTER_D / 2``
        (2.15 mm); the walls around the cavity leave it 1.05 mm a side.
        """
        return _cross_walls(self)

    @property
    def center_of_mass(self) -> np.ndarray:
        """(3,) centre of mass in the block frame (m), uniform density of the solid."""
        return _mass_properties(self)[0].copy()

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia tensor about the centre of mass, block axes, for ``MASS`` (kg m^2)."""
        return _mass_properties(self)[1].copy()

    @property
    def resting_poses(self) -> tuple[RestingPose, ...]:
        """The stable resting poses on a flat surface (``upright`` first)."""
        return tuple(p for p in _all_resting_poses(self) if p.margin >= STABILITY_MARGIN)

    def resting_pose(self, name: str) -> RestingPose:
        """The stable resting pose called ``name``.

        Raises:
            MegapickError: the pose is unknown or not stable for this class (names both).
        """
        for p in self.resting_poses:
            if p.name == name:
                return p
        known = ", ".join(p.name for p in self.resting_poses)
        raise MegapickError(f"block class {self.name!r} has no stable resting pose {name!r} (it has: {known})")

    @property
    def grasps(self) -> tuple[GraspAxis, ...]:
        """Top-down grasps of an upright block: across X always; across Y too for X2 blocks and the square X1-Y1."""
        sx, sy, _ = self.size
        out = [GraspAxis("x", sx, 0.0)]
        if self.nx == 2 or self.ny == 1:
            out.append(GraspAxis("y", sy, math.pi / 2))
        return tuple(out)

    @property
    def grasp_widths(self) -> tuple[float, ...]:
        """Block widths (m) between the finger pads for the top-down :attr:`grasps` (open wider to approach)."""
        return tuple(g.width for g in self.grasps)


def _grid(nx: int, ny: int) -> tuple[tuple[float, float], ...]:
    return tuple(((i - (nx - 1) / 2) * PITCH, (j - (ny - 1) / 2) * PITCH) for i in range(nx) for j in range(ny))


def _catalog() -> dict[str, BlockClass]:
    c = [
        BlockClass("X1-Y1-Z2", 1, 1, BODY_Z2, "plain", _grid(1, 1)),
        BlockClass("X1-Y2-Z1", 1, 2, BODY_Z1, "plain", _grid(1, 2)),
        BlockClass("X1-Y2-Z2", 1, 2, BODY_Z2, "plain", _grid(1, 2)),
        BlockClass("X1-Y2-Z2-CHAMFER", 1, 2, BODY_Z2, "chamfer", ((0.0, PITCH / 2),)),
        BlockClass("X1-Y2-Z2-TWINFILLET", 1, 2, BODY_Z2, "twinfillet", ((0.0, 0.0),)),
        BlockClass("X1-Y3-Z2", 1, 3, BODY_Z2, "plain", _grid(1, 3)),
        BlockClass("X1-Y3-Z2-FILLET", 1, 3, BODY_Z2, "fillet", ((0.0, PITCH),)),
        BlockClass("X1-Y4-Z1", 1, 4, BODY_Z1, "plain", _grid(1, 4)),
        BlockClass("X1-Y4-Z2", 1, 4, BODY_Z2, "plain", _grid(1, 4)),
        BlockClass("X2-Y2-Z2", 2, 2, BODY_Z2, "plain", _grid(2, 2)),
        BlockClass("X2-Y2-Z2-FILLET", 2, 2, BODY_Z2, "fillet", ((-PITCH / 2, PITCH / 2), (PITCH / 2, PITCH / 2))),
    ]
    return {b.name: b for b in c}


CATALOG: dict[str, BlockClass] = _catalog()
CLASS_NAMES: tuple[str, ...] = tuple(CATALOG)


def get_class(name: str) -> BlockClass:
    """The block class called ``name``.

    Raises:
        MegapickError: unknown name (the message lists the known classes).
    """
    try:
        return CATALOG[name]
    except (KeyError, TypeError):
        raise MegapickError(f"unknown block class {name!r}; known classes: {', '.join(CLASS_NAMES)}") from None


# --------------------------------------------------------------------------- profiles


def _arc(cy: float, cz: float, r: float, a0: float, a1: float, n: int) -> np.ndarray:
    a = np.linspace(a0, a1, n + 1)
    return np.column_stack([cy + r * np.cos(a), cz + r * np.sin(a)])


@functools.cache
def _top_profile_cached(cls: BlockClass, segments: int) -> np.ndarray:
    _, Y, _ = cls.size
    H = cls.body_height
    y0, y1 = -Y / 2, Y / 2
    n = max(1, int(segments))
    if cls.shape == "plain":
        pts = np.array([[y0, H], [y1, H]])
    elif cls.shape == "chamfer":
        pts = np.array([[y0, CHAMFER_LOW_Z], [0.0, H], [y1, H]])
    elif cls.shape == "twinfillet":
        r = TWINFILLET_RADIUS
        left = _arc(y0 + r, H - r, r, math.pi, math.pi / 2, n)
        right = _arc(y1 - r, H - r, r, math.pi / 2, 0.0, n)
        pts = np.vstack([left, right])
    elif cls.shape == "fillet" and cls.nx == 1:
        # Convex arc of radius R through A (-Y end, low) and B (near the middle, at the top): centre below the chord.
        a = np.array([y0, FILLET_LONG_LOW_Z])
        b = np.array([FILLET_LONG_END_Y, H])
        R = FILLET_LONG_RADIUS
        mid, d = (a + b) / 2, b - a
        c_len = float(np.linalg.norm(d))
        normal = np.array([d[1], -d[0]]) / c_len  # points down-right of A->B: below the chord
        centre = mid + normal * math.sqrt(R * R - (c_len / 2) ** 2)
        a0 = math.atan2(a[1] - centre[1], a[0] - centre[0])
        a1 = math.atan2(b[1] - centre[1], b[0] - centre[0])
        arc = _arc(centre[0], centre[1], R, a0, a1, n)
        arc[0], arc[-1] = a, b
        pts = np.vstack([arc, [[y1, H]]])
    elif cls.shape == "fillet":
        r = FILLET_EDGE_RADIUS
        pts = np.vstack([_arc(y0 + r, H - r, r, math.pi, math.pi / 2, n), [[y1, H]]])
    else:
        raise MegapickError(f"block class {cls.name!r}: unknown shape {cls.shape!r}")
    pts.setflags(write=False)
    return pts


def _top_profile(cls: BlockClass, segments: int) -> np.ndarray:
    return _top_profile_cached(cls, int(segments))


def _prism_piece(poly_yz: np.ndarray, x0: float, x1: float) -> ConvexPiece:
    """A (y, z) polygon extruded over x in [x0, x1]: a box if the polygon is an axis-aligned rectangle, else a hull."""
    poly = np.asarray(poly_yz, dtype=float)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    on_edge = np.all(np.isclose(poly, lo, atol=1e-9) | np.isclose(poly, hi, atol=1e-9), axis=1)
    pose = np.eye(4)
    if np.all(on_edge):
        pose[:3, 3] = [(x0 + x1) / 2, (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2]
        return ConvexPiece("box", pose, (x1 - x0, float(hi[0] - lo[0]), float(hi[1] - lo[1])), None)
    c = np.array([(x0 + x1) / 2, *(poly.mean(axis=0))])
    pose[:3, 3] = c
    verts = np.vstack([np.column_stack([np.full(len(poly), x), poly]) for x in (x0, x1)]) - c
    verts.setflags(write=False)
    return ConvexPiece("hull", pose, (), verts)


@functools.cache
def _collision_pieces(cls: BlockClass) -> tuple[ConvexPiece, ...]:
    X, Y, _ = cls.size
    s = SHELL
    profile = cls.side_profile(segments=4)
    top = cls.top_profile(segments=4)
    pieces: list[ConvexPiece] = []
    # side walls (+-X): the full profile, SHELL thick
    pieces.append(_prism_piece(profile, X / 2 - s, X / 2))
    pieces.append(_prism_piece(profile, -X / 2, -X / 2 + s))
    xi0, xi1 = -X / 2 + s, X / 2 - s
    # end walls (+-Y): the profile clipped to the last SHELL of y
    pieces.append(_prism_piece(clip_polygon_x(profile, -Y / 2, -Y / 2 + s), xi0, xi1))
    pieces.append(_prism_piece(clip_polygon_x(profile, Y / 2 - s, Y / 2), xi0, xi1))
    # top: one slice per top-profile segment inside the end walls, SHELL thick normal to the surface
    ys = np.concatenate([[-Y / 2 + s], top[(top[:, 0] > -Y / 2 + s) & (top[:, 0] < Y / 2 - s), 0], [Y / 2 - s]])
    for ya, yb in zip(ys[:-1], ys[1:], strict=True):
        za, zb = np.interp([ya, yb], top[:, 0], top[:, 1])
        slope = math.atan2(zb - za, yb - ya)
        t = s / math.cos(slope)
        poly = np.array([[ya, za - t], [yb, zb - t], [yb, zb], [ya, za]])
        pieces.append(_prism_piece(poly, xi0, xi1))
    # studs: solid cylinders (the hollow of a stud never takes a load)
    for sx, sy in cls.studs:
        pose = np.eye(4)
        pose[:3, 3] = [sx, sy, cls.body_height + STUD_HEIGHT / 2]
        pieces.append(ConvexPiece("cylinder", pose, (STUD_OUTER_D / 2, STUD_HEIGHT), None))
    # cross walls last: hull_files names a hull's OBJ by its piece index, so the other pieces keep theirs
    pieces.extend(_cross_walls(cls))
    for p in pieces:
        p.pose.setflags(write=False)
    return tuple(pieces)


@functools.cache
def _cross_walls(cls: BlockClass) -> tuple[ConvexPiece, ...]:
    """The cross walls of a plain class with more than one stud (see :attr:`BlockClass.cross_walls`)."""
    if cls.shape != "plain" or cls.nx * cls.ny < 2:
        return ()
    X, Y, _ = cls.size
    s = SHELL
    height = cls.body_height - s  # from the bottom face to the underside of the top
    walls: list[ConvexPiece] = []
    for j in range(1, cls.ny):  # between stud rows j - 1 and j, normal to Y, between the side walls
        pose = np.eye(4)
        pose[:3, 3] = [0.0, (j - cls.ny / 2) * PITCH, height / 2]
        walls.append(ConvexPiece("box", pose, (X - 2 * s, s, height), None))
    for i in range(1, cls.nx):  # between stud columns i - 1 and i, normal to X, between the end walls
        pose = np.eye(4)
        pose[:3, 3] = [(i - cls.nx / 2) * PITCH, 0.0, height / 2]
        walls.append(ConvexPiece("box", pose, (s, Y - 2 * s, height), None))
    for w in walls:
        w.pose.setflags(write=False)
    return tuple(walls)


def bounding_box(cls: BlockClass, pieces: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box in the block frame.

    Args:
        cls: the block class.
        pieces: False: from the nominal sizes; True: measured on the collision pieces.

    Returns:
        (lower (3,), upper (3,)) in m.
    """
    if pieces:
        pts = np.vstack([p.points() for p in cls.collision_pieces])
        return pts.min(axis=0), pts.max(axis=0)
    X, Y, Z = cls.size
    return np.array([-X / 2, -Y / 2, 0.0]), np.array([X / 2, Y / 2, Z])


# --------------------------------------------------------------------------- mass and resting poses


@functools.cache
def _mass_properties(cls: BlockClass) -> tuple[np.ndarray, np.ndarray]:
    from megapick.model.block_mesh import mesh_arrays  # lazy: block_mesh imports this module

    _, com, inertia = solid_mass_properties(*mesh_arrays(cls), MASS)
    com.setflags(write=False)
    inertia.setflags(write=False)
    return com, inertia


_CANDIDATE_ROTATIONS = {
    "upright": np.eye(3),
    "upside_down": rot_x(math.pi),
    "side_x_pos": rot_y(math.pi / 2),  # the block's +X face on the surface
    "side_x_neg": rot_y(-math.pi / 2),
    "side_y_pos": rot_x(-math.pi / 2),  # the block's +Y face on the surface
    "side_y_neg": rot_x(math.pi / 2),
}


def resting_rotation(name: str) -> np.ndarray:
    """(3, 3) surface <- block rotation of the resting pose ``name`` (one of ``RESTING_NAMES``), stable or not.

    Raises:
        MegapickError: an unknown name.
    """
    if name not in _CANDIDATE_ROTATIONS:
        raise MegapickError(f"unknown resting pose {name!r}; known: {', '.join(RESTING_NAMES)}")
    return np.round(_CANDIDATE_ROTATIONS[name], 12)


@functools.cache
def _all_resting_poses(cls: BlockClass) -> tuple[RestingPose, ...]:
    from megapick.model.block_mesh import mesh_arrays

    verts = mesh_arrays(cls)[0]
    com = _mass_properties(cls)[0]
    out = []
    for name in RESTING_NAMES:
        R = np.round(_CANDIDATE_ROTATIONS[name], 12)
        R.setflags(write=False)
        v = verts @ R.T
        zmin = float(v[:, 2].min())
        support = v[v[:, 2] < zmin + 1e-6, :2]
        c = R @ com
        margin = hull_margin(support, c[:2]) if len(support) >= 3 else -1.0
        lo, hi = v.min(axis=0), v.max(axis=0)
        centre = (lo[:2] + hi[:2]) / 2
        pose = RestingPose(
            name=name,
            rotation=R,
            height=-zmin,
            footprint=(float(hi[0] - lo[0]), float(hi[1] - lo[1])),
            center_offset=(float(centre[0]), float(centre[1])),
            margin=margin,
        )
        logger.debug("%s %s: COM margin %.4f m", cls.name, name, margin)
        out.append(pose)
    return tuple(out)


def block_pose(
    cls: BlockClass,
    x: float,
    y: float,
    yaw: float,
    resting: str = "upright",
    surface_z: float = TABLE_TOP_Z,
) -> tuple[np.ndarray, np.ndarray]:
    """The pose of a block resting on a horizontal surface.

    Args:
        cls: the block class.
        x, y: world position (m) of the centre of the block's footprint (its rotated bounding box) on the
            surface; for ``upright`` and ``upside_down`` this is the block origin's x, y.
        yaw: rotation about the world z (rad), applied after the resting rotation.
        resting: resting pose name (must be stable for the class).
        surface_z: z of the supporting surface (m).

    Returns:
        position (3,) of the block-frame origin (world, m), rotation (3, 3) world <- block.

    Raises:
        MegapickError: unknown or unstable resting pose.
    """
    pose = cls.resting_pose(resting)
    Rz = rot_z(yaw)
    rotation = Rz @ pose.rotation
    offset = Rz[:2, :2] @ np.asarray(pose.center_offset)
    position = np.array([x - offset[0], y - offset[1], surface_z + pose.height])
    return position, rotation


def stack_pitch(lower: BlockClass, upper: BlockClass | None = None) -> float:
    """Height (m) of the bottom of ``upper`` above the bottom of ``lower`` when stacked on it.

    The upper block's hollow underside (``body_height - SHELL`` deep) swallows the lower block's
    studs (``STUD_HEIGHT`` tall) if it is deep enough, and the upper block then rests on the lower
    body: pitch = body height (Z2: 0.0375, 0.0379 with the measured 0.4 mm gap). A Z1 underside
    (17.3 mm) is shallower than the studs (19.5 mm), so it rests on the stud tops instead:
    0.0185 + 0.0195 - 0.0173 = 0.0207 (+ the gap). Settled stacks in pybullet measured 0.0375
    (Z2) and 0.0207 (Z1) with the catalog's collision pieces.

    Args:
        lower: class of the block below.
        upper: class of the block placed on it (default: the same class).
    """
    upper = upper or lower
    seat = max(float(lower.body_height), float(lower.body_height) + STUD_HEIGHT - (float(upper.body_height) - SHELL))
    return seat + STACK_INTERFERENCE
