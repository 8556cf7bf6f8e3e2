"""The crop segmenter: crop geometry, training on a toy problem, weights files, the shipped weights on
fresh frames, and the pose fit on a segmenter's mask (``PoseEstimator.estimate(..., masks=)``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from perception.blocks import DEFAULT_SEGMENTER
from perception.camera import CameraModel
from perception.errors import PerceptionError
from perception.pose import FACE_GROUPS, MaskPatch, PoseEstimator, default_rest_shapes
from perception.segmenter import (
    BlockSegmenter,
    MaskCropSet,
    SegmenterConfig,
    SegmenterTrainConfig,
    SegNet,
    crop_masks,
    evaluate_mask_crops,
    train_segmenter,
    uncrop,
)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _paste(patch: MaskPatch, shape: tuple[int, int]) -> np.ndarray:
    return patch.window(0, 0, shape[1], shape[0])


def _rotated_rect(shape: tuple[int, int], centre: tuple[float, float], size: tuple[float, float], deg: float):
    m = np.zeros(shape, np.uint8)
    pts = cv2.boxPoints((centre, size, deg))
    cv2.fillConvexPoly(m, np.round(pts * 16).astype(np.int32), 1, lineType=cv2.LINE_AA, shift=4)
    return m > 0


@pytest.mark.parametrize(("size", "deg"), [((20.0, 34.0), 20.0), ((60.0, 90.0), -35.0), ((130.0, 70.0), 5.0)])
def test_crop_and_uncrop_round_trip(size: tuple[float, float], deg: float) -> None:
    """A mask seen through a box's crop and mapped back covers the same pixels (small blocks at full
    resolution, large ones shrunk by up to 3x); mapped back through another box it does not."""
    cfg = SegmenterConfig()
    shape = (300, 400)
    m = _rotated_rect(shape, (200.0, 150.0), size, deg)
    ys, xs = np.nonzero(m)
    box = np.array([xs.min(), ys.min(), xs.max() + 1.0, ys.max() + 1.0])
    crop = crop_masks(m, box[None], cfg)[0]
    assert crop.shape == (cfg.crop, cfg.crop) and crop.min() >= 0.0 and crop.max() <= 1.0
    back = _paste(uncrop(crop - 0.5, box, cfg, shape), shape)
    assert _iou(back, m) > 0.93
    moved = box + np.array([12.0, 0.0, 12.0, 0.0])  # the crop of another place
    wrong = _paste(uncrop(crop - 0.5, moved, cfg, shape), shape)
    assert _iou(wrong, m) < 0.85


def test_uncrop_clips_at_the_image_border() -> None:
    cfg = SegmenterConfig()
    patch = uncrop(np.full((cfg.crop, cfg.crop), 3.0, np.float32), (-10.0, -5.0, 20.0, 25.0), cfg, (100, 100))
    assert patch.u0 == 0 and patch.v0 == 0
    full = _paste(patch, (100, 100))
    assert full[0, 0] and full[20, 20] and not full[60, 60]


def test_config_is_checked() -> None:
    with pytest.raises(PerceptionError, match="multiple of 8"):
        SegmenterConfig(crop=50)
    with pytest.raises(PerceptionError, match="context"):
        SegmenterConfig(context=0.5)


def _toy(n: int, rng: np.random.Generator, cfg: SegmenterConfig) -> MaskCropSet:
    """Bright rotated rectangles (the target) beside a dim one (a neighbour) on a noisy background; the
    box-mask channel marks the target."""
    S = cfg.crop
    x = rng.normal(0.0, 0.3, (n, 5, S, S)).astype(np.float32)
    masks = np.zeros((n, S, S), np.float32)
    for i in range(n):
        c = rng.uniform(0.35 * S, 0.65 * S, 2)
        size = rng.uniform(0.25 * S, 0.5 * S, 2)
        t = _rotated_rect((S, S), tuple(c), tuple(size), float(rng.uniform(0, 180)))
        other = _rotated_rect((S, S), tuple(c + np.array([0.45 * S, 0.0])), tuple(size), 0.0) & ~t
        x[i, :3] += 2.5 * t + 1.2 * other
        x[i, 3] += 0.5 * (t | other)
        x[i, 4] = cv2.dilate(t.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        masks[i] = t
    return MaskCropSet(x.astype(np.float16), masks.astype(np.float16))


def test_training_learns_a_toy_problem() -> None:
    cfg = SegmenterConfig(crop=32, width=8)
    rng = np.random.default_rng(0)
    train, val = _toy(256, rng, cfg), _toy(64, rng, cfg)
    torch.manual_seed(1)
    untrained = evaluate_mask_crops(BlockSegmenter(SegNet(cfg)), val)
    res = train_segmenter(train, cfg, SegmenterTrainConfig(epochs=8, batch=32, lr=5e-3, threads=1), validation=val)
    assert res.steps == 8 * (256 // 32)
    assert len(res.history) == 8 and res.history[-1]["loss"] < res.history[0]["loss"]
    assert res.history[-1]["mask_iou"] > 0.85, res.history
    assert res.history[-1]["mask_iou"] > untrained["mask_iou"] + 0.2  # the figure is not trivially high


def test_training_rejects_bad_crops() -> None:
    cfg = SegmenterConfig(crop=32, width=8)
    with pytest.raises(PerceptionError, match="no training crops"):
        train_segmenter(
            MaskCropSet(np.zeros((0, 5, 32, 32), np.float16), np.zeros((0, 32, 32))), cfg, SegmenterTrainConfig()
        )
    bad = MaskCropSet(np.zeros((4, 5, 48, 48), np.float16), np.zeros((4, 48, 48), np.float16))
    with pytest.raises(PerceptionError, match="config needs"):
        train_segmenter(bad, cfg, SegmenterTrainConfig())
    other = BlockSegmenter(SegNet(SegmenterConfig(crop=32, width=4)))
    ok = _toy(8, np.random.default_rng(1), cfg)
    with pytest.raises(PerceptionError, match="initial weights"):
        train_segmenter(ok, cfg, SegmenterTrainConfig(epochs=1), init=other)


def test_weights_round_trip_and_bad_files(tmp_path: Path) -> None:
    cfg = SegmenterConfig(crop=32, width=8)
    seg = BlockSegmenter(SegNet(cfg))
    path = tmp_path / "seg.pt"
    seg.save(path)
    again = BlockSegmenter.load(path)
    assert again.config == cfg
    x = torch.randn(2, 5, 32, 32)
    with torch.inference_mode():
        a, b = seg.model(x), again.model(x)
    assert torch.allclose(a, b, atol=0.05)  # float16 storage
    with pytest.raises(PerceptionError, match="not found"):
        BlockSegmenter.load(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(PerceptionError, match="corrupt"):
        BlockSegmenter.load(junk)
    foreign = tmp_path / "foreign.pt"
    torch.save({"config": {}, "state_dict": {}}, foreign)  # e.g. another network's weights
    with pytest.raises(PerceptionError, match="kind"):
        BlockSegmenter.load(foreign)


def test_mask_patch_window() -> None:
    p = MaskPatch(10, 20, np.ones((5, 6), bool))
    w = p.window(8, 18, 20, 30)
    assert w.shape == (12, 12) and w.sum() == 30 and w[2, 2] and not w[1, 2] and w[6, 7] and not w[7, 8]
    assert not p.window(100, 100, 110, 110).any()


# --- the pose fit on a segmenter's mask --------------------------------------------------------
TABLE_Z = 0.87
DIMS = {"X1-Y2-Z2": (0.031, 0.063, 0.057), "X2-Y2-Z2": (0.063, 0.063, 0.057)}
NAMES = list(DIMS)


@dataclass
class _Det:
    box: tuple[float, float, float, float]
    cls: str
    score: float
    class_probs: np.ndarray
    face_probs: np.ndarray


def _scene(x: float, y: float, yaw: float, sigma: float, rng: np.random.Generator):
    """A far-end camera view of an upright 1x2 block: its exact silhouette (convex hull of the projected
    box) and a depth image (table plane; the block's top plane inside the silhouette) with noise."""
    R = np.array([[0.0, -0.4995, 0.8663], [-1.0, 0.0, 0.0], [0.0, -0.8663, -0.4995]])
    cam = CameraModel.from_fov(1920, 1080, 1.7633, CameraModel.pose(np.array([-0.40, 0.59, 1.40]), R))
    cam = cam.crop(640, 380, 1760, 900)
    X, Y, Z = DIMS["X1-Y2-Z2"]
    c, s = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    corners = np.array([[sx * X / 2, sy * Y / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0, Z)])
    uv, _ = cam.project(corners @ Rz.T + np.array([x, y, TABLE_Z]))
    mask = np.zeros((cam.height, cam.width), np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(uv * 16).astype(np.int32)), 1, shift=4)
    mask = mask > 0
    rays = cam.rays(cam.pixel_grid().reshape(-1, 2)) @ np.asarray(cam.T_world_cam)[:3, :3].T
    t = np.asarray(cam.T_world_cam)[:3, 3]
    plane = np.where(mask.ravel(), TABLE_Z + Z, TABLE_Z)
    depth = ((plane - t[2]) / rays[:, 2]).reshape(cam.height, cam.width)
    depth = depth + rng.normal(0.0, sigma, depth.shape)
    box = (uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max())
    det = _Det(box, "X1-Y2-Z2", 0.9, np.array([0.9, 0.1]), np.array([0.9, 0.05, 0.05]))
    assert FACE_GROUPS[0] == "upright"
    return cam, depth, mask, det


@pytest.mark.parametrize(("x", "y", "yaw"), [(0.95, 0.45, 0.4), (0.85, 0.70, -1.0)])
def test_pose_fit_on_a_given_mask(x: float, y: float, yaw: float) -> None:
    """With the block's true silhouette the fit is within 3 mm even where the depth is too noisy to tell
    the block from the table; a mask shifted by 6 px moves the estimate by more than that."""
    est = PoseEstimator(default_rest_shapes(DIMS, rests=("upright",)))
    cam, depth, mask, det = _scene(x, y, yaw, 0.02, np.random.default_rng(3))
    out = est.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth, masks=[MaskPatch(0, 0, mask)])
    assert out and out[0].ok and out[0].cls == "X1-Y2-Z2"
    assert np.linalg.norm(out[0].center[:2] - [x, y]) < 0.003
    shifted = np.roll(mask, 6, axis=1)
    out2 = est.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth, masks=[MaskPatch(0, 0, shifted)])
    assert out2 and out2[0].ok
    assert np.linalg.norm(out2[0].center[:2] - [x, y]) > 0.003


def test_masks_must_match_the_detections() -> None:
    est = PoseEstimator(default_rest_shapes(DIMS, rests=("upright",)))
    cam, depth, mask, det = _scene(0.9, 0.5, 0.0, 0.002, np.random.default_rng(0))
    with pytest.raises(PerceptionError, match="masks for"):
        est.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth, masks=[])
    out = est.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth, masks=[None])  # None: from the depth
    assert out and out[0].ok


# --- the shipped weights ----------------------------------------------------------------------
IOU_FLOOR = 0.85  # mean mask IoU on ground-truth boxes of fresh frames (validation: see segmenter.json)


@pytest.mark.slow
def test_shipped_segmenter_on_fresh_frames() -> None:
    from megapick.data.dataset import DatasetConfig, Generator, label_edges
    from perception.detector import height_map

    seg = BlockSegmenter.load(DEFAULT_SEGMENTER)
    ious, depth_ious = [], []
    with Generator(31340, DatasetConfig(min_blocks=4, max_blocks=8)) as gen:
        for i in range(3):
            s = gen.frame(i)
            h = height_map(s.depth, s.camera, s.table_z)
            keep = [b for b in s.blocks if b.box is not None and not b.heavily_occluded]
            boxes = np.array([label_edges(b.box) for b in keep])
            for b, p, box in zip(keep, seg.predict(s.rgb, h, boxes), boxes, strict=True):
                true = s.segmentation == b.body
                ious.append(_iou(_paste(p, true.shape), true))
                u0, v0, u1, v1 = (int(round(v)) for v in box)
                inbox = np.zeros_like(true)
                inbox[v0:v1, u0:u1] = True
                with np.errstate(invalid="ignore"):
                    depth_ious.append(_iou(inbox & (h > 0.008), true))
    assert len(ious) >= 12
    assert np.mean(ious) >= IOU_FLOOR, ious
    assert np.mean(ious) > np.mean(depth_ious)  # better than the above-table mask it replaces


def test_block_perception_options_are_checked(tmp_path: Path) -> None:
    from megapick.model.catalog import CATALOG
    from perception.blocks import BlockPerception

    dims = {n: tuple(c.size) for n, c in CATALOG.items()}
    with pytest.raises(PerceptionError, match="workspace"):
        BlockPerception(dims, classifier=False, segmenter=False, workspace=((1.0, 0.0), (0.0, 0.8)))
    with pytest.raises(PerceptionError, match="workspace"):
        BlockPerception(dims, classifier=False, segmenter=False, workspace=(0.0, 1.0))
    with pytest.raises(PerceptionError, match="weak_threshold"):
        BlockPerception(dims, classifier=False, segmenter=False, threshold=0.3, weak_threshold=0.4)
    with pytest.raises(PerceptionError, match="segmenter weights not found"):
        BlockPerception(dims, segmenter=tmp_path / "none.pt")
    bp = BlockPerception(dims, classifier=False, segmenter=False, workspace=((0.0, 1.0), (0.0, 0.8)))
    assert bp.segmenter is None
    assert bp._inside(np.array([0.5, 0.4, 0.87])) and not bp._inside(np.array([0.01, -0.03, 0.87]))


def test_mask_box_is_the_masks_bounding_box() -> None:
    from perception.blocks import _mask_box

    det = _Det((10.0, 10.0, 30.0, 30.0), "X1-Y2-Z2", 0.9, np.ones(2) / 2, np.ones(3) / 3)
    m = np.zeros((40, 40), bool)
    m[5:25, 8:20] = True
    assert _mask_box(det, MaskPatch(100, 50, m), 12).box == (108.0, 55.0, 120.0, 75.0)
    tiny = np.zeros((40, 40), bool)
    tiny[3, 3] = True
    assert _mask_box(det, MaskPatch(0, 0, tiny), 12).box == det.box  # too few pixels: the detector's box stays


@pytest.mark.slow
def test_train_segmenter_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The command trains on a generated folder and writes weights with their record; a folder without
    instance masks is refused with one message naming the file."""
    import json

    from megapick.cli import main
    from megapick.data.dataset import DatasetConfig, generate

    data = tmp_path / "data"
    generate(4, data, seed=5, config=DatasetConfig(min_blocks=2, max_blocks=4))
    out = tmp_path / "w" / "seg.pt"
    args = ["train-segmenter", "--data", str(data), "--val", "1", "--epochs", "1", "--width", "8", "--out", str(out)]
    assert main(args) == 0
    rec = json.loads(out.with_suffix(".json").read_text())
    assert rec["data"]["train_frames"] == 3 and rec["data"]["val_frames"] == 1
    assert rec["command"].startswith(f"megapick train-segmenter --data {data}") and "--width 8" in rec["command"]
    assert 0.0 <= rec["validation"]["mask_iou"] <= 1.0
    assert BlockSegmenter.load(out).config.width == 8
    for f in data.glob("*_seg.png"):
        f.unlink()
    capsys.readouterr()
    assert main(args) != 0
    err = capsys.readouterr()
    assert "no instance masks" in err.out + err.err and "000000.json" in err.out + err.err


def test_one_hypothesis_check_and_merge() -> None:
    """``max_hypotheses=1`` (the quick check of a weak detection) still finds a block that is there, and
    ``merge`` reduces two estimates of one block to the higher-scoring one."""
    import dataclasses

    from perception.pose import PoseConfig

    shapes = default_rest_shapes(DIMS, rests=("upright",))
    cam, depth, mask, det = _scene(0.9, 0.55, 0.7, 0.005, np.random.default_rng(4))
    quick = PoseEstimator(shapes, PoseConfig(max_hypotheses=1))
    (r,) = quick.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth, masks=[MaskPatch(0, 0, mask)])
    assert r.ok and r.iou > 0.9 and np.linalg.norm(r.center[:2] - [0.9, 0.55]) < 0.003
    weaker = dataclasses.replace(r, score=0.2)
    other = dataclasses.replace(r, score=0.5, center=r.center + np.array([0.1, 0.0, 0.0]))
    merged = quick.merge([weaker, r, other])
    assert len(merged) == 2 and {m.score for m in merged} == {r.score, 0.5}
