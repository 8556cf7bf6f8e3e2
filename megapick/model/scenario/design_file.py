"""Design files (YAML, version 1): read strictly, every mistake named by file, field and value.

A design file::

    version: 1
    name: wall
    origin: {x: 0.66, y: 0.56, yaw: 0}     # world position (m) of the grid's corner; yaw in degrees
    bricks:
      - {id: a, class: X1-Y4-Z2, at: [0, 0, 0], yaw: 90, color: red}
      - {class: X1-Y2-Z2, at: [0, 0, 1], yaw: 90}   # id default: b<index>

or, instead of ``bricks``, ``ldraw: model.ldr``: an LDraw model whose parts are the bricks
(:mod:`~megapick.model.scenario.ldraw_file`).

Checks (:func:`parse_design`): known keys, classes and colours; ``at`` whole stud cells, ``yaw`` a quarter
turn; no two bricks in the same place; every brick above level 0 rests on at least one stud of the bricks of
the level below, and all of those hold it at the same height; every footprint on the table, off the ledge,
clear of the disc below the robot base, within reach of the arm and below the height limit. The schema is
documented for users in docs/designs.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from megapick.errors import ScenarioError
from megapick.model.catalog import stack_pitch
from megapick.model.design import QUARTER_TURNS, Design, DesignBrick
from megapick.model.geometry import points_polygon_distance
from megapick.model.scenario.colors import parse_color
from megapick.model.scenario.fields import Node, check_class, check_int, type_name
from megapick.model.scenario.ldraw_file import LdrawError, read_ldraw
from megapick.model.scenario.yaml_reader import read_mapping
from megapick.model.workcell import BASE_KEEP_OUT_CENTER, BASE_KEEP_OUT_RADIUS, LEDGE, TABLE

VERSION = 1
#: A brick's centre lies within this horizontal distance of the robot base (m): the farthest default class
#: target, (0.9655, 0.774), is 0.63 m away, and the arm places blocks there.
REACH = 0.63
#: Highest body top above the table (m): the tool comes down from 10 cm above a brick's top, and the
#: arm hangs 0.88 m above the table.
MAX_HEIGHT = 0.30
#: Every footprint keeps this far inside the table's edge and in front of the ledge (m).
TABLE_MARGIN = 0.005
#: Most bricks a design may have (the table holds far fewer than this).
MAX_BRICKS = 500
#: Bricks that hold one brick must hold it at the same height within this (m).
SEAT_TOLERANCE = 5e-4


class DesignError(ScenarioError):
    """A design file is invalid: names the file, the field and the bad value."""


def load_design(path: str | Path) -> Design:
    """Read and check a design YAML file (its name defaults to the file's stem).

    Raises:
        DesignError: missing or unreadable file, invalid YAML, or any problem of the design (naming the
            file, the field and the value).
    """
    try:
        data = read_mapping(path, what="design")
    except ScenarioError as exc:
        raise DesignError(exc.file, exc.field, exc.value, exc.problem) from exc
    data.setdefault("name", Path(path).stem)
    return parse_design(data, source=str(path))


def parse_design(data: Mapping[str, Any], source: str = "<dict>") -> Design:
    """Check a design given as a mapping (the parsed YAML) and fill in heights and supports.

    Raises:
        DesignError: on any problem, naming ``source``, the field path and the value.
    """
    try:
        return _parse(data, source)
    except DesignError:
        raise
    except ScenarioError as exc:  # the field readers raise the scenario's error type
        raise DesignError(exc.file, exc.field, exc.value, exc.problem) from exc


def _parse(data: Mapping[str, Any], source: str) -> Design:
    top = Node(data, "", source)
    top.check_keys(required=(), optional=("version", "name", "description", "origin", "bricks", "ldraw"))
    name = top.header("design", VERSION)
    description = top.str("description", "")
    origin = top.child("origin", None)
    if origin is None:
        raise DesignError(source, "origin", None, "missing required key: where the design stands, {x, y, yaw}")
    origin.check_keys(required=("x", "y"), optional=("yaw",))
    ox, oy = origin.float("x"), origin.float("y")
    oyaw = origin.float("yaw", 0.0, lo=-360.0, hi=360.0)
    if top.has("bricks") == top.has("ldraw"):
        raise DesignError(
            source, "bricks", None, "a design lists its bricks under 'bricks' or names an LDraw model in 'ldraw', one"
        )
    if top.has("ldraw"):
        nodes, fields = _ldraw_nodes(top)
    else:
        nodes = top.items("bricks", most=MAX_BRICKS)
        fields = [f"{n.path}.at" for n in nodes]
    if not nodes:
        raise DesignError(source, "bricks", [], "a design needs at least one brick")
    bricks = [_brick(n, i) for i, n in enumerate(nodes)]
    seen: dict[str, int] = {}
    for i, b in enumerate(bricks):
        if b.id in seen:
            raise DesignError(source, f"bricks[{i}].id", b.id, f"the same id as bricks[{seen[b.id]}]")
        seen[b.id] = i
    bricks = _support(bricks, source, fields)
    design = Design(name=name, source=source, description=description, origin=(ox, oy), yaw=oyaw, bricks=bricks)
    _check_on_table(design, fields)
    return design


def _ldraw_nodes(top: Node) -> tuple[list[Node], list[str]]:
    """The bricks of the design's LDraw model (``ldraw:``, relative to the design file), and the field each
    error names: the model's line."""
    rel = top.str("ldraw")
    path = Path(rel) if Path(rel).is_absolute() else Path(top.source).parent / rel
    try:
        raw = read_ldraw(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # ValueError: a null byte in the name
        raise DesignError(top.source, "ldraw", rel, f"cannot read the LDraw model {path}: {exc}") from exc
    except LdrawError as exc:
        raise DesignError(top.source, f"ldraw ({rel}, line {exc.line})", exc.text.strip(), exc.problem) from exc
    if len(raw) > MAX_BRICKS:
        raise DesignError(top.source, "ldraw", rel, f"the model places {len(raw)} parts, at most {MAX_BRICKS}")
    nodes = [Node(b, f"ldraw ({rel}, line {b['id'][1:]})", top.source) for b in raw]
    return nodes, [n.path for n in nodes]


def _brick(n: Node, i: int) -> DesignBrick:
    n.check_keys(required=("class", "at"), optional=("id", "yaw", "color"))
    cls = check_class(n.source, f"{n.path}.class", n.get("class"))
    at = n.get("at")
    path = f"{n.path}.at"
    if not isinstance(at, list) or len(at) != 3:
        raise DesignError(n.source, path, at, f"expected [x, y, level] in stud cells, got {type_name(at)}")
    x, y = (check_int(n.source, f"{path}[{k}]", at[k], -64, 64) for k in (0, 1))
    level = check_int(n.source, f"{path}[2]", at[2], 0, 32)
    yaw = n.get("yaw", 0)
    if isinstance(yaw, bool) or not isinstance(yaw, int | float) or yaw not in QUARTER_TURNS:
        raise DesignError(n.source, f"{n.path}.yaw", yaw, "a brick's yaw is a quarter turn: 0, 90, 180 or 270 (deg)")
    bid = n.str("id", f"b{i}")
    if not bid.strip():
        raise DesignError(n.source, f"{n.path}.id", bid, "must not be empty")
    color = parse_color(n.source, f"{n.path}.color", n.get("color")) if n.has("color") else None
    return DesignBrick(id=bid, cls=cls, x=x, y=y, level=level, yaw=int(yaw), color=color)


def _support(bricks: list[DesignBrick], source: str, fields: list[str]) -> tuple[DesignBrick, ...]:
    """Heights and supports, level by level; overlaps and unsupported bricks are errors (naming ``fields[i]``
    for brick ``i``)."""
    index = {b.id: i for i, b in enumerate(bricks)}
    done: dict[str, DesignBrick] = {}
    for level in range(max(b.level for b in bricks) + 1):
        layer = [b for b in bricks if b.level == level]
        below = [done[b.id] for b in bricks if b.level == level - 1]
        placed: list[DesignBrick] = []
        for b in layer:
            where = fields[index[b.id]]
            at = [b.x, b.y, b.level]
            if level == 0:
                z, sup = 0.0, ()
            else:
                under = [u for u in below if u.cells & b.cells]
                if not under:
                    raise DesignError(
                        source, where, at, f"the {b.cls} at level {level} has no brick of level {level - 1} under it"
                    )
                if not any(u.stud_cells & b.cells for u in under):
                    names = ", ".join(u.id for u in under)
                    raise DesignError(source, where, at, f"the {b.cls} covers no stud of the bricks under it ({names})")
                seats = {u.id: u.z + stack_pitch(u.block_class, b.block_class) for u in under}
                z = max(seats.values())
                low = [k for k, s in seats.items() if z - s > SEAT_TOLERANCE]
                if low:
                    raise DesignError(
                        source,
                        where,
                        at,
                        f"the bricks under the {b.cls} hold it at different heights ({', '.join(low)} "
                        f"{(z - min(seats[k] for k in low)) * 1000:.1f} mm lower than the others)",
                    )
                sup = tuple(u.id for u in under)
            nb = DesignBrick(b.id, b.cls, b.x, b.y, b.level, b.yaw, b.color, z, sup)
            for o in [*placed, *done.values()]:
                if o.cells & nb.cells and o.z < nb.top - 1e-6 and nb.z < o.top - 1e-6:
                    raise DesignError(
                        source, where, at, f"the {b.cls} overlaps {o.id} ({o.cls} at [{o.x}, {o.y}, {o.level}])"
                    )
            placed.append(nb)
        for nb in placed:
            done[nb.id] = nb
    return tuple(done[b.id] for b in bricks)


def _check_on_table(design: Design, fields: list[str]) -> None:
    (x0, y0), (x1, y1) = TABLE.lower[:2], TABLE.upper[:2]
    y0 = max(y0, float(LEDGE.upper[1]))
    m = TABLE_MARGIN
    base = np.array([BASE_KEEP_OUT_CENTER], dtype=float)
    for where, b in zip(fields, design.bricks, strict=True):
        at = [b.x, b.y, b.level]
        poly = design.footprint(b)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        if lo[0] < x0 + m or hi[0] > x1 - m or lo[1] < y0 + m or hi[1] > y1 - m:
            raise DesignError(
                design.source,
                where,
                at,
                f"the {b.cls} stands at x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f}: off the table top in "
                f"front of the ledge (x {x0 + m:g}..{x1 - m:g}, y {y0 + m:g}..{y1 - m:g}); move the origin",
            )
        if points_polygon_distance(base, poly)[0] < BASE_KEEP_OUT_RADIUS:
            raise DesignError(
                design.source,
                where,
                at,
                f"the {b.cls} stands within {BASE_KEEP_OUT_RADIUS} m of the point below the robot base "
                f"{BASE_KEEP_OUT_CENTER}, where the arm cannot place it",
            )
        c = design.to_world(b.centre)
        r = math.hypot(c[0] - BASE_KEEP_OUT_CENTER[0], c[1] - BASE_KEEP_OUT_CENTER[1])
        if r > REACH:
            raise DesignError(
                design.source,
                where,
                at,
                f"the {b.cls} stands {r:.3f} m from the robot base, beyond the arm's reach for placing ({REACH} m)",
            )
        if b.top > MAX_HEIGHT:
            raise DesignError(
                design.source, where, at, f"the {b.cls}'s top is {b.top:.3f} m above the table (at most {MAX_HEIGHT})"
            )
