"""``megapick train-segmenter``: train the crop segmenter (each detection's pixels) on generated datasets (CPU)."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from pathlib import Path

HELP = "train the crop segmenter that finds each detected block's pixels for the pose fit (CPU)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, action="append", required=True, help="dataset folder (repeat for several)")
    parser.add_argument("--out", type=Path, default=Path("perception/weights/segmenter.pt"), help="weights file")
    parser.add_argument("--val", type=int, default=50, help="frames held out at the end of the FIRST folder")
    parser.add_argument("--frames", type=int, default=0, help="train on only the first N training frames (0: all)")
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--crop", type=int, default=48, help="network input side (px)")
    parser.add_argument("--width", type=int, default=16, help="channels of the first stage")
    parser.add_argument("--jitters", type=int, default=2, help="jittered crops per labelled box")
    parser.add_argument("--min-visible", type=float, default=0.25, help="skip instances seen less than this")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=0.0, help="stop training after this many seconds")
    parser.add_argument("--init", type=Path, default=None, help="start from these weights (continue a training)")


def _crops(files, config, rng, jitters, min_visible, bar, label):
    from megapick.data.dataset import label_edges, load_sample
    from megapick.errors import MegapickError
    from perception.detector import height_map
    from perception.segmenter import MaskCropSet, cut_mask_crops

    parts = []
    task = bar.add_task(label, total=len(files))
    for f in files:
        s = load_sample(f)
        if s.segmentation is None:
            raise MegapickError(
                f"{f}: no instance masks ({Path(str(f)[: -len('.json')] + '_seg.png').name} missing); "
                "regenerate the folder with `megapick dataset`"
            )
        keep = [b for b in s.blocks if b.box is not None and b.visible_fraction >= min_visible]
        if keep:
            parts.append(
                cut_mask_crops(
                    s.rgb,
                    height_map(s.depth, s.camera, s.table_z),
                    [label_edges(b.box) for b in keep],
                    [s.segmentation == b.body for b in keep],
                    config,
                    rng,
                    jitters=jitters,
                )
            )
        bar.advance(task)
    return MaskCropSet.concat(parts)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from megapick.console import console, print_table, progress
    from megapick.data.training_runs import initialised_from, split_frames, training_record, write_training_record
    from perception.segmenter import (
        BlockSegmenter,
        SegmenterConfig,
        SegmenterTrainConfig,
        describe,
        train_segmenter,
    )

    train_files, val_files = split_frames(args.data, args.val, args.frames)
    config = SegmenterConfig(crop=args.crop, width=args.width)
    recipe = SegmenterTrainConfig(
        epochs=args.epochs,
        batch=args.batch,
        lr=args.lr,
        threads=args.threads,
        seed=args.seed,
        time_limit=args.time_limit,
    )
    rng = np.random.default_rng(args.seed)
    with progress() as bar:
        crops = _crops(train_files, config, rng, args.jitters, args.min_visible, bar, "cutting training crops")
        val = _crops(val_files, config, np.random.default_rng(args.seed + 1), 1, args.min_visible, bar, "validation")
        task = bar.add_task(f"training on {len(crops)} crops", total=None)
        init = BlockSegmenter.load(args.init) if args.init is not None else None
        result = train_segmenter(
            crops,
            config,
            recipe,
            on_step=lambda s, n: bar.update(task, completed=s, total=n),
            validation=val,
            init=init,
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result.segmenter.save(args.out)
    last = result.history[-1]
    record = training_record(
        "train-segmenter",
        args,
        data={
            "train_frames": len(train_files),
            "val_frames": len(val_files),
            "train_crops": len(crops),
            "val_crops": len(val),
        },
        network=("segmenter", asdict(config)),
        recipe=asdict(recipe) | {"jitters": args.jitters, "min_visible": args.min_visible},
        training=describe(result),
        initialised=initialised_from(args.init),
        validation={k: last[k] for k in ("mask_iou", "mask_iou_p5") if k in last},
    )
    where = write_training_record(args.out, record)
    print_table(
        f"training: {result.steps} steps, {result.seconds:.0f} s",
        ["epoch", "loss", "val mask IoU (mean)", "val mask IoU (5th pct)", "s"],
        [
            (h["epoch"], round(h["loss"], 4), h.get("mask_iou"), h.get("mask_iou_p5"), round(h["s"]))
            for h in result.history
        ],
    )
    console.print(where)
    return 0
