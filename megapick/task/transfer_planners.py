"""The application's named transfer planners, selectable from the CLI (``--planner``) and the scenario YAML.

Each name maps onto the planning library: ``seed-linear`` is the seed's method
(``planning.baseline.SeedLinearPlanner``: straight tool-space lines at 0.3 m/s free and 0.1 m/s near the
blocks, via two checkpoints); the others are OMPL planners from ``planning.registry`` that plan the free
moves in joint space (collision-checked, simplified) and are timed with TOPP-RA.
"""

from __future__ import annotations

from dataclasses import dataclass

from megapick.errors import MegapickError


@dataclass(frozen=True)
class PlannerSpec:
    """One named planner of the application.

    Attributes:
        name: the name users type.
        kind: ``"seed-linear"`` (the seed's straight lines) or ``"sampling"`` (OMPL in joint space).
        library_name: the planner's name in ``planning.registry.PLANNERS`` (sampling kind only).
        time_limit: planning budget per transfer (s); anytime planners use all of it.
        simplify: shortcut/smooth the OMPL path.
        optimizing: the planner is asymptotically optimal (keeps improving until ``time_limit``).
        description: one line for ``megapick list``.
    """

    name: str
    kind: str
    library_name: str | None
    time_limit: float
    simplify: bool
    optimizing: bool
    description: str


PLANNERS: dict[str, PlannerSpec] = {
    p.name: p
    for p in (
        PlannerSpec(
            "seed-linear",
            "seed-linear",
            None,
            0.0,
            False,
            False,
            "the seed's method: straight tool lines at 0.3 m/s free, 0.1 m/s near blocks, via two checkpoints",
        ),
        PlannerSpec(
            "rrtconnect",
            "sampling",
            "rrtconnect",
            2.0,
            True,
            False,
            "OMPL RRTConnect in joint space + simplification, TOPP-RA timing",
        ),
        PlannerSpec(
            "aorrtc",
            "sampling",
            "aorrtc",
            0.5,
            True,
            True,
            "OMPL AORRTC (asymptotically optimal), 0.5 s budget per transfer, TOPP-RA timing",
        ),
        PlannerSpec(
            "rrtstar",
            "sampling",
            "rrtstar",
            0.5,
            True,
            True,
            "OMPL RRT* (asymptotically optimal), 0.5 s budget per transfer, TOPP-RA timing",
        ),
    )
}


def get_planner(name: str) -> PlannerSpec:
    """The planner spec named ``name``.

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
