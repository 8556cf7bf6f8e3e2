"""A run's video (``megapick run --video``): where it goes, what it holds, and that the KPIs never depend on it."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v3 as iio
import pytest

from megapick.errors import MegapickError
from megapick.model.scenario import SCENARIOS_DIR, load_scenario
from megapick.run.pipeline import run_scenario


def test_a_video_needs_an_output_folder() -> None:
    with pytest.raises(MegapickError, match="--out"):
        run_scenario(load_scenario(SCENARIOS_DIR / "assignment1.yaml"), video=True)


@pytest.mark.slow
def test_a_run_video_has_thirty_frames_per_simulated_second(tmp_path: Path) -> None:
    record = run_scenario(load_scenario(SCENARIOS_DIR / "assignment1.yaml"), out_dir=tmp_path, video=True)
    assert record.success
    assert record.extras["video"] == str(tmp_path / "run.mp4")
    frames = iio.imread(tmp_path / "run.mp4")
    assert frames.shape[1:] == (720, 1280, 3)
    assert abs(frames.shape[0] - 30.0 * record.sim_time_s) < 6  # from the first motion step to the end
    assert json.loads((tmp_path / "kpis.json").read_text())["success"]


@pytest.mark.slow
def test_a_video_that_cannot_be_written_loses_no_kpis(tmp_path: Path) -> None:
    (tmp_path / "run.mp4").mkdir()  # ffmpeg cannot write there
    record = run_scenario(load_scenario(SCENARIOS_DIR / "assignment1.yaml"), out_dir=tmp_path, video=True)
    assert record.success
    assert record.extras["video"] is None
    kpis = json.loads((tmp_path / "kpis.json").read_text())
    assert kpis["blocks_placed"] == kpis["blocks_total"] == 1
