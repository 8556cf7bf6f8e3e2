"""Scenario files: the folder of shipped scenarios, and reading one strictly
(:func:`megapick.model.scenario.yaml_reader.read_mapping`)."""

from __future__ import annotations

from pathlib import Path

from megapick.model.scenario.top_level import Scenario, parse_scenario
from megapick.model.scenario.yaml_reader import read_mapping

SCENARIOS_DIR = Path(__file__).resolve().parents[3] / "scenarios"


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (its name defaults to the file's stem).

    Raises:
        ScenarioError: missing or unreadable file, invalid YAML, YAML that is not a mapping,
            or any schema problem (the message names the file, the field and the value).
    """
    data = read_mapping(path)
    data.setdefault("name", Path(path).stem)
    return parse_scenario(data, source=str(path))


def list_scenarios(directory: str | Path = SCENARIOS_DIR) -> list[Path]:
    """The scenario files (``*.yaml``) of a folder, sorted by name."""
    d = Path(directory)
    return sorted(d.glob("*.yaml")) if d.is_dir() else []
