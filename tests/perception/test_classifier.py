"""The crop classifier: crop geometry, training on tiny synthetic crops, weights files, and the
shipped weights on ground-truth boxes of frames generated here with a fixed seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from perception.blocks import DEFAULT_CLASSIFIER, BlockPerception
from perception.classifier import (
    BlockClassifier,
    ClassifierConfig,
    ClassifierTrainConfig,
    CropNet,
    CropSet,
    crop_inputs,
    cut_crops,
    evaluate_crops,
    train_classifier,
)
from perception.errors import PerceptionError

CLASSES = ("low", "high")


def test_crop_centres_the_box_and_masks_it() -> None:
    cfg = ClassifierConfig(classes=CLASSES, crop=32, context=2.0, pad=0)
    rgb = np.zeros((100, 200, 3), np.uint8)
    height = np.zeros((100, 200), np.float32)
    height[40:60, 90:110] = 0.05  # a 20 px raised square
    height[0, 0] = np.nan
    x, s = crop_inputs(rgb, height, np.array([[90, 40, 110, 60]]), cfg)
    assert x.shape == (1, 5, 32, 32) and s.shape == (1, 3)
    # the crop spans 40 px: the square covers the middle half, height 1 unit (0.05 m / HEIGHT_SCALE)
    h = x[0, 3]
    assert h[16, 16] == pytest.approx(1.0, abs=1e-4)
    assert h[2, 2] == pytest.approx(0.0, abs=1e-4) and h[29, 29] == pytest.approx(0.0, abs=1e-4)
    raised = np.argwhere(h > 0.5)
    assert raised.min() >= 7 and raised.max() <= 24, raised
    mask = np.argwhere(x[0, 4] > 0.5)
    assert mask.min() == 8 and mask.max() == 23
    assert s[0, 0] == pytest.approx(np.log(20 / 60), abs=1e-6)
    # a box at the image's edge: the outside is zero, nothing raises
    x2, _ = crop_inputs(rgb, height, np.array([[-10, -10, 10, 10]]), cfg)
    assert np.isfinite(x2).all()
    assert crop_inputs(rgb, height, np.zeros((0, 4)), cfg)[0].shape == (0, 5, 32, 32)
    # an RGB-only classifier sees no height
    rgb_only = ClassifierConfig(classes=CLASSES, crop=32, context=2.0, pad=0, use_depth=False)
    assert not crop_inputs(rgb, height, np.array([[90, 40, 110, 60]]), rgb_only)[0][0, 3].any()


def test_crop_rejects_bad_input() -> None:
    cfg = ClassifierConfig(classes=CLASSES)
    with pytest.raises(PerceptionError, match="uint8"):
        crop_inputs(np.zeros((10, 10, 3)), np.zeros((10, 10)), np.zeros((0, 4)), cfg)
    with pytest.raises(PerceptionError, match="height"):
        crop_inputs(np.zeros((10, 10, 3), np.uint8), np.zeros((9, 10)), np.zeros((0, 4)), cfg)
    with pytest.raises(PerceptionError, match="crop"):
        ClassifierConfig(classes=CLASSES, crop=30)
    with pytest.raises(PerceptionError, match="empty"):
        ClassifierConfig(classes=())


def _synthetic(n: int, rng: np.random.Generator, cfg: ClassifierConfig) -> CropSet:
    """Noise frames with one raised square each: 'low' (2 cm) or 'high' (5 cm); face = class."""
    parts = []
    for _ in range(n):
        rgb = rng.integers(0, 255, (80, 80, 3), dtype=np.uint8)
        height = rng.normal(0, 0.004, (80, 80)).astype(np.float32)
        c = int(rng.integers(2))
        u, v = (int(a) for a in rng.integers(10, 50, 2))
        height[v : v + 20, u : u + 20] += 0.02 if c == 0 else 0.05
        parts.append(cut_crops(rgb, height, [(u, v, u + 20, v + 20)], [c], [c], cfg, rng, jitters=2))
    return CropSet.concat(parts)


def test_training_learns_a_separable_toy_problem() -> None:
    cfg = ClassifierConfig(classes=CLASSES, crop=24, width=8)
    rng = np.random.default_rng(0)
    train, val = _synthetic(60, rng, cfg), _synthetic(20, rng, cfg)
    untrained = evaluate_crops(BlockClassifier(CropNet(cfg)), val)
    res = train_classifier(train, cfg, ClassifierTrainConfig(epochs=12, batch=16, lr=5e-3, threads=1), validation=val)
    acc = evaluate_crops(res.classifier, val)
    assert acc["class_accuracy"] >= 0.9, (acc, untrained)
    assert acc["face_accuracy"] >= 0.9, acc
    assert len(res.history) == 12 and res.steps == 12 * (len(train) // 16)


def test_training_rejects_bad_crops() -> None:
    cfg = ClassifierConfig(classes=CLASSES, crop=24, width=8)
    empty = CropSet(
        np.zeros((0, 5, 24, 24), np.float16), np.zeros((0, 3), np.float32), np.zeros(0, int), np.zeros(0, int)
    )
    with pytest.raises(PerceptionError, match="no training crops"):
        train_classifier(empty, cfg, ClassifierTrainConfig(epochs=1))
    other = BlockClassifier(CropNet(ClassifierConfig(classes=CLASSES, crop=24, width=4)))
    ok = CropSet(np.zeros((2, 5, 24, 24), np.float16), np.zeros((2, 3), np.float32), np.zeros(2, int), np.zeros(2, int))
    with pytest.raises(PerceptionError, match="initial weights"):
        train_classifier(ok, cfg, ClassifierTrainConfig(epochs=1), init=other)
    wrong = CropSet(
        np.zeros((2, 5, 16, 16), np.float16), np.zeros((2, 3), np.float32), np.zeros(2, int), np.zeros(2, int)
    )
    with pytest.raises(PerceptionError, match="shape"):
        train_classifier(wrong, cfg, ClassifierTrainConfig(epochs=1))


def test_weights_round_trip_and_bad_files(tmp_path: Path) -> None:
    cfg = ClassifierConfig(classes=CLASSES, crop=24, width=8)
    torch.manual_seed(0)
    clf = BlockClassifier(CropNet(cfg))
    path = tmp_path / "c.pt"
    clf.save(path)
    back = BlockClassifier.load(path)
    assert back.config == cfg
    rgb = np.random.default_rng(1).integers(0, 255, (60, 60, 3), dtype=np.uint8)
    h = np.zeros((60, 60), np.float32)
    a = clf.predict(rgb, h, np.array([[10, 10, 30, 30]]))[0]
    b = back.predict(rgb, h, np.array([[10, 10, 30, 30]]))[0]
    assert np.allclose(a.class_probs, b.class_probs, atol=5e-3)  # float16 storage
    assert a.class_probs.sum() == pytest.approx(1.0) and a.face_probs.shape == (3,)
    with pytest.raises(PerceptionError, match="not found"):
        BlockClassifier.load(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(PerceptionError, match="bad.pt"):
        BlockClassifier.load(bad)


def test_block_perception_checks_the_classifier(tmp_path: Path) -> None:
    from megapick.model.catalog import CATALOG

    dims = {n: c.size for n, c in CATALOG.items()}
    with pytest.raises(PerceptionError, match="missing.pt"):
        BlockPerception(dims, classifier=tmp_path / "missing.pt")
    other = tmp_path / "other.pt"
    BlockClassifier(CropNet(ClassifierConfig(classes=CLASSES, width=8))).save(other)
    with pytest.raises(PerceptionError, match="knows classes"):
        BlockPerception(dims, classifier=other)
    with pytest.raises(PerceptionError, match="blend"):
        BlockPerception(dims, classifier=False, blend=1.5)
    assert BlockPerception(dims, classifier=False).classifier is None


@pytest.mark.slow
def test_shipped_classifier_on_true_boxes() -> None:
    """On ground-truth boxes of fresh frames the shipped classifier names class and face group."""
    from megapick.data.dataset import DatasetConfig, Generator, label_edges
    from perception.detector import height_map
    from perception.pose import FACE_GROUPS, face_group

    clf = BlockClassifier.load(DEFAULT_CLASSIFIER)
    n = ok_c = ok_f = 0
    with Generator(31339, DatasetConfig(min_blocks=4, max_blocks=8)) as gen:
        for i in range(4):
            s = gen.frame(i)
            keep = [b for b in s.blocks if b.box is not None and not b.heavily_occluded]
            preds = clf.predict(
                s.rgb, height_map(s.depth, s.camera, s.table_z), np.array([label_edges(b.box) for b in keep])
            )
            for b, p in zip(keep, preds, strict=True):
                n += 1
                ok_c += clf.config.classes[p.class_index] == b.cls
                ok_f += FACE_GROUPS[int(np.argmax(p.face_probs))] == face_group(b.resting)
    assert n >= 15
    assert ok_c / n >= CLASS_FLOOR, (ok_c, n)
    assert ok_f / n >= FACE_FLOOR, (ok_f, n)


CLASS_FLOOR = 0.85
FACE_FLOOR = 0.9  # validation crops (seed 1, last 50 frames): face 0.99, class 0.95


def test_learning_rate_schedule() -> None:
    from perception.schedule import warmup_cosine

    assert warmup_cosine(1.0, 0.0) == pytest.approx(0.1)
    assert warmup_cosine(1.0, 0.05) == pytest.approx(1.0)
    assert warmup_cosine(1.0, 1.0) == pytest.approx(0.05)
    lrs = [warmup_cosine(1.0, p) for p in np.linspace(0.05, 1.0, 50)]
    assert all(a >= b for a, b in zip(lrs, lrs[1:], strict=False))  # decays monotonically after warm-up
