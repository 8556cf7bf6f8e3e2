"""The table top that scenario blocks and targets may use, and the check that keeps a footprint on it.

The free table top is x in [0, 1] and y in [ledge front, 0.8] (m, world): the table minus the strip
the ledge stands on.
"""

from __future__ import annotations

import numpy as np

from megapick.errors import ScenarioError
from megapick.model import workcell

TABLE_X = (float(workcell.TABLE.lower[0]), float(workcell.TABLE.upper[0]))
TABLE_Y = (float(workcell.TABLE.lower[1]), float(workcell.TABLE.upper[1]))
LEDGE_FRONT_Y = float(workcell.LEDGE.upper[1])  # 0.155
EPS_OVERLAP = 1e-4  # m: explicit blocks and targets may touch, not interpenetrate by more than this


def check_on_table(poly: np.ndarray, source: str, path: str, value: object, what: str, owner: str, needs: str) -> None:
    """Refuse a footprint that leaves the table top or reaches onto the ledge.

    Args:
        poly: (k, 2) footprint polygon seen from above (m, world).
        source: the scenario file named by the error.
        path: the field path named by the error (``blocks[2].pose``).
        value: the value named by the error.
        what: the subject of the message (``"the target"``, ``"the Y2"``).
        owner: whose footprint it is, in the message (``"a Y2 there"``, ``"its footprint"``).
        needs: who needs to stay off the ledge, in the message (``"targets"``, ``"blocks"``).

    Raises:
        ScenarioError: the footprint is off the table, or on the ledge.
    """
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    where = f"x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f}"
    if lo[0] < TABLE_X[0] or hi[0] > TABLE_X[1] or hi[1] > TABLE_Y[1] or lo[1] < TABLE_Y[0]:
        raise ScenarioError(
            source, path, value, f"{what} is off the table: {owner} spans {where}; the table is "
            f"x in [{TABLE_X[0]:g}, {TABLE_X[1]:g}], y in [{TABLE_Y[0]:g}, {TABLE_Y[1]:g}]",
        )  # fmt: skip
    if lo[1] < LEDGE_FRONT_Y:
        raise ScenarioError(
            source, path, value, f"{what} is on the ledge: {owner} spans {where}; {needs} need y >= "
            f"{LEDGE_FRONT_Y} (the ledge covers y < {LEDGE_FRONT_Y})",
        )  # fmt: skip
