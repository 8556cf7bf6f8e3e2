"""Scenario files: the folder of shipped scenarios, and reading one strictly.

The YAML is read with a SafeLoader that refuses duplicate mapping keys; a YAML error names its line
and column.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from megapick.errors import ScenarioError
from megapick.model.scenario.fields import type_name
from megapick.model.scenario.top_level import Scenario, parse_scenario

SCENARIOS_DIR = Path(__file__).resolve().parents[3] / "scenarios"


class _StrictLoader(yaml.SafeLoader):
    """A SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in out:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _read_mapping(path: str | Path) -> dict[str, Any]:
    """The top-level mapping of a YAML file, read strictly.

    Raises:
        ScenarioError: missing or unreadable file, invalid YAML (with line and column), or YAML that
            is not a mapping.
    """
    p = Path(path)
    src = str(path)
    if not p.is_file():
        raise ScenarioError(src, "(file)", src, "file not found" if not p.exists() else "not a regular file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(src, "(file)", src, f"cannot read the file: {exc}") from exc
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(src, "(yaml)", where.rstrip(": ") or src, f"not valid YAML: {where}{problem}") from exc
    if not isinstance(data, dict):
        raise ScenarioError(src, "(top level)", data, f"a scenario must be a YAML mapping, got {type_name(data)}")
    return data


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (its name defaults to the file's stem).

    Raises:
        ScenarioError: missing or unreadable file, invalid YAML, YAML that is not a mapping,
            or any schema problem (the message names the file, the field and the value).
    """
    data = _read_mapping(path)
    data.setdefault("name", Path(path).stem)
    return parse_scenario(data, source=str(path))


def list_scenarios(directory: str | Path = SCENARIOS_DIR) -> list[Path]:
    """The scenario files (``*.yaml``) of a folder, sorted by name."""
    d = Path(directory)
    return sorted(d.glob("*.yaml")) if d.is_dir() else []
