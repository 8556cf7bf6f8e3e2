"""Every script in examples/ runs to completion against this tree (they assert their own results)."""

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "examples").glob("*.py"))
TIMEOUT_S = 180  # s per example; each takes a few seconds on an idle core
MAX_PRINTED_LINES = 10  # examples print a short summary (pybullet's own banner included)


def test_examples_are_numbered_in_order() -> None:
    names = [p.name for p in EXAMPLES]
    assert len(names) >= 3, names
    assert all(re.fullmatch(r"\d\d_[a-z0-9_]+\.py", n) for n in names), names
    assert [int(n[:2]) for n in names] == list(range(1, len(names) + 1)), names


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_says_how_to_run_it_and_asserts_its_result(script: Path) -> None:
    tree = ast.parse(script.read_text(encoding="utf-8"))
    doc = ast.get_docstring(tree)
    assert doc and f"python examples/{script.name}" in doc, f"{script.name}: the docstring says how to run it"
    assert any(isinstance(node, ast.Assert) for node in ast.walk(tree)), f"{script.name} checks nothing"


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(script: Path) -> None:
    # The examples import megapick and planning from this tree, not from an installed copy.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=REPO, env=env, capture_output=True, text=True, timeout=TIMEOUT_S
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert 1 <= len(lines) <= MAX_PRINTED_LINES, proc.stdout
