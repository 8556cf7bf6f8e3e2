"""LDraw model files (``.ldr``) -> the bricks of a design, as the mappings a design file's ``bricks`` holds.

LDraw is the community's format for brick models. A model file places parts with type-1 lines::

    1 <colour> x y z a b c d e f g h i <part>.dat

with the position in LDraw units (LDU: 20 per stud, 24 per brick height, -y up) and the rotation matrix
``[[a, b, c], [d, e, f], [g, h, i]]``. A part's origin is the centre of its body's top face. This reader
maps parts to the 11 classes:

- the plain bricks of one stud row and the 2 x 2: ``3005`` (1 x 1) -> X1-Y1-Z2, ``3004`` (1 x 2) -> X1-Y2-Z2,
  ``3622`` (1 x 3) -> X1-Y3-Z2, ``3010`` (1 x 4) -> X1-Y4-Z2, ``3003`` (2 x 2) -> X2-Y2-Z2 (their long side lies
  along LDraw x, a quarter turn from the class's own frame);
- any class by name, ``<class>.dat`` (``X1-Y2-Z1.dat``, ``X1-Y2-Z2-CHAMFER.dat``): its frame is the class's
  (studs along x across LDraw x, along y across LDraw z; body 24 LDU high for Z2, 16 for Z1).

World axes: design x = LDraw x, design y = LDraw z, up = -LDraw y (a right-handed match). Every part must be
turned about the vertical only, by a quarter turn, and stand on the stud grid (its corner on whole studs); the
lowest bottom is level 0 and every distinct bottom height above it the next level. The model is moved so that
its corner cell is (0, 0). Colours map to the named colours (LDraw 16, "main colour", and codes without a
named match give the class's colour). Comment and meta lines (type 0) are skipped; geometry (types 2-5) and
submodels are refused, as is anything else: every error names the file and its line.

The checks of a design (support by studs, overlaps, the table, reach) are then those of
:mod:`~megapick.model.scenario.design_file`, which reads a design's ``ldraw:`` field with :func:`read_ldraw`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from megapick.model.catalog import CATALOG

#: LDraw units per stud and per Z2 and Z1 body height.
LDU_PER_STUD = 20.0
BODY_LDU = {"Z2": 24.0, "Z1": 16.0}
#: LDraw parts that are our classes, with the quarter turn (deg) from the part's frame to the class's.
PARTS = {
    "3005": ("X1-Y1-Z2", 0),
    "3004": ("X1-Y2-Z2", 90),
    "3622": ("X1-Y3-Z2", 90),
    "3010": ("X1-Y4-Z2", 90),
    "3003": ("X2-Y2-Z2", 0),
}
#: LDraw colour codes with a named colour of our own.
COLOURS = {
    0: "black",
    1: "blue",
    2: "green",
    4: "red",
    5: "magenta",
    6: "brown",
    7: "grey",
    8: "grey",
    11: "cyan",
    13: "pink",
    14: "yellow",
    15: "white",
    22: "purple",
    25: "orange",
    71: "grey",
    72: "grey",
}
_T = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # design <- LDraw axes
_GRID_TOLERANCE = 0.05  # studs (1 LDU)


class LdrawError(Exception):
    """A line of an LDraw file cannot be read as a brick: ``line`` (1-based), its text and the problem."""

    def __init__(self, line: int, text: str, problem: str) -> None:
        self.line, self.text, self.problem = line, text, problem
        super().__init__(f"line {line}: {problem}")


def part_class(name: str) -> tuple[str, int] | None:
    """The class and the quarter turn (deg) of an LDraw part file name, or None when it is not one of ours."""
    stem = name.replace("\\", "/").rsplit("/", 1)[-1]
    if stem.lower().endswith(".dat"):
        stem = stem[:-4]
    if stem in PARTS:
        return PARTS[stem]
    by_name = {c.upper(): c for c in CATALOG}
    return (by_name[stem.upper()], 0) if stem.upper() in by_name else None


def read_ldraw(path: str | Path) -> list[dict[str, Any]]:
    """The bricks of an LDraw model, as mappings ``{id, class, at, yaw[, color]}`` of a design's ``bricks``
    (ids ``L<line>``).

    Raises:
        OSError, UnicodeDecodeError: the file cannot be read.
        LdrawError: a line that is not a brick on the grid (see the module's notes).
    """
    text = Path(path).read_text(encoding="utf-8-sig")
    placed = []  # (line, class, centre (2,) studs, bottom (LDU, up), yaw deg, colour, span (studs))
    lines = text.splitlines()
    for no, raw in enumerate(lines, start=1):
        tokens = raw.split()
        if not tokens or tokens[0] == "0":
            continue
        if tokens[0] in ("2", "3", "4", "5"):
            raise LdrawError(no, raw, "a geometry line (types 2-5): a model file places parts (type 1 lines)")
        if tokens[0] != "1":
            raise LdrawError(no, raw, f"unknown line type {tokens[0]!r}: LDraw lines start with 0-5")
        placed.append(_part(no, raw, tokens))
    if not placed:
        raise LdrawError(0, "", "the file places no part (no type 1 line)")
    corner = np.min([c - np.array(span) / 2 for _, _, c, _, _, _, span in placed], axis=0)
    bottoms = sorted({round(p[3], 3) for p in placed})
    bricks = []
    for no, cls, centre, bottom, yaw, colour, span in placed:
        at = centre - np.array(span) / 2 - corner
        cell = np.round(at)
        if np.any(np.abs(at - cell) > _GRID_TOLERANCE):
            raise LdrawError(no, lines[no - 1], f"the part is off the stud grid by {np.abs(at - cell).max():.2f} studs")
        brick: dict[str, Any] = {
            "id": f"L{no}",
            "class": cls,
            "at": [int(cell[0]), int(cell[1]), bottoms.index(round(bottom, 3))],
            "yaw": yaw,
        }
        if colour is not None:
            brick["color"] = colour
        bricks.append(brick)
    return bricks


def _part(no: int, raw: str, tokens: list[str]) -> tuple:
    if len(tokens) < 15:
        raise LdrawError(
            no, raw, f"a type 1 line has 15 fields (1, colour, x y z, 9 matrix entries, part), got {len(tokens)}"
        )
    try:
        colour = int(tokens[1], 0)
        numbers = [float(t) for t in tokens[2:14]]
    except ValueError:
        raise LdrawError(no, raw, "the colour must be an integer and the position and matrix numbers") from None
    if not all(math.isfinite(v) for v in numbers):
        raise LdrawError(no, raw, "the position and matrix must be finite numbers")
    name = " ".join(tokens[14:])
    found = part_class(name)
    if found is None:
        known = ", ".join(f"{p}.dat ({c})" for p, (c, _) in PARTS.items())
        raise LdrawError(
            no, raw, f"part {name!r} is none of ours; known: {known}, or a class name such as X1-Y2-Z1.dat"
        )
    cls, turn = found
    R = _T @ np.array(numbers[3:]).reshape(3, 3) @ _T.T
    yaw = math.degrees(math.atan2(R[1, 0], R[0, 0]))
    quarter = int(round(yaw / 90.0)) % 4 * 90
    c, s = math.cos(math.radians(quarter)), math.sin(math.radians(quarter))
    expected = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if not np.allclose(R, expected, atol=1e-3):
        raise LdrawError(no, raw, "the part is tilted, mirrored or scaled: only quarter turns about the vertical")
    yaw_deg = (quarter + turn) % 360
    block = CATALOG[cls]
    span = (block.nx, block.ny) if yaw_deg in (0, 180) else (block.ny, block.nx)
    height = BODY_LDU["Z1" if cls.split("-")[2].startswith("Z1") else "Z2"]
    top = -numbers[1]  # up is -y
    centre = np.array([numbers[0], numbers[2]]) / LDU_PER_STUD
    return no, cls, centre, top - height, yaw_deg, COLOURS.get(colour), span
