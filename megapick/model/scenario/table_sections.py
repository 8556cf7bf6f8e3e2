"""The sections that say what lies on the table and where it goes: ``blocks``, ``targets`` and ``random``."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from megapick.errors import ScenarioError
from megapick.model import catalog, workcell
from megapick.model.geometry import polygons_overlap, rot_z
from megapick.model.scenario.block_footprint import bounding_box_footprint, resting_names
from megapick.model.scenario.colors import parse_color
from megapick.model.scenario.fields import Node, check_class, join_path, number_list, number_range, type_name
from megapick.model.scenario.specs import (
    DEFAULT_MIN_SPACING,
    DEFAULT_TARGET_CLEARANCE,
    DEFAULT_TARGET_YAW,
    BlockSpec,
    KeepOutBox,
    KeepOutDisc,
    RandomSpawn,
    TargetSpec,
)
from megapick.model.scenario.table import EPS_OVERLAP, LEDGE_FRONT_Y, TABLE_X, TABLE_Y, check_on_table

ORIENTATION_MODES = ("upright", "any")


# --- blocks -------------------------------------------------------------------------------------
def parse_block(n: Node) -> BlockSpec:
    """One entry of ``blocks``: ``class``, ``pose`` (``[x, y(, yaw)]`` or a mapping), ``id``, ``color``."""
    n.check_keys(required=("class", "pose"), optional=("id", "color"))
    cls = check_class(n.source, join_path(n.path, "class"), n.get("class"))
    bid = n.get("id")
    if bid is not None and (not isinstance(bid, str) or not bid.strip()):
        raise n.err("id", bid, "a block id is a non-empty string")
    color = None if n.get("color") is None else parse_color(n.source, join_path(n.path, "color"), n.get("color"))

    raw = n.get("pose")
    ppath = join_path(n.path, "pose")
    if isinstance(raw, list):  # shorthand [x, y] or [x, y, yaw]
        vals = number_list(n.source, ppath, raw, (2, 3))
        return BlockSpec(
            cls=cls,
            x=vals[0],
            y=vals[1],
            yaw=vals[2] if len(vals) == 3 else 0.0,
            resting="upright",
            rpy=None,
            id=bid,
            color=color,
        )
    p = Node(raw, ppath, n.source)
    p.check_keys(required=("x", "y"), optional=("yaw", "resting", "rpy"))
    x, y = p.float("x"), p.float("y")
    if p.has("rpy"):
        if p.has("yaw") or p.has("resting"):
            raise p.err("rpy", p.get("rpy"), "give either `rpy` or `resting`/`yaw`, not both")
        rpy = number_list(n.source, join_path(ppath, "rpy"), p.get("rpy"), 3)
        return BlockSpec(cls=cls, x=x, y=y, yaw=rpy[2], resting=None, rpy=(rpy[0], rpy[1], rpy[2]), id=bid, color=color)
    yaw = p.float("yaw", 0.0)
    resting = p.str("resting", "upright")
    names = resting_names(catalog.CATALOG[cls])
    if resting not in names:
        raise p.err("resting", resting, f"not a stable resting pose of {cls}; its resting poses: {', '.join(names)}")
    return BlockSpec(cls=cls, x=x, y=y, yaw=yaw, resting=resting, rpy=None, id=bid, color=color)


def check_unique_ids(blocks: Sequence[BlockSpec], source: str) -> None:
    """Refuse a block id given twice in ``blocks``."""
    seen: dict[str, int] = {}
    for i, b in enumerate(blocks):
        if b.id is None:
            continue
        if b.id in seen:
            raise ScenarioError(source, f"blocks[{i}].id", b.id, f"duplicate block id (also blocks[{seen[b.id]}])")
        seen[b.id] = i


# --- targets ------------------------------------------------------------------------------------
def parse_targets(n: Node) -> dict[str, TargetSpec]:
    """The ``targets`` section over the work cell's default targets: class -> ``[x, y(, yaw)]`` or a mapping.

    Raises:
        ScenarioError: an unknown class, a target off the table or on the ledge, or a given target that
            overlaps the target of another class.
    """
    targets = {c: TargetSpec(x=float(x), y=float(y)) for c, (x, y) in workcell.DEFAULT_TARGETS.items()}
    given: list[str] = []
    for key, raw in n.data.items():
        path = join_path(n.path, str(key))
        check_class(n.source, path, key)
        if isinstance(raw, list):
            vals = number_list(n.source, path, raw, (2, 3))
            t = TargetSpec(x=vals[0], y=vals[1], yaw=vals[2] if len(vals) == 3 else DEFAULT_TARGET_YAW)
        else:
            t_node = Node(raw, path, n.source)
            t_node.check_keys(required=("x", "y"), optional=("yaw", "stack"))
            t = TargetSpec(
                x=t_node.float("x"),
                y=t_node.float("y"),
                yaw=t_node.float("yaw", DEFAULT_TARGET_YAW),
                stack=t_node.bool("stack", True),
            )
        _check_target(t, key, path, n.source)
        targets[key] = t
        given.append(key)
    polys = {c: _target_footprint(c, t) for c, t in targets.items()}
    for c in given:  # a target given in the file must not overlap another class's target
        for other, q in polys.items():
            if other != c and polygons_overlap(polys[c], q, -EPS_OVERLAP):
                t, o = targets[c], targets[other]
                raise ScenarioError(
                    n.source,
                    join_path(n.path, c),
                    {"x": t.x, "y": t.y, "yaw": t.yaw},
                    f"a {c} at this target overlaps the target of {other} (x={o.x:g}, y={o.y:g}, yaw={o.yaw:g})",
                )
    return targets


def _target_footprint(cls: str, t: TargetSpec) -> np.ndarray:
    return bounding_box_footprint(catalog.CATALOG[cls], np.array([t.x, t.y, workcell.TABLE_TOP_Z]), rot_z(t.yaw))


def _check_target(t: TargetSpec, cls: str, path: str, source: str) -> None:
    """A target lies wholly on the table top and off the ledge (an unreachable one is judged at run time)."""
    value = {"x": t.x, "y": t.y, "yaw": t.yaw}
    check_on_table(_target_footprint(cls, t), source, path, value, "the target", f"a {cls} there", "targets")


# --- random -------------------------------------------------------------------------------------
def _parse_keep_out_rule(n: Node, key: str, default: Any, parse: Callable[[Node], Any]) -> Any:
    """One keep-out rule: ``true`` (the default rule), ``false`` (off) or a mapping for ``parse``."""
    v = n.get(key, True)
    if v is True:
        return default
    if v is False:
        return None
    if not isinstance(v, dict):
        raise n.err(key, v, f"expected true, false or a mapping, got {type_name(v)}")
    return parse(Node(v, join_path(n.path, key), n.source))


def parse_random(n: Node | None, required: Sequence[str] = ()) -> RandomSpawn | None:
    """The ``random`` section (None when absent); counts that cannot fit are refused here.

    With ``required`` (the bricks of a construction, one class name per brick), those blocks are spawned
    first; ``count`` (default 0) adds spares drawn from ``classes`` (default: the required classes).

    Raises:
        ScenarioError: a bad field, or a count that :func:`check_random_count` refuses.
    """
    if n is None:
        return None
    n.check_keys(
        required=() if required else ("count",),
        optional=("count", "classes", "distinct", "region", "min_spacing", "orientation", "yaw", "keep_out", "color"),
    )
    count = n.int("count", 0 if required else None, lo=0, hi=1000)
    raw_classes = n.get("classes", "all")
    if required and not n.has("classes"):
        classes = tuple(sorted(set(required)))
    elif raw_classes == "all":
        classes = catalog.CLASS_NAMES
    elif isinstance(raw_classes, list) and raw_classes:
        classes = tuple(
            check_class(n.source, f"{join_path(n.path, 'classes')}[{i}]", c) for i, c in enumerate(raw_classes)
        )
        if len(set(classes)) != len(classes):
            raise n.err("classes", raw_classes, "a class is listed twice")
    else:
        raise n.err("classes", raw_classes, 'expected "all" or a non-empty list of class names')
    distinct = n.bool("distinct", False)
    if distinct and required:
        raise n.err("distinct", distinct, "a construction needs blocks of repeated classes: distinct must be false")

    region = workcell.SPAWN_REGION
    if n.has("region"):
        r = Node(n.get("region"), join_path(n.path, "region"), n.source)
        r.check_keys(required=("x", "y"), optional=())
        rx = number_range(n.source, join_path(r.path, "x"), r.get("x"), *TABLE_X)
        ry = number_range(n.source, join_path(r.path, "y"), r.get("y"), LEDGE_FRONT_Y, TABLE_Y[1])
        region = (rx, ry)
    min_spacing = n.float("min_spacing", DEFAULT_MIN_SPACING, lo=0.0, hi=0.5)
    orientation = n.choice("orientation", "upright", ORIENTATION_MODES)
    yaw = (-math.pi, math.pi)
    if n.has("yaw"):
        yaw = number_range(n.source, join_path(n.path, "yaw"), n.get("yaw"), -2 * math.pi, 2 * math.pi)
    color = None if n.get("color") is None else parse_color(n.source, join_path(n.path, "color"), n.get("color"))

    base = RandomSpawn.keep_out_base
    area = RandomSpawn.keep_out_area
    clearance: float | None = DEFAULT_TARGET_CLEARANCE
    if n.get("keep_out", True) is False:  # every rule off
        base = area = clearance = None
    elif n.get("keep_out", True) is not True:
        k = Node(n.get("keep_out"), join_path(n.path, "keep_out"), n.source)
        k.check_keys(required=(), optional=("base", "target_area", "targets"))

        def disc(d: Node) -> KeepOutDisc:
            d.check_keys(required=(), optional=("center", "radius"))
            c = number_list(
                d.source, join_path(d.path, "center"), d.get("center", list(workcell.BASE_KEEP_OUT_CENTER)), 2
            )
            return KeepOutDisc(x=c[0], y=c[1], radius=d.float("radius", workcell.BASE_KEEP_OUT_RADIUS, lo=0.0, hi=2.0))

        def box(b: Node) -> KeepOutBox:
            b.check_keys(required=(), optional=("x", "y"))
            bx = number_range(b.source, join_path(b.path, "x"), b.get("x", list(workcell.TARGET_AREA[0])))
            by = number_range(b.source, join_path(b.path, "y"), b.get("y", list(workcell.TARGET_AREA[1])))
            return KeepOutBox(x=bx, y=by)

        def clear(c: Node) -> float:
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
        required=tuple(required),
    )
    check_random_count(spawn, n.source)
    return spawn


def check_random_count(spawn: RandomSpawn, source: str) -> None:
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
    if spawn.total * smallest > area:
        raise ScenarioError(
            source,
            "random.count",
            spawn.count,
            f"{spawn.total} blocks cannot fit in the region x {x0}..{x1}, y {y0}..{y1} "
            f"({area:.3f} m^2; at least {smallest * 1e4:.1f} cm^2 per block with min_spacing {s} m)",
        )
