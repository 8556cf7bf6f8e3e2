"""The application's named transfer planners, selectable from the CLI (``--planner``) and the scenario YAML.

Each name maps onto the planning library: ``seed-linear`` is the seed's method
(``planning.baseline.SeedLinearPlanner``: straight tool-space lines at 0.3 m/s free and 0.1 m/s near the
blocks, via two checkpoints); the others are OMPL planners from ``planning.registry`` that plan the free
moves in joint space (collision-checked, simplified) and are timed with TOPP-RA. Whether a planner is
asymptotically optimal is the library's word (``planning.registry.PlannerSpec.optimal``), not repeated here.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from megapick.errors import MegapickError
from planning.registry import PLANNERS as LIBRARY_PLANNERS


class TransferKind(StrEnum):
    """How a transfer planner moves the arm."""

    SEED_LINEAR = "seed-linear"  # the seed's straight tool lines through checkpoints
    SAMPLING = "sampling"  # an OMPL planner in joint space


@dataclass(frozen=True)
class TransferPlanner:
    """One named transfer planner of the application.

    Attributes:
        name: the name users type.
        kind: straight lines (the seed's method) or an OMPL planner in joint space.
        library_name: the planner's name in ``planning.registry.PLANNERS`` (sampling kind only).
        time_limit: planning budget per transfer (s); anytime planners use all of it.
        simplify: shortcut/smooth the OMPL path.
        description: one line for ``megapick list``.
        optimize: the free moves' TOPP-RA trajectories are warm starts of ``planning.trajopt`` (CasADi +
            IPOPT: shorter, clear of obstacles and singularities), kept where the optimiser does not improve.
    """

    name: str
    kind: TransferKind
    library_name: str | None
    time_limit: float
    simplify: bool
    description: str
    optimize: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.kind, TransferKind):
            known = ", ".join(k.value for k in TransferKind)
            raise MegapickError(f"planner {self.name!r} has an unknown kind {self.kind!r}; known kinds: {known}")
        if (self.kind is TransferKind.SAMPLING) != (self.library_name is not None):
            raise MegapickError(f"planner {self.name!r}: a library planner name goes with the sampling kind only")
        if self.optimize and self.kind is not TransferKind.SAMPLING:
            raise MegapickError(f"planner {self.name!r}: only OMPL paths are optimised")
        if self.library_name is not None and self.library_name not in LIBRARY_PLANNERS:
            raise MegapickError(f"planner {self.name!r}: {self.library_name!r} is not in planning.registry.PLANNERS")

    @property
    def optimizing(self) -> bool:
        """Whether the planner is asymptotically optimal (keeps improving until ``time_limit``)."""
        return self.library_name is not None and LIBRARY_PLANNERS[self.library_name].optimal


PLANNERS: dict[str, TransferPlanner] = {
    p.name: p
    for p in (
        TransferPlanner(
            name="seed-linear",
            kind=TransferKind.SEED_LINEAR,
            library_name=None,
            time_limit=0.0,
            simplify=False,
            description="the seed's method: straight tool lines at 0.3 m/s free, 0.1 m/s near blocks, "
            "via two checkpoints",
        ),
        TransferPlanner(
            name="rrtconnect",
            kind=TransferKind.SAMPLING,
            library_name="rrtconnect",
            time_limit=2.0,
            simplify=True,
            description="OMPL RRTConnect in joint space + simplification, TOPP-RA timing",
        ),
        TransferPlanner(
            name="trajopt",
            kind=TransferKind.SAMPLING,
            library_name="rrtconnect",
            time_limit=2.0,
            simplify=True,
            description="rrtconnect, then CasADi trajectory optimisation of every free move (IPOPT; clearance and "
            "sigma_min kept along it), TOPP-RA kept where it is not improved",
            optimize=True,
        ),
        TransferPlanner(
            name="aorrtc",
            kind=TransferKind.SAMPLING,
            library_name="aorrtc",
            time_limit=0.5,
            simplify=True,
            description="OMPL AORRTC (asymptotically optimal), 0.5 s budget per transfer, TOPP-RA timing",
        ),
        TransferPlanner(
            name="rrtstar",
            kind=TransferKind.SAMPLING,
            library_name="rrtstar",
            time_limit=0.5,
            simplify=True,
            description="OMPL RRT* (asymptotically optimal), 0.5 s budget per transfer, TOPP-RA timing",
        ),
    )
}


def get_planner(name: str) -> TransferPlanner:
    """The transfer planner named ``name``.

    Raises:
        MegapickError: unknown name (the message lists the known ones).
    """
    try:
        return PLANNERS[name]
    except KeyError:
        raise MegapickError(f"unknown planner {name!r}; known planners: {', '.join(PLANNERS)}") from None


def planner_names() -> tuple[str, ...]:
    """Names of the application's planners, in a fixed order."""
    return tuple(PLANNERS)
