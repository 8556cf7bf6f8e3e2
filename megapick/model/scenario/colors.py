"""Block colours in a scenario: named colours, ``#rrggbb(aa)`` and ``[r, g, b(, a)]`` lists, as RGBA in [0, 1]."""

from __future__ import annotations

import re

from megapick.errors import ScenarioError
from megapick.model.scenario.fields import number_list

RGBA = tuple[float, float, float, float]

COLOR_NAMES: dict[str, RGBA] = {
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


def parse_color(source: str, path: str, v: object) -> RGBA:
    """A colour field as RGBA in [0, 1] (alpha 1 unless given).

    Args:
        source: the scenario file, for errors.
        path: the field path, for errors.
        v: a colour name of :data:`COLOR_NAMES`, ``"#rrggbb"``, ``"#rrggbbaa"`` or a list of 3 or 4 numbers.

    Raises:
        ScenarioError: an unknown name, a malformed value or a component outside [0, 1].
    """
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
    vals = number_list(source, path, v, (3, 4))
    for i, c in enumerate(vals):
        if not 0.0 <= c <= 1.0:
            raise ScenarioError(source, f"{path}[{i}]", c, "colour components must be in [0, 1]")
    return (vals[0], vals[1], vals[2], vals[3] if len(vals) == 4 else 1.0)
