"""Grasps of a block in its own frame, for every stable resting pose, and which poses each one serves.

A grasp closes the fingers across one pair of parallel faces of the block: across X (the long walls),
across Y (the end walls, plain blocks narrow enough for the stroke) or across Z (the stud tops against
the rim of the hollow underside, plain blocks). The tool approaches along a direction ``d`` normal to
that axis, in steps of 45 degrees about it, and either gripper flip is a grasp of its own.

A grasp serves a resting pose when the tool, holding the block in that pose on the table, points down
within ``max_tilt`` of the vertical and every corner of the fingers and the gripper body stays
``fingertip_height`` above the table. A grasp that serves two poses carries the block from one to the
other: put down with the same grasp, the block turns by the angle between the two poses, a quarter turn
about a horizontal axis for a grasp tilted 45 degrees each way (the pivot of a regrasp). Top-down grasps
of an upright block are those of :mod:`megapick.task.grasps`, at the same tcp height.

The tcp sits where the pads' centre meets the middle of the gripped faces, moved back along ``d`` as far
as the table clearance of every served pose needs; a grasp whose pads would then leave the faces serves
no pose.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from megapick.model.catalog import CATALOG, BlockClass
from megapick.model.geometry import pose
from megapick.task.grasps import (
    FINGER_LENGTH,
    FINGERTIP_BELOW_TCP,
    MAX_OPENING,
    PAD_HALF_WIDTH,
    PAD_LENGTH,
    GraspCandidate,
    GraspConfig,
    grasp_offset,
    tcp_height,
)

MAX_TILT = math.radians(45.0)  # the steepest tool tilt from the vertical a grasp may serve
FINGER_THICKNESS = 0.011  # m, pad and finger body across the finger axis (3 + 8 mm, the URDF's boxes)
BODY_HALF = (0.025, 0.055)  # m, half-extents of the gripper body along tcp x and y
BODY_SPAN = (-0.100, -0.050)  # m, the gripper body along tcp z (the tcp at 0)
BODY_CLEARANCE = 0.0  # m, the gripper body keeps this far from the bounding box of the block it holds
PAD_SLIDE = 0.012  # m, how far the pads' centre may leave the middle of the gripped faces along d


@dataclass(frozen=True, eq=False)
class BlockGrasp:
    """A grasp in the block frame.

    Attributes:
        name: ``<axis><flip>@<angle>``, e.g. ``"x0@180"``: finger axis, gripper flip (``0``/``pi``) and the
            approach direction's angle about the finger axis (degrees; 180 is straight down onto an upright
            block for ``x`` and ``y``).
        axis: ``"x"``, ``"y"`` or ``"z"``: the block axis the fingers close along.
        T_block_tcp: (4, 4) tcp pose in the block frame.
        width: the block's width across the fingers (m).
        opening: finger opening for the approach (m).
        serves: the resting poses in which the grasp can take or put down the block.
    """

    name: str
    axis: str
    T_block_tcp: np.ndarray
    width: float
    opening: float
    serves: frozenset[str]

    @property
    def approach(self) -> np.ndarray:
        """(3,) the tool's z axis (approach direction) in the block frame."""
        return self.T_block_tcp[:3, 2]


_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


END_GRIP = 0.016  # m, a grasp near a block's end keeps its pads' centre this far inside the end wall
SHAPED_END_WALL = 0.0185  # m, the end walls of chamfer and fillet blocks are vertical up to this height


def _widths(cls: BlockClass) -> dict[str, float]:
    sx, sy, sz = cls.size
    return {"x": float(sx), "y": float(sy), "z": float(sz)}


def _grip_centres(cls: BlockClass, axis: str, config: GraspConfig) -> list[tuple[str, np.ndarray]]:
    """The middles of the gripped faces to try (block frame), named by where they lie along Y.

    The long walls (``x``) are gripped at the body's mid-height, at the grasp offset of
    :func:`megapick.task.grasps.grasp_offset`, and on a block longer than two studs also near either end (a
    block standing on its end is taken near its upper end, where the gripper body clears it); at the low end
    of a chamfer or a fillet, at the middle of the walls the slope leaves. The end
    walls (``y``) at the mid-height of their vertical part (a chamfer or a fillet rounds their upper part).
    ``z`` (stud tops against the underside's rim) over the studs' middle, and near the ends like ``x`` where
    the stud rows reach that far (not at the low end of a chamfer or a fillet, nor past a single row).
    """
    sy = float(cls.size[1])
    ends = sy / 2 - END_GRIP
    shifts = [("", 0.0)]
    if ends > 0.01:
        shifts += [("-y", -ends), ("+y", ends)]
    if axis == "y":
        wall = float(cls.body_height) if cls.shape == "plain" else min(SHAPED_END_WALL, float(cls.body_height))
        return [("", np.array([0.0, 0.0, wall / 2]))]
    if axis == "z":
        # the pads' centre over the stud rows only: beside them a finger meets a slope, an arc or nothing where
        # it expects stud tops (a fillet's one stud row left the grasps near its low end closing on its arc)
        ys = [float(s[1]) for s in cls.studs]
        y0 = float(np.mean(ys))
        return [
            (tag, np.array([0.0, y0 + dy, float(cls.size[2]) / 2]))
            for tag, dy in shifts
            if min(ys) - 1e-9 <= y0 + dy <= max(ys) + 1e-9
        ]
    y0 = grasp_offset(cls, config)
    out = []
    for tag, dy in shifts:
        if cls.shape == "plain" or dy == 0.0:
            out.append((tag, np.array([0.0, y0 + dy, float(cls.body_height) / 2])))
        elif dy > 0:  # the +Y end of a chamfer or a fillet has walls of full height
            out.append((tag, np.array([0.0, max(y0, dy), float(cls.body_height) / 2])))
        else:  # at the -Y end the slope or the arc leaves walls of SHAPED_END_WALL: grip their middle
            out.append((tag, np.array([0.0, dy, min(SHAPED_END_WALL, float(cls.body_height)) / 2])))
    return out


def _gripper_points(opening: float) -> np.ndarray:
    """(k, 3) corners of the two fingers (open to ``opening``) and of the gripper body, in the tcp frame."""
    pts = []
    for side in (-1.0, 1.0):
        for x in (-PAD_HALF_WIDTH, PAD_HALF_WIDTH):
            for y in (opening / 2, opening / 2 + FINGER_THICKNESS):
                for z in (FINGERTIP_BELOW_TCP - FINGER_LENGTH, FINGERTIP_BELOW_TCP):
                    pts.append((x, side * y, z))
    for x in (-BODY_HALF[0], BODY_HALF[0]):
        for y in (-BODY_HALF[1], BODY_HALF[1]):
            for z in BODY_SPAN:
                pts.append((x, y, z))
    return np.asarray(pts, dtype=float)


def _boxes_overlap(
    c1: np.ndarray, R1: np.ndarray, h1: np.ndarray, c2: np.ndarray, R2: np.ndarray, h2: np.ndarray
) -> bool:
    """Whether two oriented boxes (centre (3,), rotation (3, 3), half-extents (3,)) overlap (separating axes)."""
    d = c2 - c1
    axes = [R1[:, i] for i in range(3)] + [R2[:, i] for i in range(3)]
    axes += [np.cross(R1[:, i], R2[:, j]) for i in range(3) for j in range(3)]
    for a in axes:
        n = float(np.linalg.norm(a))
        if n < 1e-9:
            continue
        a = a / n
        r1 = float(np.sum(h1 * np.abs(R1.T @ a)))
        r2 = float(np.sum(h2 * np.abs(R2.T @ a)))
        if abs(float(d @ a)) > r1 + r2:
            return False
    return True


def _body_hits_block(cls: BlockClass, T_block_tcp: np.ndarray, margin: float) -> bool:
    """Whether the gripper body (not the fingers) meets the block's bounding box grown by ``margin``: a grasp
    across the middle of a tall block (one standing on its end) can put the body on the block's far end."""
    sx, sy, sz = (float(v) for v in cls.size)
    c_block = np.array([0.0, 0.0, sz / 2])
    h_block = np.array([sx / 2, sy / 2, sz / 2]) + margin
    R = T_block_tcp[:3, :3]
    c_body = T_block_tcp[:3, 3] + R @ np.array([0.0, 0.0, sum(BODY_SPAN) / 2])
    h_body = np.array([BODY_HALF[0], BODY_HALF[1], (BODY_SPAN[1] - BODY_SPAN[0]) / 2])
    return _boxes_overlap(c_block, np.eye(3), h_block, c_body, R, h_body)


def _down_angle(z: np.ndarray) -> float:
    """Angle (rad) between the direction ``z`` (3,) in the world and the world's down direction."""
    return float(math.acos(max(-1.0, min(1.0, -float(z[2])))))


def tilt(R_world_block: np.ndarray, grasp: BlockGrasp) -> float:
    """Angle (rad) between the tool's approach axis and the world's down direction, the block at
    ``R_world_block`` (3, 3)."""
    return _down_angle(np.asarray(R_world_block, dtype=float) @ grasp.approach)


def _lowest(cls: BlockClass, resting: str, T_block_tcp: np.ndarray, points: np.ndarray) -> float:
    """Height (m) of the lowest of ``points`` (tcp frame) above the table, the block resting on it in ``resting``."""
    rp = cls.resting_pose(resting)
    R = np.asarray(rp.rotation, dtype=float)
    world = (points @ T_block_tcp[:3, :3].T + T_block_tcp[:3, 3]) @ R.T
    return float(world[:, 2].min() + rp.height)


def _candidate_frames(cls: BlockClass, config: GraspConfig) -> list[tuple[str, str, np.ndarray, float, float]]:
    """(name, axis, rotation (3, 3) block <- tcp, width, opening) of every grasp direction of the class."""
    out = []
    for axis, width in _widths(cls).items():
        opening = min(width + config.clearance, MAX_OPENING)
        if opening - width < config.min_clearance - 1e-9:
            continue
        a = _AXES[axis]
        # the plane normal to the axis: u, v with u x v = a, the approach d = cos(t) u + sin(t) v
        u = _AXES["z"] if axis != "z" else _AXES["x"]
        v = np.cross(a, u)
        for k in range(8):
            t = k * math.pi / 4
            d = math.cos(t) * u + math.sin(t) * v
            d[np.abs(d) < 1e-12] = 0.0
            for flip, tag in ((1.0, "0"), (-1.0, "pi")):
                y = flip * a
                x = np.cross(y, d)
                out.append((f"{axis}{tag}@{k * 45}", axis, np.column_stack([x, y, d]), width, opening))
    return out


@functools.cache
def block_grasps(cls_name: str, config: GraspConfig | None = None) -> tuple[BlockGrasp, ...]:
    """Every grasp of the class that serves at least one stable resting pose (see the module docstring).

    Args:
        cls_name: a class of ``CATALOG``.
        config: grasp settings (clearances, fingertip height).

    Returns:
        The grasps, in a fixed order (axis, angle, flip).
    """
    config = config or GraspConfig()
    cls = CATALOG[cls_name]
    poses = [p.name for p in cls.resting_poses]
    out = []
    for name, axis, R, width, opening in _candidate_frames(cls, config):
        points = _gripper_points(opening)
        for tag, centre in _grip_centres(cls, axis, config):
            grasp = _grasp(cls, f"{name}{tag}", axis, R, width, opening, centre, points, poses, config)
            if grasp is not None:
                out.append(grasp)
    return tuple(out)


def _grasp(
    cls: BlockClass,
    name: str,
    axis: str,
    R: np.ndarray,
    width: float,
    opening: float,
    centre: np.ndarray,
    points: np.ndarray,
    poses: list[str],
    config: GraspConfig,
) -> BlockGrasp | None:
    """The grasp with the tcp rotation ``R`` (block <- tcp) on the faces' middle ``centre``, or None when it
    serves no pose."""
    d = R[:, 2]
    if axis != "z" and np.allclose(d, [0.0, 0.0, -1.0]):
        # straight down onto an upright block: the top-down grasps of megapick.task.grasps
        if not np.isclose(centre[1], grasp_offset(cls, config) if axis == "x" else 0.0) or "upright" not in poses:
            return None
        T = pose(R, np.array([centre[0], centre[1], tcp_height(cls, config)]))
        return BlockGrasp(name, axis, T, width, opening, frozenset({"upright"}))
    ideal = centre + (FINGERTIP_BELOW_TCP - PAD_LENGTH / 2) * d  # the pads' centre on the faces' middle
    served = [r for r in poses if _tilt_in(cls, r, d) <= MAX_TILT + 1e-6]
    if not served:
        return None
    # back along d until the lowest corner clears the table in every pose the direction serves
    need = 0.0
    for r in served:
        low = _lowest(cls, r, pose(R, ideal), points)
        need = max(need, (config.fingertip_height - low) / math.cos(_tilt_in(cls, r, d)))
    if need > PAD_SLIDE:
        return None
    T = pose(R, ideal - need * d)
    if _body_hits_block(cls, T, BODY_CLEARANCE):
        return None
    return BlockGrasp(name, axis, T, width, opening, frozenset(served))


def _tilt_in(cls: BlockClass, resting: str, d: np.ndarray) -> float:
    """The tilt (rad) from the vertical of the approach ``d`` (block frame), the block resting in ``resting``."""
    return _down_angle(np.asarray(cls.resting_pose(resting).rotation, dtype=float) @ d)


def grasps_between(cls_name: str, start: str, end: str, config: GraspConfig | None = None) -> tuple[BlockGrasp, ...]:
    """The grasps that take the block in resting pose ``start`` and put it down in ``end``."""
    return tuple(g for g in block_grasps(cls_name, config) if start in g.serves and end in g.serves)


def world_candidates(
    cls_name: str, position: np.ndarray, rotation: np.ndarray, grasps: tuple[BlockGrasp, ...]
) -> list[GraspCandidate]:
    """The grasps placed on a block whose frame is at ``position`` (3,) with ``rotation`` (3, 3) in the world."""
    T_world_block = pose(np.asarray(rotation, dtype=float), np.asarray(position, dtype=float))
    return [GraspCandidate(g.name, g.T_block_tcp, T_world_block @ g.T_block_tcp, g.width, g.opening) for g in grasps]
