"""Typed, validated reads of a parsed scenario mapping, with errors that name the field path.

A :class:`Node` is one mapping of the YAML with its path (``blocks[2].pose``); its reads and the
``check_*`` functions raise :class:`megapick.errors.ScenarioError` naming the file, the path and the
bad value. Unknown keys are refused by :meth:`Node.check_keys`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from megapick.errors import ScenarioError
from megapick.model import catalog

_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_.+-]*$")


def type_name(v: object) -> str:
    """How an error names the YAML type of ``v`` ("a mapping", "nothing (null)", ...)."""
    if v is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean", int: "an integer",
            float: "a number"}.get(type(v), type(v).__name__)  # fmt: skip


def join_path(path: str, key: str | int) -> str:
    """The field path of ``key`` below ``path``: ``path.key``, or ``path[key]`` for a list index."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def is_number(v: object) -> bool:
    """Whether ``v`` is an int or a float (a boolean is not a number)."""
    return isinstance(v, int | float) and not isinstance(v, bool)


class Node:
    """A mapping of the YAML with its field path, for typed, validated reads.

    Args:
        data: the mapping.
        path: its field path (``""`` at the top level).
        source: the scenario file, for errors.

    Raises:
        ScenarioError: ``data`` is not a mapping.
    """

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.path, self.source = path, source
        if not isinstance(data, Mapping):
            raise ScenarioError(source, path or "(top level)", data, f"expected a mapping, got {type_name(data)}")
        self.data = data

    def err(self, key: str | int | None, value: object, problem: str) -> ScenarioError:
        """The error for ``key`` of this mapping (None: the mapping itself)."""
        return ScenarioError(self.source, self.path if key is None else join_path(self.path, key), value, problem)

    def check_keys(self, required: Sequence[str], optional: Sequence[str]) -> None:
        """Refuse keys that are neither required nor optional, and missing required keys."""
        allowed = (*required, *optional)
        for k in self.data:
            if not isinstance(k, str) or k not in allowed:
                name = k if isinstance(k, str) and k.strip() else repr(k)  # an empty or blank key, quoted
                raise self.err(name, k, f"unknown key; allowed here: {', '.join(allowed)}")
        for k in required:
            if k not in self.data:
                raise self.err(k, None, "missing required key")

    def get(self, key: str, default: Any = None) -> Any:
        """The raw value of ``key``, or ``default``."""
        return self.data.get(key, default)

    def has(self, key: str) -> bool:
        """Whether ``key`` is given."""
        return key in self.data

    def child(self, key: str, default: Any) -> Node | None:
        """The mapping under ``key`` (``default`` when absent); None when absent or null and ``default`` is None."""
        v = self.data.get(key, default)
        if v is None and default is None:
            return None
        return Node(v, join_path(self.path, key), self.source)

    def items(self, key: str, most: int | None = None) -> list[Node]:
        """The mappings of the list under ``key`` (absent or null: none), at most ``most`` of them."""
        v = self.data.get(key, [])
        if v is None:
            v = []
        if not isinstance(v, list):
            raise self.err(key, v, f"expected a list, got {type_name(v)}")
        if most is not None and len(v) > most:
            raise self.err(key, f"a list of {len(v)}", f"at most {most} entries")
        p = join_path(self.path, key)
        return [Node(item, f"{p}[{i}]", self.source) for i, item in enumerate(v)]

    def str(self, key: str, default: str | None = None) -> str:
        """A string field."""
        v = self.data.get(key, default)
        if not isinstance(v, str):
            raise self.err(key, v, f"expected a string, got {type_name(v)}")
        return v

    def header(self, kind: str, version: int) -> str:
        """The ``version`` (must be ``version``) and ``name`` (default: the file's stem, else ``kind``) of a
        scenario or design file; returns the name."""
        v = self.int("version", version)
        if v != version:
            raise self.err("version", v, f"unsupported {kind} version; this megapick reads {version}")
        name = self.str("name", Path(self.source).stem if self.source != "<dict>" else kind)
        if not name.strip():
            raise self.err("name", name, "must not be empty")
        return name

    def bool(self, key: str, default: bool) -> bool:
        """A true/false field."""
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise self.err(key, v, f"expected true or false, got {type_name(v)}")
        return v

    def int(self, key: str, default: int | None = None, lo: int | None = None, hi: int | None = None) -> int:
        """An integer field in [``lo``, ``hi``]; required when ``default`` is None."""
        v = self.data.get(key, default)
        if v is None:
            raise self.err(key, v, "missing required key")
        return check_int(self.source, join_path(self.path, key), v, lo, hi)

    def float(
        self,
        key: str,
        default: float | None = None,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
    ) -> float:
        """A finite number field in [``lo``, ``hi``] (``(lo, hi]`` with ``lo_open``); required without ``default``."""
        v = self.data.get(key, default)
        if v is None:
            raise self.err(key, v, "missing required key")
        return check_float(self.source, join_path(self.path, key), v, lo, hi, lo_open)

    def choice(self, key: str, default: str, choices: Sequence[str]) -> str:
        """A string field that must be one of ``choices``."""
        v = self.data.get(key, default)
        return check_choice(self.source, join_path(self.path, key), v, choices)


def check_int(source: str, path: str, v: object, lo: int | None = None, hi: int | None = None) -> int:
    """``v`` as an integer in [``lo``, ``hi``] (a boolean is refused)."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(source, path, v, f"expected an integer, got {type_name(v)}")
    if lo is not None and v < lo:
        raise ScenarioError(source, path, v, f"must be >= {lo}")
    if hi is not None and v > hi:
        raise ScenarioError(source, path, v, f"must be <= {hi}")
    return int(v)


def check_float(
    source: str,
    path: str,
    v: object,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
) -> float:
    """``v`` as a finite float in [``lo``, ``hi``], or in (``lo``, ``hi``] with ``lo_open``."""
    if not is_number(v):
        raise ScenarioError(source, path, v, f"expected a number, got {type_name(v)}")
    try:
        f = float(v)  # type: ignore[arg-type]
    except OverflowError:  # an integer beyond every float
        f = math.inf
    if not math.isfinite(f):
        raise ScenarioError(source, path, v, "must be a finite number")
    if lo is not None and (f <= lo if lo_open else f < lo):
        raise ScenarioError(source, path, v, f"must be {'>' if lo_open else '>='} {lo}")
    if hi is not None and f > hi:
        raise ScenarioError(source, path, v, f"must be <= {hi}")
    return f


def check_choice(source: str, path: str, v: object, choices: Sequence[str]) -> str:
    """``v``, which must be one of ``choices``."""
    if not isinstance(v, str) or v not in choices:
        raise ScenarioError(source, path, v, f"must be one of: {', '.join(choices)}")
    return v


def check_seed(source: str, path: str, v: object) -> int:
    """``v`` as a seed: an integer in [0, 2**63 - 1]."""
    return check_int(source, path, v, 0, 2**63 - 1)


def check_planner(source: str, path: str, v: object) -> str:
    """``v`` as a planner name: an identifier such as ``rrtconnect`` (whether it exists is judged at run time)."""
    if not isinstance(v, str) or not _IDENT.match(v):
        raise ScenarioError(
            source, path, v, "a planner name is a non-empty identifier such as rrtconnect or seed-linear"
        )
    return v


def check_class(source: str, path: str, v: object) -> str:
    """``v`` as a block class name of the catalog."""
    if not isinstance(v, str) or v not in catalog.CATALOG:
        raise ScenarioError(source, path, v, f"unknown block class; known classes: {', '.join(catalog.CLASS_NAMES)}")
    return v


def number_list(source: str, path: str, v: object, n: int | Sequence[int]) -> tuple[float, ...]:
    """``v`` as a list of finite numbers whose length is ``n`` (or one of the lengths ``n``)."""
    lengths = (n,) if isinstance(n, int) else tuple(n)
    if not isinstance(v, list) or len(v) not in lengths:
        want = " or ".join(str(k) for k in lengths)
        raise ScenarioError(source, path, v, f"expected a list of {want} numbers")
    return tuple(check_float(source, f"{path}[{i}]", x) for i, x in enumerate(v))


def number_range(
    source: str, path: str, v: object, lo: float | None = None, hi: float | None = None
) -> tuple[float, float]:
    """``v`` as a range ``[a, b]`` with ``a < b``, within [``lo``, ``hi``] where given."""
    a, b = number_list(source, path, v, 2)
    if not a < b:
        raise ScenarioError(source, path, v, "a range [lo, hi] needs lo < hi")
    if (lo is not None and a < lo) or (hi is not None and b > hi):
        raise ScenarioError(source, path, v, f"must lie within [{lo}, {hi}]")
    return (a, b)
