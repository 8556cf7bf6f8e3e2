"""The 11 Megablock classes and their geometry (../shared/reference/workcell.md).

Block frame: origin at the centre of the bottom face, X along the short side, Y along
the long side, Z up. Studs sit on a 32 mm grid; outer sizes are 32n - 1 mm.
"""

from __future__ import annotations

from dataclasses import dataclass

PITCH = 0.032
BODY_Z1 = 0.0185
BODY_Z2 = 0.0375
STUD_HEIGHT = 0.0195
STUD_OUTER_D = 0.0265
STUD_INNER_D = 0.0241
SHELL = 0.0012
MASS = 0.1
STACK_PITCH_Z2 = 0.0379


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


def _grid(nx: int, ny: int) -> tuple[tuple[float, float], ...]:
    return tuple(
        ((i - (nx - 1) / 2) * PITCH, (j - (ny - 1) / 2) * PITCH) for i in range(nx) for j in range(ny)
    )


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
