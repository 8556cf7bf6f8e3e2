"""The layout: explicit blocks placed as written, random blocks spawned by seeded rejection sampling.

Random spawning draws from the ``numpy.random.Generator`` it is given, in a fixed order (classes, then
per try a resting pose, a yaw and a batch of positions), so the same seed gives the same layout.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence

import numpy as np

from megapick.errors import ScenarioError
from megapick.model import catalog, workcell
from megapick.model.geometry import (
    FootprintPolygon,
    box_polygon,
    points_polygon_distance,
    polygons_overlap,
    rot_z,
    rpy_matrix,
)
from megapick.model.scenario.block_footprint import block_pose, bounding_box_footprint, box_corners, resting_names
from megapick.model.scenario.colors import RGBA
from megapick.model.scenario.specs import BlockPlacement, BlockSpec, RandomSpawn, TargetSpec
from megapick.model.scenario.table import EPS_OVERLAP, check_on_table

log = logging.getLogger(__name__)

_TRIES_PER_BLOCK = 40
_POSITIONS_PER_TRY = 32
_RESTARTS = 6


def lay_out(
    blocks: Sequence[BlockSpec],
    random: RandomSpawn | None,
    targets: Mapping[str, TargetSpec],
    seed: int,
    source: str,
    keep_clear: Sequence[np.ndarray] = (),
) -> tuple[BlockPlacement, ...]:
    """Concrete blocks: the explicit ones (poses as written, ids assigned), then the random ones.

    Args:
        blocks: the explicit blocks.
        random: the random spawning, or None.
        targets: class -> target, that random blocks keep clear of.
        seed: seed of the random spawning (``numpy.random.default_rng(seed)``).
        source: the scenario file, for errors.
        keep_clear: (k, 2) convex polygons (world, m) that random blocks keep ``min_spacing`` away from (the
            footprint of a construction).

    Raises:
        ScenarioError: the random count cannot be placed in the region (field ``random.count``).
    """
    placements = [place_explicit(b) for b in blocks]
    ids = assign_ids([(b.id, b.cls) for b in blocks])
    placements = [dataclasses.replace(p, id=i) for p, i in zip(placements, ids, strict=True)]
    if random is not None and random.total > 0:
        rng = np.random.default_rng(seed)
        placements += spawn_random(random, placements, targets, rng, source, seed, keep_clear)
    return tuple(placements)


def _class_color(cls: catalog.BlockClass) -> RGBA:
    r, g, b, a = (float(v) for v in cls.color)
    return (r, g, b, a)


def place_explicit(b: BlockSpec) -> BlockPlacement:
    """The placement of an explicit block (its id as written, ``""`` when none).

    A block given by ``rpy`` that is one of the class's resting poses turned about z is named by that
    pose; otherwise it is ``"custom"`` with its lowest bounding-box corner on the table top.
    """
    cls = catalog.CATALOG[b.cls]
    color = b.color if b.color is not None else _class_color(cls)
    if b.rpy is None:
        resting = b.resting or "upright"
        pos, R = block_pose(cls, b.x, b.y, b.yaw, resting)
        return BlockPlacement(
            id=b.id or "", cls=b.cls, position=pos, rotation=R, yaw=b.yaw, resting=resting, color=color
        )
    R = rpy_matrix(*b.rpy)
    for name in resting_names(cls):  # an rpy that is a resting pose + yaw is named as such
        M = R @ np.asarray(cls.resting_pose(name).rotation, dtype=float).T
        if M[2, 2] > 1.0 - 1e-6:
            yaw = math.atan2(M[1, 0], M[0, 0])
            pos, Rr = block_pose(cls, b.x, b.y, yaw, name)
            return BlockPlacement(
                id=b.id or "", cls=b.cls, position=pos, rotation=Rr, yaw=yaw, resting=name, color=color
            )
    z = workcell.TABLE_TOP_Z - float((box_corners(cls) @ R.T)[:, 2].min())  # lowest corner on the table
    yaw = math.atan2(R[1, 0], R[0, 0])
    return BlockPlacement(
        id=b.id or "",
        cls=b.cls,
        position=np.array([b.x, b.y, z]),
        rotation=R,
        yaw=yaw,
        resting="custom",
        color=color,
    )


def assign_ids(wanted: Sequence[tuple[str | None, str]], taken: set[str] | None = None) -> list[str]:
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


def check_explicit_layout(blocks: Sequence[BlockSpec], source: str) -> None:
    """Explicit blocks: on the table top, off the ledge, not overlapping each other.

    Raises:
        ScenarioError: naming ``blocks[i].pose`` of the first block that breaks a rule.
    """
    placements = [place_explicit(b) for b in blocks]
    polys = []
    for i, (b, p) in enumerate(zip(blocks, placements, strict=True)):
        path = f"blocks[{i}].pose"
        value = {"x": b.x, "y": b.y, "yaw": b.yaw} if b.rpy is None else {"x": b.x, "y": b.y, "rpy": list(b.rpy)}
        poly = p.footprint()
        check_on_table(poly, source, path, value, f"the {b.cls}", "its footprint", "blocks")
        for j, q in enumerate(polys):
            if polygons_overlap(poly, q, -EPS_OVERLAP):
                o = blocks[j]
                raise ScenarioError(
                    source, path, value, f"the {b.cls} overlaps blocks[{j}] ({o.cls} at x={o.x:g}, y={o.y:g})"
                )
        polys.append(poly)
        centre = np.array([workcell.BASE_KEEP_OUT_CENTER])
        if points_polygon_distance(centre, poly)[0] < workcell.BASE_KEEP_OUT_RADIUS:
            log.info("%s: %s lies in the disc below the robot base (allowed for explicit blocks)", source, path)


def spawn_random(
    spawn: RandomSpawn,
    fixed: Sequence[BlockPlacement],
    targets: Mapping[str, TargetSpec],
    rng: np.random.Generator,
    source: str,
    seed: int,
    keep_clear: Sequence[np.ndarray] = (),
) -> list[BlockPlacement]:
    """Rejection sampling of ``spawn.total`` blocks (``spawn.required``, then ``spawn.count`` drawn) around the
    ``fixed`` ones and the ``keep_clear`` polygons.

    Per block, each try draws a resting pose and a yaw, then ``_POSITIONS_PER_TRY`` positions at
    once (with the whole footprint inside the region); the first that keeps every rule is taken.
    When a block finds no place, the whole draw starts again (``_RESTARTS`` times).

    Args:
        spawn: the random spawning.
        fixed: blocks already on the table (the explicit ones), that random blocks keep clear of.
        targets: class -> target, for the target-clearance rule.
        rng: the generator every draw comes from.
        source: the scenario file, for errors.
        seed: the seed of ``rng``, named by the error.
        keep_clear: (k, 2) convex polygons that the blocks keep ``spawn.min_spacing`` away from.

    Raises:
        ScenarioError: no restart placed every block (field ``random.count``).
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
            pos0, R0 = block_pose(catalog.CATALOG[c], 0.0, 0.0, 0.0, resting)
            base[(c, resting)] = (pos0, R0, bounding_box_footprint(catalog.CATALOG[c], pos0, R0))
        return base[(c, resting)]

    area_fp = FootprintPolygon.of(area_poly) if area_poly is not None else None
    fixed_fps = [FootprintPolygon.of(p.footprint()) for p in fixed] + [FootprintPolygon.of(k) for k in keep_clear]
    for _restart in range(_RESTARTS):
        drawn = rng.choice(spawn.classes, size=spawn.count, replace=not spawn.distinct) if spawn.count else []
        classes = [*spawn.required, *(str(c) for c in drawn)]
        placed = list(fixed_fps)
        out: list[tuple[str, np.ndarray, np.ndarray, float, str]] = []
        for c in classes:
            poses = resting_names(catalog.CATALOG[c]) if spawn.orientation == "any" else ("upright",)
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
            ids = assign_ids([(None, c) for c, *_ in out], taken={p.id for p in fixed})
            return [
                BlockPlacement(
                    id=bid,
                    cls=c,
                    position=pos,
                    rotation=R,
                    yaw=yaw,
                    resting=resting,
                    color=spawn.color or _class_color(catalog.CATALOG[c]),
                )
                for bid, (c, pos, R, yaw, resting) in zip(ids, out, strict=True)
            ]
    raise ScenarioError(
        source,
        "random.count",
        spawn.count,
        f"could not place {spawn.total} blocks in the region x {x0}..{x1}, y {y0}..{y1} with min_spacing "
        f"{spawn.min_spacing} m and the keep-out rules (seed {seed}, {_RESTARTS} restarts x {_TRIES_PER_BLOCK} "
        f"tries x {_POSITIONS_PER_TRY} positions per block); lower the count or the spacing, or widen the region",
    )
