"""The README's library snippet runs as written (it is what a new user pastes first)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (REPO / "README.md").read_text(), flags=re.S)


def test_the_planning_snippet_runs(tmp_path: Path) -> None:
    snippets = [b for b in _python_blocks() if "from planning import" in b]
    assert len(snippets) == 1, "the README has one planning snippet"
    script = tmp_path / "snippet.py"
    script.write_text(snippets[0] + "\nassert plan.ok and timed.ok and q.shape == (6,)\n")
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
