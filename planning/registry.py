"""Named OMPL planners: ``PLANNERS[name]`` and ``make_planner(name, robot, checker, **config)``.

Each entry says whether the planner is asymptotically optimal (it then uses its whole time budget and
returns the best path found) or returns at its first solution.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planning.collision import CollisionChecker
from planning.errors import PlanningError
from planning.robot import RobotModel
from planning.sampling import PlannerConfig, SamplingPlanner

__all__ = ["PLANNERS", "PlannerSpec", "make_planner"]


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner: name, OMPL class name, optimality, and ``factory(si) -> ompl planner``."""

    name: str
    ompl_class: str
    optimal: bool
    description: str

    def factory(self, si: Any) -> Any:
        from ompl import geometric as og

        return getattr(og, self.ompl_class)(si)


_SPECS = (
    PlannerSpec(
        name="rrtconnect",
        ompl_class="RRTConnect",
        optimal=False,
        description="bidirectional RRT (Kuffner & LaValle 2000); first solution",
    ),
    PlannerSpec(
        name="rrt",
        ompl_class="RRT",
        optimal=False,
        description="rapidly-exploring random tree (LaValle 1998); first solution",
    ),
    PlannerSpec(
        name="rrtstar",
        ompl_class="RRTstar",
        optimal=True,
        description="RRT* (Karaman & Frazzoli 2011); asymptotically optimal",
    ),
    PlannerSpec(
        name="informedrrtstar",
        ompl_class="InformedRRTstar",
        optimal=True,
        description="Informed RRT* (Gammell et al. 2014)",
    ),
    PlannerSpec(
        name="sorrtstar", ompl_class="SORRTstar", optimal=True, description="sorted Informed RRT* (Gammell et al. 2018)"
    ),
    PlannerSpec(
        name="bitstar", ompl_class="BITstar", optimal=True, description="Batch Informed Trees (Gammell et al. 2015)"
    ),
    PlannerSpec(
        name="aorrtc",
        ompl_class="AORRTC",
        optimal=True,
        description="asymptotically optimal RRT-Connect (Wilson et al. 2025)",
    ),
    PlannerSpec(
        name="prm",
        ompl_class="PRM",
        optimal=True,
        description="probabilistic roadmap (Kavraki et al. 1996); grows for the whole budget",
    ),
    PlannerSpec(name="prmstar", ompl_class="PRMstar", optimal=True, description="PRM* (Karaman & Frazzoli 2011)"),
    PlannerSpec(
        name="kpiece", ompl_class="KPIECE1", optimal=False, description="KPIECE (Sucan & Kavraki 2009); first solution"
    ),
    PlannerSpec(
        name="bkpiece", ompl_class="BKPIECE1", optimal=False, description="bidirectional KPIECE; first solution"
    ),
    PlannerSpec(
        name="lbkpiece", ompl_class="LBKPIECE1", optimal=False, description="lazy bidirectional KPIECE; first solution"
    ),
)

PLANNERS: dict[str, PlannerSpec] = {s.name: s for s in _SPECS}


def make_planner(name: str, robot: RobotModel, checker: CollisionChecker, **config: Any) -> SamplingPlanner:
    """A ``SamplingPlanner`` for registry planner ``name``; keyword arguments are ``PlannerConfig`` fields."""
    if name not in PLANNERS:
        raise PlanningError(f"unknown planner '{name}'; known: {sorted(PLANNERS)}")
    fields = set(PlannerConfig.__dataclass_fields__)
    unknown = sorted(set(config) - fields)
    if unknown:
        raise PlanningError(f"unknown planner option(s) {unknown}; known: {sorted(fields)}")
    return SamplingPlanner(robot, checker, PlannerConfig(planner=name, **config))


def planner_names(optimal: bool | None = None) -> list[str]:
    """Registered names, optionally only the (non-)optimal ones."""
    return [s.name for s in _SPECS if optimal is None or s.optimal == optimal]
