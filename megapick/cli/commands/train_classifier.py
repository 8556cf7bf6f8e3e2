"""``megapick train-classifier``: train the crop classifier (class + resting face) on generated datasets (CPU)."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

HELP = "train the crop classifier that re-checks each detection's class and face at full resolution (CPU)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, action="append", required=True, help="dataset folder (repeat for several)")
    parser.add_argument("--out", type=Path, default=Path("perception/weights/classifier.pt"), help="weights file")
    parser.add_argument("--val", type=int, default=50, help="frames held out at the end of the FIRST folder")
    parser.add_argument("--frames", type=int, default=0, help="train on only the first N training frames (0: all)")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--crop", type=int, default=48, help="network input side (px)")
    parser.add_argument("--width", type=int, default=16, help="channels of the first stage")
    parser.add_argument("--rgb-only", action="store_true", help="no height channel (for the RGB vs RGB-D study)")
    parser.add_argument("--jitters", type=int, default=3, help="jittered crops per labelled box")
    parser.add_argument("--min-visible", type=float, default=0.25, help="skip instances seen less than this")
    parser.add_argument(
        "--hidden-jitters",
        type=int,
        default=0,
        help="jittered crops per partly hidden box (visible fraction under --hidden-below; 0: --jitters)",
    )
    parser.add_argument("--hidden-below", type=float, default=0.75, help="visible fraction of a partly hidden box")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=0.0, help="stop training after this many seconds")
    parser.add_argument("--init", type=Path, default=None, help="start from these weights (continue a training)")


def _kept(blocks, config, min_visible, jitters, hidden_jitters, hidden_below):
    """The labelled boxes of one frame that get crops, as (boxes, crops per box) groups: ``jitters`` per
    box, ``hidden_jitters`` (when > 0) per box whose visible fraction is under ``hidden_below``."""
    keep = [b for b in blocks if b.box is not None and b.cls in config.classes and b.visible_fraction >= min_visible]
    if hidden_jitters <= 0:
        return [(keep, jitters)]
    return [
        ([b for b in keep if b.visible_fraction >= hidden_below], jitters),
        ([b for b in keep if b.visible_fraction < hidden_below], hidden_jitters),
    ]


def _count(files, config, min_visible, jitters, hidden_jitters, hidden_below) -> int:
    """How many crops :func:`_crops` cuts from ``files`` (from the labels alone: no image is read)."""
    from types import SimpleNamespace

    n = 0
    for f in files:
        blocks = [SimpleNamespace(**b) for b in json.loads(Path(f).read_text())["blocks"]]
        n += sum(len(bs) * k for bs, k in _kept(blocks, config, min_visible, jitters, hidden_jitters, hidden_below))
    return n


def _crops(files, config, rng, jitters, min_visible, bar, label, hidden_jitters=0, hidden_below=0.75):
    """Crops of the labelled boxes of ``files``: ``jitters`` per box, ``hidden_jitters`` (when > 0) per box
    whose visible fraction is under ``hidden_below`` (such boxes are where the classifier errs most).
    The crops are written into arrays allocated once for all of them (counted from the labels first), so
    the peak memory is that of the crops, not twice it."""
    from megapick.data.dataset import label_edges, load_sample, stud_direction
    from perception.classifier import CropSet, cut_crops
    from perception.detector import height_map
    from perception.errors import PerceptionError
    from perception.pose import FACE_GROUPS, face_group

    total = _count(files, config, min_visible, jitters, hidden_jitters, hidden_below)
    if total == 0:
        raise PerceptionError("no crops")
    out = CropSet.allocate(total, config.crop)
    at = 0
    task = bar.add_task(label, total=len(files))
    for f in files:
        s = load_sample(f)
        groups = _kept(s.blocks, config, min_visible, jitters, hidden_jitters, hidden_below)
        height = height_map(s.depth, s.camera, s.table_z) if any(bs for bs, _ in groups) else None
        for blocks, n in groups:
            if blocks:
                part = cut_crops(
                    s.rgb,
                    height,
                    [label_edges(b.box) for b in blocks],
                    [config.classes.index(b.cls) for b in blocks],
                    [FACE_GROUPS.index(face_group(b.resting)) for b in blocks],
                    config,
                    rng,
                    jitters=n,
                    up=[stud_direction(b, s.camera) for b in blocks],
                )
                at = out.put(at, part)
        bar.advance(task)
    if at != total:
        raise PerceptionError(f"{label}: counted {total} crops from the labels, cut {at}")
    return out


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from megapick.console import console, print_table, progress
    from megapick.data.training_runs import initialised_from, split_frames, training_record, write_training_record
    from megapick.model.catalog import CLASS_NAMES
    from perception.classifier import (
        BlockClassifier,
        ClassifierConfig,
        ClassifierTrainConfig,
        describe,
        train_classifier,
    )

    train_files, val_files = split_frames(args.data, args.val, args.frames)
    config = ClassifierConfig(classes=tuple(CLASS_NAMES), crop=args.crop, width=args.width, use_depth=not args.rgb_only)
    recipe = ClassifierTrainConfig(
        epochs=args.epochs,
        batch=args.batch,
        lr=args.lr,
        threads=args.threads,
        seed=args.seed,
        time_limit=args.time_limit,
    )
    rng = np.random.default_rng(args.seed)
    with progress() as bar:
        crops = _crops(
            train_files,
            config,
            rng,
            args.jitters,
            args.min_visible,
            bar,
            "cutting training crops",
            args.hidden_jitters,
            args.hidden_below,
        )
        val = _crops(val_files, config, np.random.default_rng(args.seed + 1), 1, args.min_visible, bar, "validation")
        task = bar.add_task(f"training on {len(crops)} crops", total=None)
        init = BlockClassifier.load(args.init) if args.init is not None else None
        result = train_classifier(
            crops,
            config,
            recipe,
            on_step=lambda s, n: bar.update(task, completed=s, total=n),
            validation=val,
            init=init,
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result.classifier.save(args.out)
    last = result.history[-1]
    record = training_record(
        "train-classifier",
        args,
        data={
            "train_frames": len(train_files),
            "val_frames": len(val_files),
            "train_crops": len(crops),
            "val_crops": len(val),
        },
        network=("classifier", asdict(config) | {"classes": list(config.classes)}),
        recipe=asdict(recipe)
        | {
            "jitters": args.jitters,
            "min_visible": args.min_visible,
            "hidden_jitters": args.hidden_jitters,
            "hidden_below": args.hidden_below,
        },
        training=describe(result),
        initialised=initialised_from(args.init),
        validation={k: last[k] for k in ("class_accuracy", "face_accuracy", "up_accuracy") if k in last},
    )
    where = write_training_record(args.out, record)
    print_table(
        f"training: {result.steps} steps, {result.seconds:.0f} s",
        ["epoch", "class loss", "face loss", "stud loss", "val class acc", "val face acc", "val stud dir acc"],
        [
            (
                h["epoch"],
                round(h["class"], 4),
                round(h["face"], 4),
                round(h["up"], 4),
                h.get("class_accuracy"),
                h.get("face_accuracy"),
                h.get("up_accuracy"),
            )
            for h in result.history
        ],
    )
    console.print(where)
    return 0
