"""The block detector: decoding, training on tiny synthetic images, weights files, and the shipped
weights on frames generated here with a fixed seed (floors a few points under the benchmark)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from perception.blocks import BlockPerception
from perception.detector import (
    STRIDE,
    CenterNet,
    Detector,
    DetectorConfig,
    MatchStats,
    TrainConfig,
    TrainFrame,
    _gaussian_targets,
    decode,
    detection_loss,
    height_map,
    train,
)
from perception.errors import PerceptionError

CLASSES = ("square", "bar")


def synthetic_frames(n: int, rng: np.random.Generator) -> list[TrainFrame]:
    """Noise images with bright squares (class 0) and bars (class 1) raised above the 'table'."""
    out = []
    for _ in range(n):
        x = rng.normal(0, 0.3, (4, 96, 96)).astype(np.float32)
        boxes, classes = [], []
        for _k in range(int(rng.integers(1, 4))):
            c = int(rng.integers(2))
            w, h = (12, 12) if c == 0 else (28, 10)
            u, v = int(rng.integers(0, 96 - w)), int(rng.integers(0, 96 - h))
            x[:3, v : v + h, u : u + w] += 1.5
            x[3, v : v + h, u : u + w] = 1.0
            boxes.append((u, v, u + w, v + h))
            classes.append(c)
        out.append(
            TrainFrame(
                x=x.astype(np.float16),
                boxes=np.array(boxes, np.float32),
                classes=np.array(classes),
                faces=np.zeros(len(classes), np.int64),
                visible=np.ones(len(classes), np.float32),
            )
        )
    return out


def test_decode_finds_a_planted_peak() -> None:
    cfg = DetectorConfig(classes=CLASSES, input_scale=0.5)
    out = torch.full((1, len(CLASSES) + 7, 20, 30), -10.0)
    out[0, 1, 7, 11] = 5.0  # class "bar" at cell (x=11, y=7)
    out[0, 2, 7, 11] = math.log(6.0)  # width 6 cells
    out[0, 3, 7, 11] = math.log(2.0)  # height 2 cells
    out[0, 4:6, 7, 11] = 0.5  # centre offset
    out[0, 6 + 2, 7, 11] = 3.0  # face "side"
    (dets,) = decode(out, cfg, threshold=0.3)
    assert len(dets) == 1
    d = dets[0]
    assert d.cls == "bar" and d.score > 0.99
    scale = STRIDE / cfg.input_scale
    assert np.allclose(d.box, [(11.5 - 3) * scale, (7.5 - 1) * scale, (11.5 + 3) * scale, (7.5 + 1) * scale])
    assert np.argmax(d.face_probs) == 2


def test_targets_peak_at_box_centres() -> None:
    heat, ignore, reg, regmask, face = _gaussian_targets(
        np.array([[8.0, 8.0, 24.0, 16.0]]), np.array([1]), np.array([0]), np.array([1.0]), 64, 64, 2, 0.25
    )
    iy, ix = np.unravel_index(np.argmax(heat[1]), heat[1].shape)
    assert (ix, iy) == (4, 3) and heat[1, iy, ix] == 1.0 and heat[0].max() == 0.0
    assert np.count_nonzero(heat >= 1.0) == 1  # one positive cell, even when the centre lies on a cell edge
    assert regmask.sum() == 1 and np.isclose(math.exp(reg[0, iy, ix]), 16 / STRIDE)
    # an instance seen less than min_visible only masks its area out of the loss
    heat2, ignore2, *_ = _gaussian_targets(
        np.array([[8.0, 8.0, 24.0, 16.0]]), np.array([1]), np.array([0]), np.array([0.1]), 64, 64, 2, 0.25
    )
    assert heat2.max() == 0.0 and ignore2[iy, ix] == 1.0


def test_training_reduces_the_loss() -> None:
    rng = np.random.default_rng(0)
    frames = synthetic_frames(24, rng)
    cfg = DetectorConfig(classes=CLASSES, use_depth=True, input_scale=1.0, width=8)
    torch.manual_seed(0)
    model = CenterNet(cfg)
    from perception.detector import _crop_batch

    x, tg = _crop_batch(frames, list(range(8)), 64, 2, np.random.default_rng(1), 0.25)
    with torch.no_grad():
        before = float(detection_loss(model(x), tg, 2)[0])
    result = train(frames, cfg, TrainConfig(epochs=12, batch=8, crop=64, lr=5e-3, threads=1, seed=0))
    with torch.no_grad():
        after = float(detection_loss(result.detector.model(x), tg, 2)[0])
    assert result.steps == 12 * (24 * 2 // 8)
    assert after < 0.5 * before, (before, after)


def test_match_stats_map() -> None:
    st = MatchStats(CLASSES)
    gt = np.array([[0, 0, 10, 10], [20, 20, 40, 30]], float)
    st.add(0, gt, [0, 1], [True, True], np.array([[1, 0, 10, 10], [50, 50, 60, 60]]), [0, 1], [0.9, 0.8])
    ap = st.average_precision()
    assert ap["square"] == pytest.approx(1.0) and ap["bar"] == pytest.approx(0.0)
    assert st.confusion[1, -1] == 1  # the bar was missed


def test_missing_weights_raise(tmp_path: Path) -> None:
    missing = tmp_path / "nope.pt"
    with pytest.raises(PerceptionError, match="nope.pt"):
        Detector.load(missing)


def test_corrupt_weights_raise(tmp_path: Path) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"this is not a torch file" * 10)
    with pytest.raises(PerceptionError, match="bad.pt"):
        Detector.load(bad)
    wrong = tmp_path / "wrong.pt"
    torch.save({"config": {"classes": ["a"]}, "state_dict": {}}, wrong)
    with pytest.raises(PerceptionError, match="wrong.pt"):
        Detector.load(wrong)


def test_save_load_round_trip(tmp_path: Path) -> None:
    cfg = DetectorConfig(classes=CLASSES, width=8)
    det = Detector(CenterNet(cfg))
    det.save(tmp_path / "d.pt")
    back = Detector.load(tmp_path / "d.pt")
    assert back.config == cfg
    x = torch.randn(1, 4, 64, 64)
    with torch.no_grad():
        assert torch.allclose(det.model(x), back.model(x), atol=0.05)  # float16 storage


def test_height_map_of_the_table_plane() -> None:
    from perception.camera import CameraModel

    T = CameraModel.pose(np.array([0.0, 0.0, 1.0]), np.diag([1.0, -1.0, -1.0]))  # looking straight down
    cam = CameraModel.from_fov(40, 30, 1.0, T)
    depth = np.full((30, 40), 0.87, np.float32)
    depth[5, 5] = np.nan
    h = height_map(depth, cam, 0.13)
    assert np.nanmax(np.abs(h)) < 1e-5 and np.isnan(h[5, 5])


# --- the shipped weights on generated frames ----------------------------------------------------


@pytest.fixture(scope="module")
def perception_and_frames():
    from megapick.data.dataset import DatasetConfig, Generator
    from megapick.model.catalog import CATALOG
    from megapick.model.workcell import table_area

    # as the scenario runner and the benchmark use it: detections off the table top are dropped
    bp = BlockPerception({n: c.size for n, c in CATALOG.items()}, workspace=table_area())
    with Generator(31337, DatasetConfig(min_blocks=3, max_blocks=6)) as gen:
        frames = [gen.frame(i) for i in range(5)]
    with Generator(31338, DatasetConfig(min_blocks=0, max_blocks=0, patches=0)) as gen:
        empty = gen.frame(0)
    return bp, frames, empty


@pytest.mark.slow
def test_shipped_weights_find_the_blocks(perception_and_frames) -> None:
    from megapick.data.dataset import label_edges
    from perception.detector import box_iou

    bp, frames, _ = perception_and_frames
    n = found = right = 0
    for s in frames:
        est = bp.perceive(s.rgb, s.depth, s.camera, s.table_z)
        for g in s.blocks:
            if g.box is None or g.heavily_occluded:
                continue
            n += 1
            ious = box_iou(label_edges(g.box), np.array([e.box for e in est]).reshape(-1, 4)) if est else []
            if len(ious) and max(ious) >= 0.5:
                found += 1
                right += est[int(np.argmax(ious))].cls == g.cls
    assert n >= 12
    assert found / n >= RECALL_FLOOR, (found, n)
    assert right / max(found, 1) >= CLASS_FLOOR, (right, found)


@pytest.mark.slow
def test_empty_table_gives_no_detections(perception_and_frames) -> None:
    bp, _, empty = perception_and_frames
    assert empty.blocks == []
    assert bp.perceive(empty.rgb, empty.depth, empty.camera, empty.table_z) == []
    # without the table top, what the detector finds on an empty table is off it (the table's edge at y < 0,
    # the ledge, which stands on the table's first 15.5 cm of y)
    (x0, x1), (y0, y1) = bp.workspace
    bp.workspace = None
    try:
        off = bp.perceive(empty.rgb, empty.depth, empty.camera, empty.table_z)
    finally:
        bp.workspace = ((x0, x1), (y0, y1))
    assert all(not (x0 <= e.center[0] <= x1 and y0 <= e.center[1] <= y1) for e in off)


@pytest.mark.slow
def test_a_block_that_fits_poorly_is_not_reported(perception_and_frames, monkeypatch: pytest.MonkeyPatch) -> None:
    """A fit whose silhouette overlaps its pixels by less than ``min_fit_iou`` (a gripper finger hovering
    over the table was read as a lying 1x4, fit IoU 0.4-0.6) is not reported; with the floor at 0 it is."""
    import dataclasses

    bp, frames, _ = perception_and_frames
    s = frames[0]
    real_map = bp.fits.map
    first = []

    def poor_first(tasks):
        out = real_map(tasks)
        first.append(out[0])
        return [dataclasses.replace(out[0], iou=0.5), *out[1:]]

    monkeypatch.setattr(bp.fits, "map", poor_first)
    dropped = bp.perceive(s.rgb, s.depth, s.camera, s.table_z)
    monkeypatch.setattr(bp, "min_fit_iou", 0.0)
    kept = bp.perceive(s.rgb, s.depth, s.camera, s.table_z)
    assert first[0].ok and first[0].iou > 0.8

    def near(est):
        return [e for e in est if np.linalg.norm(e.center[:2] - first[0].center[:2]) < 0.01]

    assert len(near(kept)) == 1 and near(dropped) == [] and len(dropped) == len(kept) - 1


def test_block_perception_bad_weights(tmp_path: Path) -> None:
    with pytest.raises(PerceptionError, match="missing.pt"):
        BlockPerception({"X1-Y1-Z2": (0.031, 0.031, 0.057)}, tmp_path / "missing.pt")


RECALL_FLOOR = 0.85  # bench (seed 9001, 40 frames, with the crop classifier): recall 0.96
CLASS_FLOOR = 0.88  # bench: class accuracy 0.957 (any pose)


def test_train_detector_command_on_two_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The command trains on several generated folders (validation: the end of the first), writes weights
    with a record of the data seeds and the command line; too few frames for --val are refused."""
    import json

    from megapick.cli import main
    from megapick.data.dataset import DatasetConfig, generate

    a, b = tmp_path / "a", tmp_path / "b"
    generate(3, a, seed=5, config=DatasetConfig(min_blocks=2, max_blocks=3))
    generate(2, b, seed=6, config=DatasetConfig(min_blocks=2, max_blocks=3))
    out = tmp_path / "w" / "det.pt"
    common = ["--epochs", "1", "--width", "8", "--crop", "64", "--batch", "4", "--out", str(out)]
    assert main(["train-detector", "--data", str(a), "--data", str(b), "--val", "1", *common]) == 0
    rec = json.loads(out.with_suffix(".json").read_text())
    assert rec["data"]["folders"] == {str(a): 5, str(b): 6}
    assert rec["data"]["train_frames"] == 4 and rec["data"]["val_frames"] == 1
    assert rec["command"].startswith(f"megapick train-detector --data {a} --data {b}") and "--width 8" in rec["command"]
    assert Detector.load(out).config.width == 8
    capsys.readouterr()
    assert main(["train-detector", "--data", str(b), "--val", "2", *common]) != 0
    err = capsys.readouterr()
    assert "need more than --val 2" in err.out + err.err and str(b) in err.out + err.err
