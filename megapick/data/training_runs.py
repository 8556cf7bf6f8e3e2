"""What the training commands (``train-detector``, ``train-classifier``, ``train-segmenter``) share: which
frames train and which validate, and the provenance written beside the weights (data seeds, the
command line that reproduces the run, the record of the weights a run continued from)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from megapick.errors import MegapickError


def split_frames(folders: list[Path], val: int, frames: int = 0) -> tuple[list[Path], list[Path]]:
    """(training, validation) frame files: the last ``val`` frames of the FIRST folder validate, the
    rest of it and every other folder train (only the first ``frames`` of them when ``frames`` > 0).

    Raises:
        MegapickError: the first folder has no more than ``val`` frames (names it).
    """
    from megapick.data.dataset import dataset_files

    files = [dataset_files(d) for d in folders]
    if len(files[0]) <= val:
        raise MegapickError(f"{len(files[0])} frames in {folders[0]}: need more than --val {val}")
    val_files = files[0][len(files[0]) - val :]
    train_files = files[0][: len(files[0]) - val] + [f for fs in files[1:] for f in fs]
    return (train_files[:frames] if frames else train_files), val_files


def data_seeds(folders: list[Path]) -> dict[str, int | None]:
    """Folder -> the dataset seed its ``index.json`` records (None without one)."""
    out = {}
    for d in folders:
        p = Path(d) / "index.json"
        out[str(d)] = json.loads(p.read_text()).get("seed") if p.is_file() else None
    return out


def command_line(name: str, args: argparse.Namespace) -> str:
    """The ``megapick NAME ...`` line that repeats a run (every option written out, ``--data`` repeated)."""
    parts = [f"megapick {name}"] + [f"--data {d}" for d in args.data]
    for k, v in vars(args).items():
        if k in ("_run", "debug", "command", "data") or v is None or v is False:
            continue
        parts.append(f"--{k.replace('_', '-')}" if v is True else f"--{k.replace('_', '-')} {v}")
    return " ".join(parts)


def initialised_from(init: Path | None) -> dict[str, Any] | None:
    """The record (``.json`` beside the weights) of the weights a run started from, if any."""
    if init is None or not Path(init).with_suffix(".json").is_file():
        return None
    return json.loads(Path(init).with_suffix(".json").read_text())


def training_record(
    name: str,
    args: argparse.Namespace,
    *,
    data: dict[str, Any],
    network: tuple[str, dict[str, Any]],
    recipe: dict[str, Any],
    training: dict[str, Any],
    initialised: dict[str, Any] | None,
    validation: dict[str, Any],
    **more: Any,
) -> dict[str, Any]:
    """The record written beside the weights of a ``megapick NAME`` training run (``args.out``, ``args.data``).

    Args:
        name: the sub-command (``"train-classifier"``, ...).
        args: its parsed arguments.
        data: frame and crop counts (after ``folders``, the data seeds).
        network: (key, settings) of the network, e.g. ``("classifier", asdict(config))``.
        recipe: the training settings.
        training: what the training did (steps, time, history).
        initialised: the record of the weights the run continued from, or ``None``.
        validation: the validation figures.
        more: further top-level entries, written last.
    """
    return {
        "weights": args.out.name,
        "created": time.strftime("%Y-%m-%d %H:%M:%S"),
        "data": {"folders": data_seeds(args.data), **data},
        network[0]: network[1],
        "recipe": recipe,
        "command": command_line(name, args),
        "training": training,
        "initialised_from": initialised,
        "validation": validation,
        **more,
    }


def write_training_record(out: Path, record: dict[str, Any]) -> str:
    """Write ``record`` beside the weights ``out`` (``.json``); the line that tells the user where both are."""
    out.with_suffix(".json").write_text(json.dumps(record, indent=1))
    return f"weights: {out} ({out.stat().st_size / 1e6:.2f} MB), record: {out.with_suffix('.json')}"
