"""The scenario as a whole: the validated :class:`Scenario` and :func:`parse_scenario`, which reads the
top-level keys and hands each section to its parser."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from megapick.errors import ScenarioError
from megapick.model.design import Design
from megapick.model.geometry import convex_hull
from megapick.model.scenario.design_file import DesignError, load_design
from megapick.model.scenario.fault_section import FaultSpec, parse_faults
from megapick.model.scenario.fields import Node, check_choice, check_planner, check_seed
from megapick.model.scenario.layout import check_explicit_layout, lay_out
from megapick.model.scenario.setup_sections import parse_camera, parse_robot, parse_tolerances
from megapick.model.scenario.specs import (
    BlockPlacement,
    BlockSpec,
    CameraSpec,
    RandomSpawn,
    RobotLimits,
    TargetSpec,
    Tolerances,
)
from megapick.model.scenario.table_sections import (
    check_random_count,
    check_unique_ids,
    parse_block,
    parse_random,
    parse_targets,
)
from megapick.model.scenario.yaml_reader import file_problem

VERSION = 1
#: Spawned blocks keep this far (m) from a construction's outline, so the fingers reach around both.
CONSTRUCTION_CLEARANCE = 0.03
PERCEPTION_MODES = ("oracle", "detector")
#: Most blocks a scenario may list (the table holds far fewer than this).
MAX_BLOCKS = 200
DEFAULT_PLANNER = "rrtconnect"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see :mod:`megapick.model.scenario` and docs/scenario.md)."""

    name: str
    seed: int
    source: str
    description: str
    blocks: tuple[BlockSpec, ...]
    random: RandomSpawn | None
    targets: dict[str, TargetSpec]
    camera: CameraSpec
    robot: RobotLimits
    tolerances: Tolerances
    planner: str = DEFAULT_PLANNER
    perception: str = "detector"
    construction: Design | None = None
    faults: tuple[FaultSpec, ...] = ()

    @property
    def block_count(self) -> int:
        """Number of blocks of a layout (explicit + random)."""
        return len(self.blocks) + (self.random.total if self.random else 0)

    def keep_clear(self) -> tuple[np.ndarray, ...]:
        """Polygons (world, m) that spawned blocks keep clear of: the construction's outline grown by
        ``CONSTRUCTION_CLEARANCE``."""
        if self.construction is None:
            return ()
        d = self.construction
        pts = np.vstack([d.footprint(b, CONSTRUCTION_CLEARANCE) for b in d.bricks])
        return (convex_hull(pts),)

    def layout(self, seed: int | None = None) -> tuple[BlockPlacement, ...]:
        """Concrete blocks: the explicit ones (poses as written), then the random ones.

        Args:
            seed: seed of the random spawning; None -> ``self.seed``. The same seed gives the same layout.

        Raises:
            ScenarioError: the random count cannot be placed in the region (field ``random.count``).
        """
        seed = self.seed if seed is None else check_seed(self.source, "seed", seed)
        return lay_out(self.blocks, self.random, self.targets, seed, self.source, self.keep_clear())

    def with_overrides(self, **kw: Any) -> Scenario:
        """A copy with some fields replaced (``planner=``, ``perception=``, ``seed=``, ``name=`` ...), validated."""
        allowed = {f.name for f in dataclasses.fields(self)} - {"source"}
        for key, value in kw.items():
            if key not in allowed:
                raise ScenarioError(self.source, key, value, f"unknown override; allowed: {', '.join(sorted(allowed))}")
        if "planner" in kw:
            kw["planner"] = check_planner(self.source, "planner", kw["planner"])
        if "perception" in kw:
            check_choice(self.source, "perception", kw["perception"], PERCEPTION_MODES)
        if "seed" in kw:
            kw["seed"] = check_seed(self.source, "seed", kw["seed"])
        out = dataclasses.replace(self, **kw)
        if kw.keys() & {"blocks", "random", "targets"}:  # the layout may have changed: check it again
            if out.random is not None:
                check_random_count(out.random, self.source)
            check_explicit_layout(out.blocks, out.source)
            out.layout()
        return out


def parse_scenario(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a mapping (the parsed YAML).

    The layout for the scenario's own seed is expanded once, so impossible layouts fail here.

    Args:
        data: the scenario's top-level mapping.
        source: the file it came from, named by errors (its stem is the default name).

    Raises:
        ScenarioError: on any problem, naming ``source``, the field path and the value.
    """
    top = Node(data, "", source)
    top.check_keys(
        required=(),
        optional=(
            "version",
            "name",
            "seed",
            "description",
            "blocks",
            "random",
            "targets",
            "camera",
            "robot",
            "tolerances",
            "planner",
            "perception",
            "construction",
            "faults",
        ),
    )
    name = top.header("scenario", VERSION)
    seed = check_seed(source, "seed", top.get("seed", 0))
    description = top.str("description", "")
    planner = check_planner(source, "planner", top.get("planner", DEFAULT_PLANNER))
    perception = top.choice("perception", "detector", PERCEPTION_MODES)

    targets = parse_targets(top.child("targets", {}))
    blocks = tuple(parse_block(n) for n in top.items("blocks", most=MAX_BLOCKS))
    check_unique_ids(blocks, source)
    construction = _construction(top)
    required: tuple[str, ...] = ()
    random_node = top.child("random", None)
    if construction is not None:
        required = tuple(b.cls for b in construction.bricks)
        if random_node is None:
            random_node = Node({}, "random", source)
    random = parse_random(random_node, required)
    camera = parse_camera(top.child("camera", {}))
    robot = parse_robot(top.child("robot", {}))
    tolerances = parse_tolerances(top.child("tolerances", {}))
    faults = parse_faults(top)

    if not blocks and (random is None or random.total == 0):
        raise ScenarioError(source, "blocks", [], "the scenario has no blocks: give `blocks` and/or `random.count` > 0")

    scenario = Scenario(
        name=name,
        seed=seed,
        source=source,
        description=description,
        blocks=blocks,
        random=random,
        targets=targets,
        camera=camera,
        robot=robot,
        tolerances=tolerances,
        planner=planner,
        perception=perception,
        construction=construction,
        faults=faults,
    )
    check_explicit_layout(scenario.blocks, scenario.source)
    scenario.layout()  # impossible random layouts fail at load time, with the scenario's own seed
    return scenario


def _construction(top: Node) -> Design | None:
    """The design the ``construction`` field names (a path relative to the scenario's folder), read and checked."""
    if not top.has("construction"):
        return None
    raw = top.get("construction")
    if not isinstance(raw, str) or not raw.strip():
        raise top.err("construction", raw, "expected the path of a design file, e.g. designs/castle.yaml")
    base = Path(top.source).parent if top.source != "<dict>" else Path.cwd()
    path = base / raw if not Path(raw).is_absolute() else Path(raw)
    problem = file_problem(path)
    if problem is not None:
        raise top.err("construction", raw, f"the design file {path}: {problem}")
    try:
        return load_design(path.resolve())
    except DesignError as exc:  # a mistake in the design file: named by the scenario's field and the design's
        raise DesignError(top.source, f"construction ({exc.file}: {exc.field})", exc.value, exc.problem) from exc
