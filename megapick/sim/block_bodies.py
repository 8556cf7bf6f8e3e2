"""pybullet bodies of Megablocks: a compound of convex collision pieces and the OBJ visual mesh.

pybullet makes one convex hull of every mesh collision shape of a moving body, so the hollow
block is a compound (:attr:`BlockClass.collision_pieces`): boxes, cylinders and hulls (hulls as
small OBJ files, because ``createCollisionShapeArray`` of pybullet 3.2.7 takes no vertex lists).

Frames: pybullet reports a body's pose as its inertial frame (the centre of mass), so
``getBasePositionAndOrientation`` is *not* the block frame. Use :func:`block_pose_of` and
:func:`reset_block_pose`, which convert (the inertial frame here is only translated, never
rotated, so the orientation is the block's orientation either way).

Stud fit: with the catalog's pieces the studs of a brick go into the hollow underside of the brick
on it, between its walls and cross walls, with about 1 mm of play a side, so stacked bricks
interlock. ``spawn_block(..., stud_fit=False)`` makes the model without stud fit (no studs, the
underside closed), on which bricks only rest flat on each other, held by friction alone; it is
there to show what the fit does (``docs/physics.md``, ``tests/sim/test_stud_fit.py``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import pybullet as p

from megapick.errors import MegapickError
from megapick.model.block_mesh import hull_files, mesh_file
from megapick.model.catalog import SHELL, BlockClass, ConvexPiece

logger = logging.getLogger(__name__)

#: pybullet collision margin of the block compound (m); pybullet's default (~1 mm) would float hull pieces.
COLLISION_MARGIN = 1e-4
ROLLING_FRICTION = 1e-4  # m
SPINNING_FRICTION = 1e-3  # m


def _mat2q(R: np.ndarray) -> list[float]:
    """Rotation matrix (3, 3) -> pybullet quaternion (x, y, z, w), the one conversion boundary."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q) / np.linalg.norm(q)
    return q.tolist()


def _matrix(quat_xyzw: Sequence[float]) -> np.ndarray:
    return np.asarray(p.getMatrixFromQuaternion(quat_xyzw), dtype=float).reshape(3, 3)


def spawn_block(
    client: int,
    cls: BlockClass,
    position: Sequence[float] | np.ndarray,
    rotation: np.ndarray,
    color: Sequence[float] | None = None,
    friction: float = 0.8,
    friction_anchor: bool = False,
    stud_fit: bool = True,
) -> int:
    """Create a block as a pybullet multibody.

    Args:
        client: pybullet physics client id.
        cls: the block class.
        position: (3,) world position of the block-frame origin (centre of the bottom face), m.
        rotation: (3, 3) world <- block rotation.
        color: RGBA (0..1); None: the class's default colour.
        friction: lateral friction coefficient.
        friction_anchor: turn on pybullet's friction anchor (static-friction contacts kept where they started).
        stud_fit: True: the catalog's collision pieces (walls, cross walls, top, studs), so that the
            studs of the brick below go into this brick's underside and the bricks interlock. False: the
            model without stud fit, used to show what the fit does: the same pieces without the studs
            and the cross walls, the underside closed by one box over the footprint (a plain brick is a
            solid box X x Y x body height, origin at the bottom centre), so bricks stack flat on each
            other (one body height apart) and only friction holds them. The visual mesh and the mass
            properties are the same either way.

    Returns:
        the pybullet body id.

    Raises:
        MegapickError: bad position, rotation or colour, or pybullet refused a shape.
    """
    pos = np.asarray(position, dtype=float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise MegapickError(f"block position must be finite (3,), got {np.asarray(position).tolist()}")
    _check_rotation(rotation)
    quat = _mat2q(np.asarray(rotation, dtype=float))
    rgba = tuple(cls.color if color is None else color)
    if len(rgba) != 4 or not all(0.0 <= c <= 1.0 for c in rgba):
        raise MegapickError(f"block colour must be RGBA in 0..1, got {color!r}")

    pieces, files = _shape_pieces(cls, stud_fit)
    types, radii, half, lengths, names, frame_pos, frame_orn = [], [], [], [], [], [], []
    for piece, path in zip(pieces, files, strict=True):
        if piece.kind == "box":
            types.append(p.GEOM_BOX)
            half.append([s / 2 for s in piece.size])
            radii.append(0.0)
            lengths.append(0.0)
        elif piece.kind == "cylinder":
            types.append(p.GEOM_CYLINDER)
            half.append([0.0, 0.0, 0.0])
            radii.append(piece.size[0])
            lengths.append(piece.size[1])
        else:
            types.append(p.GEOM_MESH)
            half.append([0.0, 0.0, 0.0])
            radii.append(0.0)
            lengths.append(0.0)
        names.append(str(path) if path is not None else "")
        frame_pos.append(piece.pose[:3, 3].tolist())
        frame_orn.append(_mat2q(piece.pose[:3, :3]))
    col = p.createCollisionShapeArray(
        shapeTypes=types,
        radii=radii,
        halfExtents=half,
        lengths=lengths,
        fileNames=names,
        meshScales=[[1.0, 1.0, 1.0]] * len(types),
        collisionFramePositions=frame_pos,
        collisionFrameOrientations=frame_orn,
        physicsClientId=client,
    )
    if col < 0:
        raise MegapickError(f"pybullet refused the collision shape of {cls.name!r}")
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(mesh_file(cls)), rgbaColor=list(rgba), physicsClientId=client)
    if vis < 0:
        raise MegapickError(f"pybullet refused the visual mesh of {cls.name!r} ({mesh_file(cls)})")
    com = cls.center_of_mass
    body = p.createMultiBody(
        baseMass=cls.mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=pos.tolist(),
        baseOrientation=quat,
        baseInertialFramePosition=com.tolist(),
        physicsClientId=client,
    )
    inertia = cls.inertia  # block axes; the small products of inertia of the shaped classes are dropped
    p.changeDynamics(
        body,
        -1,
        lateralFriction=friction,
        rollingFriction=ROLLING_FRICTION,
        spinningFriction=SPINNING_FRICTION,
        localInertiaDiagonal=np.diag(inertia).tolist(),
        collisionMargin=COLLISION_MARGIN,
        frictionAnchor=int(bool(friction_anchor)),
        physicsClientId=client,
    )
    logger.debug("spawned %s as body %d at %s", cls.name, body, pos)
    return body


def _shape_pieces(cls: BlockClass, stud_fit: bool) -> tuple[list[ConvexPiece], list]:
    """The collision pieces of a block body and their hull files (None for boxes and cylinders)."""
    pieces, files = list(cls.collision_pieces), list(hull_files(cls))
    if stud_fit:
        return pieces, files
    drop = {id(w) for w in cls.cross_walls}
    kept = [(pc, f) for pc, f in zip(pieces, files, strict=True) if pc.kind != "cylinder" and id(pc) not in drop]
    # close the cavity: a box over the whole footprint up to the lowest point of the top's underside
    X, Y, _ = cls.size
    height = float(cls.top_profile()[:, 1].min()) - SHELL
    pose = np.eye(4)
    pose[2, 3] = height / 2
    pose.setflags(write=False)
    kept.append((ConvexPiece("box", pose, (X, Y, height), None), None))
    return [pc for pc, _ in kept], [f for _, f in kept]


def _check_rotation(rotation: np.ndarray) -> bool:
    R = np.asarray(rotation, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise MegapickError(f"rotation must be a finite (3, 3) matrix, got {np.asarray(rotation).tolist()}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise MegapickError(f"rotation is not a proper rotation matrix: {R.tolist()}")
    return True


def block_pose_of(client: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    """The block-frame pose of a body made by :func:`spawn_block`.

    Returns:
        position (3,) of the block origin (world, m), rotation (3, 3) world <- block.
    """
    com_w, q = p.getBasePositionAndOrientation(body, physicsClientId=client)
    R = _matrix(q)
    com_local = np.asarray(p.getDynamicsInfo(body, -1, physicsClientId=client)[3], dtype=float)
    return np.asarray(com_w, dtype=float) - R @ com_local, R


def reset_block_pose(client: int, body: int, position: Sequence[float] | np.ndarray, rotation: np.ndarray) -> None:
    """Teleport a block so that its block frame is at ``position`` (3,) with ``rotation`` (3, 3); zero velocity."""
    _check_rotation(rotation)
    R = np.asarray(rotation, dtype=float)
    com_local = np.asarray(p.getDynamicsInfo(body, -1, physicsClientId=client)[3], dtype=float)
    com_w = np.asarray(position, dtype=float) + R @ com_local
    p.resetBasePositionAndOrientation(body, com_w.tolist(), _mat2q(R), physicsClientId=client)
    p.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=client)
