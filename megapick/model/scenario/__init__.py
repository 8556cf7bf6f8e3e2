"""Scenario YAML (version 1) -> typed, validated, frozen objects.

A scenario says which blocks lie on the table (explicit poses and/or random spawning),
where each class goes, and how the camera, the robot's limits, the placement tolerances,
the planner and the perception mode are set. It is parsed once, at this boundary: every
problem (unknown key at any level, wrong type, out-of-range number, unknown class,
overlapping or off-table blocks, ...) raises :class:`megapick.errors.ScenarioError`
naming the file, the field path (``blocks[2].class``) and the bad value.

``Scenario.layout(seed)`` expands random spawning into concrete block placements,
deterministically from the seed (``numpy.random.default_rng(seed)``, rejection sampling).

The schema is documented for users in ``docs/scenario.md``. The modules:

- :mod:`~megapick.model.scenario.files`: the shipped scenarios' folder, strict YAML reading, ``load_scenario``.
- :mod:`~megapick.model.scenario.top_level`: the :class:`Scenario` and ``parse_scenario``.
- :mod:`~megapick.model.scenario.fields`: typed reads of the mapping, errors with the field path.
- :mod:`~megapick.model.scenario.table_sections`: the ``blocks``, ``targets`` and ``random`` sections.
- :mod:`~megapick.model.scenario.setup_sections`: the ``camera``, ``robot`` and ``tolerances`` sections.
- :mod:`~megapick.model.scenario.colors`: colour names and values.
- :mod:`~megapick.model.scenario.specs`: the sections' typed values and the block placements.
- :mod:`~megapick.model.scenario.layout`: explicit placement and seeded random spawning.
- :mod:`~megapick.model.scenario.table`: the free table top and the check that keeps footprints on it.
- :mod:`~megapick.model.scenario.block_footprint`: a block's resting pose and bounding-box footprint.
- :mod:`~megapick.model.scenario.camera_crop`: the crop of the camera image that sees the table.
- :mod:`~megapick.model.scenario.array_fields`: read-only array fields compared by value.
- :mod:`~megapick.model.scenario.yaml_reader`: strict YAML reading (duplicate and list keys, deep nesting refused).
- :mod:`~megapick.model.scenario.design_file`: design files of constructions (``construction:``).
- :mod:`~megapick.model.scenario.ldraw_file`: LDraw models as a design's bricks (``ldraw:``).
"""

from megapick.model.scenario.camera_crop import table_region
from megapick.model.scenario.colors import COLOR_NAMES, RGBA
from megapick.model.scenario.files import SCENARIOS_DIR, list_scenarios, load_scenario
from megapick.model.scenario.setup_sections import RENDERERS
from megapick.model.scenario.specs import (
    DEFAULT_MIN_SPACING,
    DEFAULT_TARGET_CLEARANCE,
    DEFAULT_TARGET_YAW,
    N_JOINTS,
    BlockPlacement,
    BlockSpec,
    CameraSpec,
    KeepOutBox,
    KeepOutDisc,
    RandomSpawn,
    RobotLimits,
    TargetSpec,
    Tolerances,
)
from megapick.model.scenario.table import LEDGE_FRONT_Y, TABLE_X, TABLE_Y
from megapick.model.scenario.table_sections import ORIENTATION_MODES
from megapick.model.scenario.top_level import DEFAULT_PLANNER, PERCEPTION_MODES, VERSION, Scenario, parse_scenario

__all__ = [
    "BlockPlacement",
    "BlockSpec",
    "CameraSpec",
    "COLOR_NAMES",
    "DEFAULT_MIN_SPACING",
    "DEFAULT_PLANNER",
    "DEFAULT_TARGET_CLEARANCE",
    "DEFAULT_TARGET_YAW",
    "KeepOutBox",
    "KeepOutDisc",
    "LEDGE_FRONT_Y",
    "N_JOINTS",
    "ORIENTATION_MODES",
    "PERCEPTION_MODES",
    "RandomSpawn",
    "RENDERERS",
    "RGBA",
    "RobotLimits",
    "Scenario",
    "SCENARIOS_DIR",
    "TABLE_X",
    "TABLE_Y",
    "TargetSpec",
    "Tolerances",
    "VERSION",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "table_region",
]
