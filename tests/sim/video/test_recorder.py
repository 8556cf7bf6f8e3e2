"""The run video's recorder: frame size and count for a simulated duration, text and inset on the
frames, and what happens when the renderer cannot write the file."""

from __future__ import annotations

import math
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from megapick.errors import MegapickError
from megapick.model.scenario import SCENARIOS_DIR, load_scenario
from megapick.sim.cell import Cell
from megapick.sim.video import InsetBox, VideoRecorder
from megapick.sim.video.overlay import MARGIN, PANEL, inset_width

MAGENTA = (255, 0, 255)


@pytest.fixture(scope="module")
def cell():
    c = Cell.from_scenario(load_scenario(SCENARIOS_DIR / "assignment1.yaml"))
    yield c
    c.close()


def _run(cell: Cell, recorder: VideoRecorder, steps: int) -> tuple[float, float]:
    """Step the cell (arm moving) with the recorder's hook; returns the first and last sim time seen."""
    q0 = cell.arm_state()[0]
    times = []
    for i in range(steps):
        cell.command_arm(q0 + np.array([0.2, 0.1, 0.0, 0.0, 0.0, 0.0]) * i / steps, np.zeros(6))
        cell.step()
        recorder.on_step(cell)
        times.append(cell.sim_time)
    cell.reset_arm(q0)
    return times[0], times[-1]


def test_a_recording_has_one_frame_per_frame_time_at_the_default_size(cell: Cell, tmp_path: Path) -> None:
    recorder = VideoRecorder(cell, tmp_path / "run.mp4")
    t0, t1 = _run(cell, recorder, 60)  # 0.25 s at 240 Hz
    path = recorder.close()
    frames = iio.imread(path)
    expected = math.floor((t1 - t0) * 30.0 + 1e-6) + 1
    assert frames.shape == (expected, 720, 1280, 3)
    assert recorder.frames == expected
    assert frames[-1].std() > 20  # a picture, not a blank frame


def test_the_frame_count_follows_the_simulated_duration(cell: Cell, tmp_path: Path) -> None:
    recorder = VideoRecorder(cell, tmp_path / "run.mp4", fps=24.0, width=320, height=192)
    t0, t1 = _run(cell, recorder, 121)
    frames = iio.imread(recorder.close())
    assert frames.shape == (math.floor((t1 - t0) * 24.0 + 1e-6) + 1, 192, 320, 3)


def test_a_jump_in_simulated_time_repeats_the_frame(cell: Cell, tmp_path: Path) -> None:
    recorder = VideoRecorder(cell, tmp_path / "run.mp4", width=320, height=192)
    recorder.on_step(cell)
    cell.step(24)  # 0.1 s without the hook: three frame times pass
    recorder.on_step(cell)
    assert iio.imread(recorder.close()).shape[0] == 4


def test_frames_carry_the_caption_and_the_camera_inset(cell: Cell, tmp_path: Path) -> None:
    recorder = VideoRecorder(cell, tmp_path / "run.mp4", title="assignment1 | rrtconnect | oracle")
    camera = np.zeros((200, 400, 3), dtype=np.uint8)
    camera[:] = MAGENTA
    recorder.show_camera(camera, [InsetBox(box=(10, 20, 60, 80), label="X1-Y2-Z2", handled=True)], 0.1, "oracle")
    recorder.caption("X1-Y2-Z2#1", "X1-Y2-Z2", "transfer")
    _run(cell, recorder, 16)
    frame = iio.imread(recorder.close())[-1].astype(int)
    w = inset_width(1280)
    h = round(200 * w / 400)
    inset = frame[MARGIN + 40 : MARGIN + h, 1280 - MARGIN - w + 80 : 1280 - MARGIN - 10]  # below its title bar
    assert np.abs(inset.mean(axis=(0, 1)) - MAGENTA).max() < 25
    panel = frame[MARGIN + 2 : MARGIN + 110, MARGIN + 2 : MARGIN + 300]
    assert np.median(np.abs(panel - PANEL).max(axis=2)) < 20  # the dark panel
    assert (panel.min(axis=2) > 180).sum() > 200  # with light text on it


def test_bad_settings_are_refused(cell: Cell, tmp_path: Path) -> None:
    with pytest.raises(MegapickError, match="fps"):
        VideoRecorder(cell, tmp_path / "run.mp4", fps=0.0)
    with pytest.raises(MegapickError, match="multiples of 16"):
        VideoRecorder(cell, tmp_path / "run.mp4", width=1000, height=720)


def test_a_closed_recorder_takes_no_more_frames(cell: Cell, tmp_path: Path) -> None:
    recorder = VideoRecorder(cell, tmp_path / "run.mp4", width=320, height=192)
    recorder.add_frame(cell)
    assert recorder.close() == tmp_path / "run.mp4"
    assert recorder.close() == tmp_path / "run.mp4"  # closing again is harmless
    with pytest.raises(MegapickError, match="closed"):
        recorder.on_step(cell)


def test_a_file_that_cannot_be_written_fails_at_close_not_during_the_run(cell: Cell, tmp_path: Path) -> None:
    taken = tmp_path / "run.mp4"
    taken.mkdir()  # a folder where the file should go: ffmpeg cannot write it
    recorder = VideoRecorder(cell, taken, width=320, height=192)
    _run(cell, recorder, 48)
    recorder.caption("b", "X1-Y2-Z2", "approach")
    with pytest.raises(MegapickError, match="could not be written"):
        recorder.close()
    with pytest.raises(MegapickError, match="could not be written"):
        recorder.close()


def test_renderer_process_starts_without_trimesh(cell):
    """The renderer builds its cell from cached mesh files: trimesh (most of its start-up) is never imported."""
    import subprocess
    import sys

    from megapick.model.block_mesh import hull_files, mesh_file
    from megapick.model.catalog import CATALOG

    for blk in cell.blocks.values():  # the cache the run itself fills
        mesh_file(CATALOG[blk.placement.cls])
        hull_files(CATALOG[blk.placement.cls])
    code = (
        "import sys\n"
        "from megapick.model.scenario import SCENARIOS_DIR, load_scenario\n"
        "import megapick.sim.video.renderer\n"
        "from megapick.sim.cell import Cell\n"
        "c = Cell.from_scenario(load_scenario(SCENARIOS_DIR / 'assignment1.yaml'))\n"
        "assert c.blocks, 'no blocks'\n"
        "c.close()\n"
        "print('trimesh' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False", out.stdout
