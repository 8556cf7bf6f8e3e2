"""Fuzzed scenario and design files: seeded mutations of the shipped files, and what the loaders make of them.

A generated file starts from one of the shipped documents (``scenarios/*.yaml`` or
``scenarios/designs/*.yaml``) and has a few mutations applied to its parsed tree: a value replaced by one of
another type or an extreme one (huge and negative numbers, ``.inf`` and ``.nan``, unicode and very long
strings, deep nesting, empty collections), a key removed, an unknown key added, a list repeated. Then, with
some probability, one to its text: anchors and aliases (a billion-laughs document among them), tags
(``!!python/object/apply`` that would run a command under an unsafe loader, ``!!binary``, ``!!set``,
``!!timestamp``, a custom tag), a complex (list) mapping key, nesting thousands deep, a truncation, or bytes
that are not UTF-8.

:func:`check_file` loads one file with the loader of its format and sorts the outcome: ``loaded``,
``refused`` (a :class:`megapick.errors.ScenarioError` that names the file and a field, in one message of
bounded length), or ``broken`` (anything else: an exception a user would see as a traceback, or a refusal that
does not name its file or field). Nothing in a file may run code: the command that an unsafe loader would run
creates a marker file, and the checks look for it.

Everything is drawn from ``numpy.random.default_rng(seed)``: the same seed gives the same files.
"""

from __future__ import annotations

import copy
import enum
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from megapick.errors import ScenarioError
from megapick.model.scenario import SCENARIOS_DIR, load_scenario
from megapick.model.scenario.design_file import load_design

FORMATS = ("scenario", "design")
#: A refusal's message is at most this long (characters): one line a person reads, whatever the value.
MAX_MESSAGE = 1000
#: The file whose creation would show that a file ran code.
MARKER = "code-ran"

_WORDS = ("x", "y", "z", "yaw", "class", "at", "id", "count", "seed", "version", "bricks", "blocks", "name")
_STRINGS = (
    "",
    " ",
    "X1-Y2-Z2",
    "x1-y2-z2",
    "designs/castle.yaml",
    "../../../../etc/passwd",
    "\u202eevil",
    "\U0001f9f1 brick",
    "Zürich",
    "\x00",
    "null",
    "1e999",
    "0x1F",
    "{x: 1}",
    "a" * 5000,
)
_NUMBERS = (0, 1, -1, 2, 90, 45, 7, 1e-12, -1e-12, 0.5, 1e308, -1e308, 10**40, -(10**40), 2**63, 10**400)


class Outcome(enum.Enum):
    LOADED = "loaded"
    REFUSED = "refused"
    BROKEN = "broken"


@dataclass(frozen=True)
class FileCheck:
    """What the loader made of one file.

    Attributes:
        outcome: loaded, refused (one clear error), or broken.
        error: the exception's type and message (empty when loaded), cut to ``MAX_MESSAGE`` characters.
        field: the field a refusal names.
    """

    outcome: Outcome
    error: str = ""
    field: str = ""

    @property
    def ok(self) -> bool:
        return self.outcome is not Outcome.BROKEN


def base_documents(fmt: str) -> list[tuple[str, Any]]:
    """The shipped documents of ``fmt`` (name, parsed tree) that mutations start from."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    folder = SCENARIOS_DIR if fmt == "scenario" else SCENARIOS_DIR / "designs"
    return [(p.name, yaml.safe_load(p.read_text(encoding="utf-8"))) for p in sorted(folder.glob("*.yaml"))]


def workspace(directory: Path) -> Path:
    """Prepare ``directory`` for generated files: the shipped designs beside them, so that a scenario's
    ``construction: designs/...`` and a design's ``ldraw: ...`` resolve as they do for the shipped files."""
    directory.mkdir(parents=True, exist_ok=True)
    shutil.copytree(SCENARIOS_DIR / "designs", directory / "designs", dirs_exist_ok=True)
    for model in (SCENARIOS_DIR / "designs").glob("*.ldr"):
        shutil.copy(model, directory / model.name)
    return directory


class FileFuzzer:
    """Seeded generator of mutated files of one format.

    Args:
        fmt: ``"scenario"`` or ``"design"``.
        seed: seed of every random choice.
        marker: the path that a file running code would create (see :data:`MARKER`).
    """

    def __init__(self, fmt: str, seed: int, marker: Path) -> None:
        self.fmt = fmt
        self.docs = base_documents(fmt)
        self.rng = np.random.default_rng(seed)
        self.marker = marker

    # --- random values ------------------------------------------------------------------------
    def _pick(self, seq: Sequence[Any]) -> Any:
        return seq[int(self.rng.integers(len(seq)))]

    def value(self, depth: int = 0) -> Any:
        """A random YAML value: scalars of every type, extreme numbers, odd strings, small containers."""
        r = self.rng.random()
        if r < 0.3:
            v = self._pick(_NUMBERS)
            return float(v) if isinstance(v, float) else int(v)
        if r < 0.4:
            return self._pick((float("inf"), float("-inf"), float("nan")))
        if r < 0.6:
            return self._pick(_STRINGS)
        if r < 0.7:
            return self._pick((None, True, False))
        if r < 0.8 or depth > 3:
            return "".join(chr(int(c)) for c in self.rng.integers(32, 0x2FFF, size=int(self.rng.integers(1, 12))))
        if r < 0.9:
            return [self.value(depth + 1) for _ in range(int(self.rng.integers(0, 4)))]
        return {self._pick(_WORDS): self.value(depth + 1) for _ in range(int(self.rng.integers(0, 4)))}

    # --- tree mutations -----------------------------------------------------------------------
    def _slots(self, tree: Any, out: list[tuple[Any, Any]]) -> list[tuple[Any, Any]]:
        """Every (container, key) of the tree."""
        if isinstance(tree, dict):
            for k, v in tree.items():
                out.append((tree, k))
                self._slots(v, out)
        elif isinstance(tree, list):
            for i, v in enumerate(tree):
                out.append((tree, i))
                self._slots(v, out)
        return out

    def mutate(self, tree: Any) -> Any:
        """One mutation of the parsed tree (in place where it can, else a new tree)."""
        slots = self._slots(tree, [])
        if not slots:
            return self.value()
        parent, key = slots[int(self.rng.integers(len(slots)))]
        op = self.rng.random()
        if op < 0.45:
            parent[key] = self.value()
        elif op < 0.6:
            del parent[key]
        elif op < 0.75:
            target = parent if isinstance(parent, dict) else tree if isinstance(tree, dict) else None
            if target is not None:
                target[self._pick((*_WORDS, "\u00e9", "bricks ", "Class", "yaw\u200b"))] = self.value()
        elif op < 0.85 and isinstance(parent[key], list) and parent[key]:
            parent[key] = parent[key] * int(self.rng.integers(2, 60))
        elif op < 0.95:
            v: Any = parent[key]
            for _ in range(int(self.rng.integers(1, 60))):
                v = [v] if self.rng.random() < 0.5 else {"x": v}
            parent[key] = v
        else:
            parent[key] = copy.deepcopy(self._pick(slots)[0])
        return tree

    # --- text mutations -----------------------------------------------------------------------
    def text_mutation(self, text: str) -> str | bytes:
        """One mutation of the file's text (YAML features and broken encodings)."""
        lines = text.splitlines()
        i = int(self.rng.integers(len(lines))) if lines else 0
        kind = int(self.rng.integers(9))
        if kind == 0:  # code that an unsafe loader would run
            return text + f'\nname: !!python/object/apply:os.system ["touch {self.marker}"]\n'
        if kind == 1:
            tag = self._pick(("!!binary aGVsbG8=", "!!set {a, b}", "!!timestamp 2001-12-14", "!brick 3", "!!str 5"))
            lines.insert(i, f"description: {tag}")
            return "\n".join(lines) + "\n"
        if kind == 2:  # a billion laughs
            laughs = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
            laughs += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 9)]
            return "\n".join(laughs) + "\n" + text
        if kind == 3:  # an anchor reused as another field
            return text.replace("version: 1", "version: &v 1", 1) + "\nseed: *v\nname: *v\n"
        if kind == 4:  # a complex key
            lines.insert(i, "? [a, b]\n: 1")
            return "\n".join(lines) + "\n"
        if kind == 5:  # nesting thousands deep
            depth = int(self.rng.integers(100, 20000))
            return text + "\ndescription: " + "[" * depth + "]" * depth + "\n"
        if kind == 6:
            return text[: int(self.rng.integers(len(text) + 1))]
        if kind == 7:
            data = bytearray(text.encode("utf-8"))
            for _ in range(int(self.rng.integers(1, 4))):
                data.insert(int(self.rng.integers(len(data) + 1)), int(self.rng.integers(128, 256)))
            return bytes(data)
        lines.insert(i, self._pick(("\t- x", "key: value: other", "- [", "&", "*nowhere", "%YAML 9.9", "---")))
        return "\n".join(lines) + "\n"

    def generate(self) -> str | bytes:
        """The text of one generated file."""
        _, doc = self.docs[int(self.rng.integers(len(self.docs)))]
        tree = copy.deepcopy(doc)
        for _ in range(int(self.rng.integers(1, 4))):
            tree = self.mutate(tree)
        text = yaml.safe_dump(tree, allow_unicode=True, sort_keys=False, width=1 << 30)
        if self.rng.random() < 0.3:
            return self.text_mutation(text)
        return text


def loader(fmt: str) -> Callable[[Path], Any]:
    """The function that loads a file of ``fmt``."""
    return {"scenario": load_scenario, "design": load_design}[fmt]


def check_file(fmt: str, path: Path) -> FileCheck:
    """Load ``path`` as ``fmt`` and sort the outcome (see the module's doc)."""
    try:
        loader(fmt)(path)
    except ScenarioError as exc:
        msg = str(exc)
        cut = msg[:MAX_MESSAGE]
        if str(path) not in msg or not exc.field:
            return FileCheck(Outcome.BROKEN, f"a refusal that does not name its file and field: {cut}", exc.field)
        if len(msg) > MAX_MESSAGE or "\n" in msg:
            return FileCheck(Outcome.BROKEN, f"a refusal of {len(msg)} characters or several lines: {cut}", exc.field)
        return FileCheck(Outcome.REFUSED, cut, exc.field)
    except Exception as exc:  # noqa: BLE001 - the fuzzer's purpose: anything else is what it looks for
        return FileCheck(Outcome.BROKEN, f"{type(exc).__name__}: {str(exc)[:MAX_MESSAGE]}")
    return FileCheck(Outcome.LOADED)
