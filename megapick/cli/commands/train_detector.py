"""``megapick train-detector``: train the block detector on a generated dataset (CPU)."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

HELP = "train the block detector on frames from `megapick dataset` (CPU; writes weights + a JSON recipe record)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        type=Path,
        action="append",
        required=True,
        help="dataset folder from `megapick dataset` (repeat for several)",
    )
    parser.add_argument("--out", type=Path, default=Path("perception/weights/detector.pt"), help="weights file")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument("--frames", type=int, default=0, help="train on only the first N frames (0: all)")
    parser.add_argument("--val", type=int, default=40, help="frames held out at the end of the FIRST folder")
    parser.add_argument("--scale", type=float, default=0.5, help="input scale of the sensor crop (1.0 full, 0.5 half)")
    parser.add_argument("--rgb-only", action="store_true", help="no height channel")
    parser.add_argument("--width", type=int, default=16, help="channels of the first stage")
    parser.add_argument("--crop", type=int, default=128, help="training crop side (network-input pixels)")
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--lr", type=float, default=3e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--init", type=Path, default=None, help="start from these weights (continue a training)")
    parser.add_argument("--time-limit", type=float, default=0.0, help="stop training after this many seconds")
    parser.add_argument(
        "--snapshots", type=str, default="", help="comma-separated seconds at which to evaluate a copy (budget curve)"
    )


def run(args: argparse.Namespace) -> int:
    from megapick.console import console, print_table, progress
    from megapick.data.dataset import class_shapes_record, load_sample, train_frame
    from megapick.data.training_runs import initialised_from, split_frames, training_record, write_training_record
    from megapick.model.catalog import CLASS_NAMES
    from perception.detector import Detector, DetectorConfig, TrainConfig, train

    # validation: always the last --val frames of the first folder, so runs compare on the same set
    train_files, val_files = split_frames(args.data, args.val, args.frames)
    config = DetectorConfig(
        classes=tuple(CLASS_NAMES), use_depth=not args.rgb_only, input_scale=args.scale, width=args.width
    )
    recipe = TrainConfig(
        epochs=args.epochs,
        batch=args.batch,
        crop=args.crop,
        lr=args.lr,
        threads=args.threads,
        seed=args.seed,
        time_limit=args.time_limit,
        snapshots=tuple(float(x) for x in args.snapshots.split(",") if x.strip()),
    )
    first = Path(args.data[0]) / "index.json"
    index = json.loads(first.read_text()) if first.is_file() else {}
    with progress() as bar:
        t = bar.add_task("loading frames", total=len(train_files))
        frames = []
        for f in train_files:
            frames.append(train_frame(load_sample(f), config))
            bar.advance(t)
        t = bar.add_task("training", total=None)
        init = Detector.load(args.init) if args.init is not None else None
        result = train(
            frames, config, recipe, on_step=lambda s, n, parts: bar.update(t, completed=s, total=n), init=init
        )
    del frames
    from megapick.eval.bench.perception import evaluate_files

    prev = initialised_from(args.init)
    previous = None
    if prev is not None:
        previous = {k: prev.get(k) for k in ("command", "training", "validation", "budget_curve", "initialised_from")}
    metrics = evaluate_files(result.detector, val_files)
    budget = []
    for secs, steps, det in result.snapshots:
        m = evaluate_files(det, val_files)
        budget.append({"seconds": round(secs, 1), "steps": steps} | {k: v for k, v in m.items() if k != "ap"})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result.detector.save(args.out)
    record = training_record(
        "train-detector",
        args,
        data={"config": index.get("config"), "train_frames": len(train_files), "val_frames": len(val_files)},
        network=("detector", asdict(config) | {"classes": list(config.classes)}),
        recipe=asdict(recipe),
        training={"steps": result.steps, "seconds": round(result.seconds, 1), "history": result.history[-5:]},
        initialised=previous,
        validation=metrics,
        budget_curve=budget,
        class_shapes=class_shapes_record(),
    )
    where = write_training_record(args.out, record)
    print_table(
        f"validation ({len(val_files)} frames)",
        ["metric", "value"],
        [(k, v) for k, v in metrics.items() if not isinstance(v, dict)],
    )
    console.print(where)
    return 0
