"""Strict YAML reading of scenario and design files: a SafeLoader that refuses duplicate mapping keys; a YAML
error names its line and column."""

from __future__ import annotations

from collections.abc import Hashable
from pathlib import Path
from typing import Any

import yaml

from megapick.errors import ScenarioError
from megapick.model.scenario.fields import type_name


class _StrictLoader(yaml.SafeLoader):
    """A SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if not isinstance(key, Hashable):
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a plain value, not {type_name(key)}", key_node.start_mark
            )
        if key in out:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def file_problem(path: Path) -> str | None:
    """Why ``path`` cannot be read as a file (missing, not a regular file, a name the system refuses), or None."""
    try:
        if path.is_file():
            return None
        return "file not found" if not path.exists() else "not a regular file"
    except (OSError, ValueError) as exc:  # a name too long, a null byte
        return f"not a usable path: {exc}"


def read_mapping(path: str | Path, what: str = "scenario") -> dict[str, Any]:
    """The top-level mapping of a YAML file, read strictly.

    Raises:
        ScenarioError: missing or unreadable file, invalid YAML (with line and column), or YAML that
            is not a mapping.
    """
    p = Path(path)
    src = str(path)
    problem = file_problem(p)
    if problem is not None:
        raise ScenarioError(src, "(file)", src, problem)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(src, "(file)", src, f"cannot read the file: {exc}") from exc
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except RecursionError as exc:  # the YAML reader recurses once per level of nesting
        raise ScenarioError(src, "(yaml)", src, "not valid YAML: nested too deeply") from exc
    except (ValueError, TypeError, AttributeError, OverflowError) as exc:
        # PyYAML's constructors of explicitly tagged values (!!timestamp 2001-13-45, !!timestamp x) fail with these
        detail = f" ({exc})" if isinstance(exc, ValueError) else ""
        raise ScenarioError(src, "(yaml)", src, f"not valid YAML: a value does not match its tag{detail}") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(src, "(yaml)", where.rstrip(": ") or src, f"not valid YAML: {where}{problem}") from exc
    if not isinstance(data, dict):
        # the value is not shown: a file that is not ours (named by mistake) may hold anything
        raise ScenarioError(src, "(top level)", type_name(data), f"a {what} must be a YAML mapping")
    return data
