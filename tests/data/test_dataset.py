"""Synthetic dataset: reproducible from the seed, labels consistent with the scene, files round-trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from megapick.data.dataset import DatasetConfig, Generator, _refuse_tracked, load_sample, save_sample
from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG


@pytest.fixture(scope="module")
def frames():
    with Generator(77, DatasetConfig(min_blocks=3, max_blocks=6)) as gen:
        a = gen.frame(0)
        b = gen.frame(1)
        a_again = gen.frame(0)
    return a, b, a_again


def test_reproducible_from_seed(frames) -> None:
    a, b, a_again = frames
    assert np.array_equal(a.rgb, a_again.rgb)
    assert np.array_equal(np.nan_to_num(a.depth), np.nan_to_num(a_again.depth))
    assert [x.cls for x in a.blocks] == [x.cls for x in a_again.blocks]
    assert not np.array_equal(a.rgb, b.rgb)  # another index is another scene


def test_labels_match_the_scene(frames) -> None:
    a, _, _ = frames
    assert 3 <= len(a.blocks) <= 6
    for lab in a.blocks:
        assert lab.cls in CATALOG
        assert lab.resting in {p.name for p in CATALOG[lab.cls].resting_poses}
        assert 0.0 <= lab.visible_fraction <= 1.0
        assert lab.heavily_occluded == (lab.visible_fraction < 0.4)
        if lab.box is None:
            continue
        u0, v0, u1, v1 = lab.box
        assert 0 <= u0 <= u1 < a.camera.width and 0 <= v0 <= v1 < a.camera.height
        # the footprint centre, lifted to mid-height, projects into (or next to) the visible box
        uv, _ = a.camera.project(np.array(lab.center) + [0, 0, 0.015])
        if lab.visible_fraction > 0.8:
            assert u0 - 4 <= uv[0, 0] <= u1 + 4 and v0 - 4 <= uv[0, 1] <= v1 + 4
        # the box pixels are the block's in the segmentation
        assert np.count_nonzero(a.segmentation[int(v0) : int(v1) + 1, int(u0) : int(u1) + 1] == lab.body) == (
            lab.visible_pixels
        )
    # colours vary: not every block wears its class colour
    assert any(tuple(lab.color) != tuple(CATALOG[lab.cls].color) for lab in a.blocks)


def test_files_round_trip(frames, tmp_path: Path) -> None:
    a, _, _ = frames
    save_sample(a, tmp_path)
    back = load_sample(tmp_path / "000000.json")
    assert np.array_equal(back.rgb, a.rgb)
    ok = np.isfinite(a.depth)
    assert np.array_equal(np.isfinite(back.depth), ok)
    assert np.abs(back.depth[ok] - a.depth[ok]).max() < 1e-4  # 0.1 mm quantisation
    assert back.blocks == a.blocks
    assert np.allclose(back.camera.T_world_cam, a.camera.T_world_cam)
    # instance masks: every block's pixels come back with its body id, nothing else does
    assert back.segmentation is not None and a.blocks
    for b in a.blocks:
        assert np.array_equal(back.segmentation == b.body, a.segmentation == b.body), b.cls
    bodies = [b.body for b in a.blocks]
    assert not np.isin(back.segmentation[~np.isin(a.segmentation, bodies)], bodies).any()


def test_refuses_a_tracked_folder_in_the_repo(repo: Path) -> None:
    with pytest.raises(MegapickError, match="inside the repository"):
        _refuse_tracked(repo / "perception" / "some-data")
    _refuse_tracked(repo / "runs" / "data")  # ignored by git: fine


def test_bad_config_raises() -> None:
    with pytest.raises(MegapickError, match="min_blocks"):
        DatasetConfig(min_blocks=5, max_blocks=2)
    with pytest.raises(MegapickError, match="patches"):
        DatasetConfig(patches=-1)


def test_stud_direction_labels(frames) -> None:
    """A lying block's label is a unit image direction that turns round with a half turn of the block;
    upright and upside-down blocks get none."""
    import dataclasses

    from megapick.data.dataset import stud_direction

    a = frames[0]
    base = a.blocks[0]
    for yaw in (0.0, 0.7, 2.0):
        up = dataclasses.replace(base, cls="X1-Y2-Z2", resting="upright", yaw=yaw)
        assert stud_direction(up, a.camera) == (0.0, 0.0)
        d1 = np.array(stud_direction(dataclasses.replace(up, resting="side_x_pos"), a.camera))
        d2 = np.array(stud_direction(dataclasses.replace(up, resting="side_x_pos", yaw=yaw + np.pi), a.camera))
        assert np.linalg.norm(d1) == pytest.approx(1.0, abs=1e-9)
        assert d1 @ d2 < -0.95, (yaw, d1, d2)


def test_training_crops_weight_partly_hidden_boxes(frames, tmp_path: Path) -> None:
    """`megapick train-classifier --hidden-jitters K`: a box seen less than --hidden-below gets K crops,
    the others --jitters; instances under --min-visible none; the default (0) gives every box --jitters."""
    from megapick.cli.commands.train_classifier import _crops
    from megapick.console import progress
    from megapick.model.catalog import CLASS_NAMES
    from perception.classifier import ClassifierConfig

    a = frames[0]
    save_sample(a, tmp_path)
    files = [tmp_path / "000000.json"]
    seen = sorted(b.visible_fraction for b in a.blocks if b.box is not None and b.visible_fraction >= 0.25)
    assert len(seen) >= 2
    below = (seen[0] + seen[-1]) / 2  # some boxes on each side
    hidden = sum(v < below for v in seen)
    assert 0 < hidden < len(seen)
    cfg = ClassifierConfig(classes=tuple(CLASS_NAMES))
    with progress() as bar:
        plain = _crops(files, cfg, np.random.default_rng(0), 2, 0.25, bar, "plain")
        weighted = _crops(files, cfg, np.random.default_rng(0), 2, 0.25, bar, "weighted", 5, below)
    assert len(plain) == 2 * len(seen)
    assert len(weighted) == 2 * (len(seen) - hidden) + 5 * hidden
    assert sorted(np.unique(weighted.classes)) == sorted(np.unique(plain.classes))


def test_training_crops_are_those_of_each_frame_in_order(frames, tmp_path: Path) -> None:
    """The crops written into the arrays allocated for all frames are each frame's own crops, in order
    (the same random jitter as cutting frame by frame), and a folder with nothing to crop is refused."""
    from megapick.cli.commands.train_classifier import _crops
    from megapick.console import progress
    from megapick.data.dataset import label_edges, load_sample, stud_direction
    from megapick.model.catalog import CLASS_NAMES
    from perception.classifier import ClassifierConfig, CropSet, cut_crops
    from perception.detector import height_map
    from perception.errors import PerceptionError
    from perception.pose import FACE_GROUPS, face_group

    files = []
    for i, f in enumerate(frames[:2]):
        d = tmp_path / f"f{i}"
        d.mkdir()
        save_sample(f, d)
        files.append(d / f"{f.index:06d}.json")
    cfg = ClassifierConfig(classes=tuple(CLASS_NAMES))
    with progress() as bar:
        got = _crops(files, cfg, np.random.default_rng(3), 2, 0.25, bar, "all")
    rng = np.random.default_rng(3)
    parts = []
    for f in files:
        s = load_sample(f)
        keep = [b for b in s.blocks if b.box is not None and b.visible_fraction >= 0.25]
        parts.append(
            cut_crops(
                s.rgb,
                height_map(s.depth, s.camera, s.table_z),
                [label_edges(b.box) for b in keep],
                [cfg.classes.index(b.cls) for b in keep],
                [FACE_GROUPS.index(face_group(b.resting)) for b in keep],
                cfg,
                rng,
                jitters=2,
                up=[stud_direction(b, s.camera) for b in keep],
            )
        )
    want = CropSet.concat(parts)
    assert len(got) == len(want) > 0
    for k in ("x", "scalars", "classes", "faces", "up"):
        np.testing.assert_array_equal(getattr(got, k), getattr(want, k))
    with progress() as bar, pytest.raises(PerceptionError, match="no crops"):
        _crops(files, cfg, np.random.default_rng(3), 2, 1.01, bar, "none")
