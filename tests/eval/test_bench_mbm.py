"""``megapick bench mbm --suite DIR`` on a suite of a robot that is not a UR5 (a generated Panda suite)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from megapick.cli import main
from tests.planning.mbm_suite_maker import ARM, ROBOT, TOOL_FRAME, write_panda_suite


def test_bench_mbm_runs_a_panda_suite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("PLANNING_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "panda"
    written = write_panda_suite(folder)
    out = tmp_path / "mbm.json"
    assert main(["bench", "mbm", "--suite", str(folder), "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["robot"] == ROBOT and r["joints"] == list(ARM) and r["tool_frame"] == TOOL_FRAME
    entry = r["planners"]["rrtconnect"]
    assert entry["valid"] == entry["solved"] == len(written) and entry["recheck_failures"] == 0
    assert list(entry["scenes"]) == ["table_pick", "box_wall"]  # the suite's scenes, not the UR5's
    capsys.readouterr()
    assert main(["bench", "mbm", "--suite", str(folder), "--scenes", "cage"]) == 2
    err = capsys.readouterr()
    assert "unknown MBM scene(s) ['cage']" in err.out + err.err
