"""megapick/'s layers: imports only point down, and only megapick/sim/ imports pybullet.

The layers, lowest first (``megapick/__init__.py``, ``errors`` and ``console`` serve every layer)::

    model          what the world is (numpy only)
    sim | task     the pybullet world | decisions (neither imports the other)
    run | data     one scenario run | synthetic data and training
    eval           KPIs, reports, sweeps, benchmarks
    cli            the command line
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RANK = {"model": 0, "sim": 1, "task": 1, "run": 2, "data": 2, "eval": 3, "cli": 4}
SHARED = {"megapick", "megapick.errors", "megapick.console"}


def _imports(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.append(node.module)
            if node.module == "megapick":  # `from megapick import model` names a layer too
                out += [f"megapick.{a.name}" for a in node.names if a.name in RANK]
    return out


def _layer_of(path: Path) -> str | None:
    parts = path.relative_to(REPO / "megapick").parts
    return parts[0] if len(parts) > 1 else None


def _violations() -> list[str]:
    bad = []
    for path in sorted((REPO / "megapick").rglob("*.py")):
        layer = _layer_of(path)
        for name in _imports(path):
            where = f"{path.relative_to(REPO)} imports {name}"
            if name.split(".")[0] == "pybullet" and layer != "sim":
                bad.append(where + " (only megapick/sim/ may import pybullet)")
            if not name.startswith("megapick") or name in SHARED:
                continue
            target = name.split(".")[1]
            if target not in RANK:
                bad.append(where + " (a module outside the layers)")
            elif layer is None:
                bad.append(where + " (megapick/__init__, errors and console import no layer)")
            elif target != layer and RANK[target] >= RANK[layer]:
                bad.append(where + f" ({layer} may only import layers below it)")
    return bad


def test_every_module_of_megapick_lives_in_a_layer():
    top = sorted(p.name for p in (REPO / "megapick").glob("*.py"))
    assert top == ["__init__.py", "console.py", "errors.py"]
    assert sorted(p.name for p in (REPO / "megapick").iterdir() if p.is_dir() and p.name != "__pycache__") == sorted(
        [*RANK, "assets"]
    )


def test_imports_point_down_and_only_sim_imports_pybullet():
    assert _violations() == []


@pytest.mark.parametrize(
    ("layer", "source", "expected"),
    [
        ("model", "import pybullet\n", "only megapick/sim/ may import pybullet"),
        ("task", "from megapick.sim.cell import Cell\n", "task may only import layers below it"),
        ("model", "def f():\n    from megapick.task import grasps\n", "model may only import layers below it"),
        ("sim", "from megapick import task\n", "sim may only import layers below it"),
        ("run", "from megapick.eval.report import write_report\n", "run may only import layers below it"),
    ],
)
def test_the_layer_check_catches_an_upward_import(tmp_path, monkeypatch, layer, source, expected):
    fake = tmp_path / "megapick" / layer
    fake.mkdir(parents=True)
    (fake / "bad.py").write_text(source)
    monkeypatch.setattr(__import__(__name__, fromlist=["REPO"]), "REPO", tmp_path)
    assert any(expected in v for v in _violations())
