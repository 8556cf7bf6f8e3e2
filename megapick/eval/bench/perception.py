"""``megapick bench perception``: the whole perception step on freshly generated held-out frames.

Frames come from :mod:`megapick.data.dataset` with a seed never used for training (default 9001), so
they are new scenes. For every frame ``BlockPerception.perceive`` runs on the RGB-D image; its
estimates are matched to the ground truth by box IoU >= 0.5.

Reported: mAP@0.5 (heavily occluded instances neither count as misses nor as false positives),
per-class precision/recall and a confusion matrix (image), class accuracy of matched blocks (upright
and any pose), position error (footprint centre on the table, horizontal), yaw error (of the whole
rotation, modulo the class's symmetry: pi, pi/2 for a square plain block, none for a chamfer or fillet;
of blocks with the right class and face), resting-face accuracy (upright / upside down /
on an x side / on a y end; the sign of a side is not distinguished), and the wall time of
``perceive`` per frame (detection, segmentation, classification and pose for all blocks; rendering not
counted), with its parts. Perception runs with the table top as its workspace, as in a scenario.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

HELP = "perception on fresh held-out frames: mAP@0.5, class accuracy, pose errors, latency"
HELD_OUT_SEED = 9001
TRAIN_SEEDS = (1, 2)  # seeds the shipped weights were trained on (see the records in perception/weights/)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=40, help="frames to generate and evaluate (default 40)")
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED, help=f"dataset seed (default {HELD_OUT_SEED})")
    parser.add_argument("--json", type=Path, default=None, help="write the figures as JSON here")
    parser.add_argument("--weights", type=Path, default=None, help="detector weights (default: the shipped ones)")
    parser.add_argument(
        "--classifier", type=Path, default=None, help="crop-classifier weights (default: the shipped ones)"
    )
    parser.add_argument("--no-classifier", action="store_true", help="the detector's classes and faces only")
    parser.add_argument(
        "--blend",
        type=float,
        default=None,
        help="weight of the classifier against the detector (default: perception's)",
    )
    parser.add_argument(
        "--segmenter", type=Path, default=None, help="crop-segmenter weights (default: the shipped ones)"
    )
    parser.add_argument("--no-segmenter", action="store_true", help="block pixels from the depth instead")
    parser.add_argument(
        "--detector-boxes", action="store_true", help="keep the detector's boxes (default: from the segmented pixels)"
    )
    parser.add_argument(
        "--one-core", action="store_true", help="fit the poses in this process only (default: with a worker process)"
    )
    parser.add_argument("--out", type=Path, default=Path("runs/bench-perception"), help="folder of the confusion image")
    parser.add_argument(
        "--compare-env",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="time the step only, in two processes, this environment and this one with NAME=VALUE (repeatable), "
        "frame by frame in turn",
    )


SQUARE_CLASSES = ("X1-Y1-Z2", "X2-Y2-Z2")  # on an x side or a y end they look the same


# visible-fraction bins of the class accuracy breakdown: (name, lower bound, upper bound). Below 0.4 an
# instance is heavily occluded and not scored; a block in full view reads 0.8-0.9 (the fraction is of
# the pixels of its bounding box's hull, which its outline does not fill), so the top bin is "all or
# nearly all in view"
VISIBILITY_BINS = (("0.4-0.6", 0.4, 0.6), ("0.6-0.75", 0.6, 0.75), ("0.75-1", 0.75, 1.01))


def face_key(resting: str, cls: str = "") -> str:
    """Resting pose up to the sign of a side: upright, upside_down, side_x, side_y (``side`` for the
    classes whose x and y sides are alike)."""
    if not resting.startswith("side"):
        return resting
    return "side" if cls in SQUARE_CLASSES else resting[:6]


def pose_yaw_error(cls_name: str, resting_est: str, yaw_est: float, resting_true: str, yaw_true: float) -> float:
    """Angle (rad) of the rotation between an estimated and the true pose of a block, modulo the class's
    symmetry about its own z axis (a half turn, a quarter turn for a square plain block, none for a
    chamfer or fillet): ``min_k angle(R_est Rz(k period) R_true^T)`` with ``R = Rz(yaw) @ resting
    rotation``. For the same resting pose it is the yaw error modulo the class's symmetry; a fillet
    turned the wrong way round counts, and so does a lying block mirrored (on the other side), which
    ``face_key`` does not tell apart.
    """
    from megapick.model.catalog import CATALOG
    from megapick.model.geometry import rot_z
    from megapick.task.grasps import yaw_symmetry

    cls = CATALOG[cls_name]
    period = yaw_symmetry(cls)
    R_est = rot_z(yaw_est) @ np.asarray(cls.resting_pose(resting_est).rotation, dtype=float)
    R_true = rot_z(yaw_true) @ np.asarray(cls.resting_pose(resting_true).rotation, dtype=float)
    best = math.pi
    for k in range(round(2 * math.pi / period)):
        M = R_est @ rot_z(k * period) @ R_true.T
        best = min(best, math.acos(float(np.clip((np.trace(M) - 1.0) / 2.0, -1.0, 1.0))))
    return best


def evaluate_files(detector: Any, files: Sequence[Path]) -> dict[str, Any]:
    """Detector-only validation on saved frames: mAP@0.5, recall, precision, class accuracy."""
    from megapick.data.dataset import label_edges, load_sample
    from perception.detector import MatchStats, height_map

    classes = detector.config.classes
    stats = MatchStats(classes)
    up_ok = up_n = any_ok = any_n = 0
    for fi, f in enumerate(files):
        s = load_sample(f)
        gts = [b for b in s.blocks if b.box is not None and b.cls in classes]
        h = height_map(s.depth, s.camera, s.table_z) if detector.config.use_depth else None
        dets = detector.detect(s.rgb, h)
        stats.add(
            fi,
            np.array([label_edges(b.box) for b in gts]).reshape(-1, 4),
            [classes.index(b.cls) for b in gts],
            [not b.heavily_occluded for b in gts],
            np.array([d.box for d in dets]).reshape(-1, 4),
            [classes.index(d.cls) for d in dets],
            [d.score for d in dets],
        )
        for _, gi, di in (m for m in stats.matches if m[0] == fi):
            g = gts[gi]
            if g.heavily_occluded:
                continue
            ok = dets[di].cls == g.cls
            any_ok += ok
            any_n += 1
            if g.resting == "upright":
                up_ok += ok
                up_n += 1
    conf = stats.confusion
    n_gt = int(conf.sum())
    return {
        "frames": len(files),
        "map50": round(stats.map50(), 4),
        "recall": round(float(conf[:, :-1].sum() / max(n_gt, 1)), 4),
        "class_accuracy_upright": round(up_ok / max(up_n, 1), 4),
        "class_accuracy_any": round(any_ok / max(any_n, 1), 4),
        "ap": {k: round(v, 4) for k, v in stats.average_precision().items()},
    }


def benchmark(
    frames: int,
    seed: int,
    weights: Path | None = None,
    out_dir: Path | None = None,
    classifier: Path | bool | None = None,
    blend: float | None = None,
    segmenter: Path | bool | None = None,
    mask_boxes: bool = True,
    two_cores: bool = True,
) -> dict[str, Any]:
    """Run the whole perception step on ``frames`` fresh frames of dataset ``seed`` (``classifier``,
    ``segmenter``: weights of the crop classifier / segmenter, None the shipped ones, False none)."""
    from megapick.console import progress
    from megapick.data.dataset import iter_samples, label_edges
    from megapick.model import workcell
    from megapick.model.catalog import CATALOG
    from perception.blocks import BlockPerception
    from perception.detector import MatchStats

    dims = {n: tuple(c.size) for n, c in CATALOG.items()}
    bp = BlockPerception(
        dims,
        weights,
        classifier=classifier,
        **({} if blend is None else {"blend": blend}),
        segmenter=segmenter,
        mask_boxes=mask_boxes,
        workspace=workcell.table_area(),
        two_cores=two_cores,
    )
    classes = bp.detector.config.classes
    stats = MatchStats(classes)
    seg_s, pose_s, worker_fits = [], [], []
    lat, cpu, det_s, cls_s, pos_err, yaw_err, face_ok = [], [], [], [], [], [], []
    up_ok = up_n = any_ok = any_n = 0
    by_vis = {name: {"upright": [0, 0], "any": [0, 0]} for name, _, _ in VISIBILITY_BINS}  # [correct, n]
    # the bar is drawn between frames (no refresh thread beside the timed step)
    with progress(auto_refresh=False) as bar:
        # all frames are rendered first: the renderer's worker threads must not run beside the timed step
        task = bar.add_task(f"rendering (seed {seed})", total=frames)
        samples = []
        for s in iter_samples(seed, frames):
            s.segmentation = None
            samples.append(s)
            bar.advance(task)
            bar.refresh()
        task = bar.add_task("perception", total=frames)
        for fi, s in enumerate(samples):
            gts = [b for b in s.blocks if b.box is not None]
            t0, c0 = time.perf_counter(), time.process_time()
            est = bp.perceive(s.rgb, s.depth, s.camera, s.table_z)
            lat.append(time.perf_counter() - t0)
            # the worker process's CPU time on this frame's fits counts too
            cpu.append(time.process_time() - c0 + bp.last_timing.get("pose_worker_cpu_s", 0.0))
            worker_fits.append(bp.last_timing.get("pose_worker_fits", 0.0) / max(bp.last_timing["detections"], 1.0))
            det_s.append(bp.last_timing.get("detect_s", 0.0))
            cls_s.append(bp.last_timing.get("classify_s", 0.0))
            seg_s.append(bp.last_timing.get("segment_s", 0.0))
            pose_s.append(bp.last_timing.get("pose_s", 0.0))
            stats.add(
                fi,
                np.array([label_edges(b.box) for b in gts]).reshape(-1, 4),
                [classes.index(b.cls) for b in gts],
                [not b.heavily_occluded for b in gts],
                np.array([e.box for e in est]).reshape(-1, 4),
                [classes.index(e.cls) for e in est],
                [e.score for e in est],
            )
            for _, gi, di in (m for m in stats.matches if m[0] == fi):
                g, e = gts[gi], est[di]
                if g.heavily_occluded:
                    continue
                ok = e.cls == g.cls
                any_ok += ok
                any_n += 1
                if g.resting == "upright":
                    up_ok += ok
                    up_n += 1
                for name, lo, hi in VISIBILITY_BINS:
                    if lo <= g.visible_fraction < hi:
                        for key in ("any", "upright") if g.resting == "upright" else ("any",):
                            by_vis[name][key][0] += ok
                            by_vis[name][key][1] += 1
                same_face = face_key(e.resting, g.cls) == face_key(g.resting, g.cls)
                face_ok.append(same_face)
                pos_err.append(float(np.linalg.norm(np.asarray(e.center[:2]) - np.asarray(g.center[:2]))))
                if ok and same_face:
                    yaw_err.append(math.degrees(pose_yaw_error(g.cls, e.resting, e.yaw, g.resting, g.yaw)))
            bar.advance(task)
            bar.refresh()
    conf = stats.confusion
    pr = stats.precision_recall()
    result = {
        "frames": frames,
        "seed": seed,
        "map50": round(stats.map50(), 4),
        "class_accuracy_upright": round(up_ok / max(up_n, 1), 4),
        "class_accuracy_any": round(any_ok / max(any_n, 1), 4),
        "class_accuracy_by_visibility": {
            name: {
                f"{key}_{what}": (round(c / n, 4) if n else None) if what == "accuracy" else n
                for key, (c, n) in v.items()
                for what in ("accuracy", "n")
            }
            for name, v in by_vis.items()
        },
        "position_error_median_m": round(float(np.median(pos_err)), 5) if pos_err else None,
        "position_error_p95_m": round(float(np.percentile(pos_err, 95)), 5) if pos_err else None,
        "yaw_error_median_deg": round(float(np.median(yaw_err)), 3) if yaw_err else None,
        "face_accuracy": round(float(np.mean(face_ok)), 4) if face_ok else None,
        "latency_median_ms": round(1000 * float(np.median(lat)), 2),
        "latency_p95_ms": round(1000 * float(np.percentile(lat, 95)), 2),
        "latency_max_ms": round(1000 * float(np.max(lat)), 2),
        "detector_latency_median_ms": round(1000 * float(np.median(det_s)), 2),
        "classifier_latency_median_ms": round(1000 * float(np.median(cls_s)), 2),
        "segmenter_latency_median_ms": round(1000 * float(np.median(seg_s)), 2),
        "pose_latency_median_ms": round(1000 * float(np.median(pose_s)), 2),
        "classifier": bp.classifier is not None,
        "blend": bp.blend,
        "segmenter": bp.segmenter is not None,
        "mask_boxes": bool(mask_boxes),
        "two_cores": bool(two_cores),
        "worker_fit_fraction": round(float(np.mean(worker_fits)), 3),
        "cpu_median_ms": round(1000 * float(np.median(cpu)), 2),
        "load_average": round(_load(), 2),
        "position_error_max_m": round(float(np.max(pos_err)), 5) if pos_err else None,
        "yaw_error_p95_deg": round(float(np.percentile(yaw_err, 95)), 3) if yaw_err else None,
        # turned the wrong way (a fillet's quarter or half turn, a lying block mirrored) or badly off
        "yaw_error_over_20deg_fraction": round(float(np.mean(np.asarray(yaw_err) > 20.0)), 4) if yaw_err else None,
        "recall": round(float(conf[:, :-1].sum() / max(int(conf.sum()), 1)), 4),
        "instances": int(conf.sum()),
        "per_class": {k: {"precision": round(p, 4), "recall": round(r, 4)} for k, (p, r) in pr.items()},
        "ap": {k: round(v, 4) for k, v in stats.average_precision().items()},
    }
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        result["confusion_image"] = str(_confusion_image(conf, classes, out_dir / "confusion.png"))
    result["confusion"] = conf.tolist()
    return result


def _load() -> float:
    import os

    try:
        return float(os.getloadavg()[0])
    except OSError:  # pragma: no cover - not on every platform
        return float("nan")


def _confusion_image(conf: np.ndarray, classes: Sequence[str], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 7))
    ax.imshow(conf, cmap="Blues")
    ax.set_xticks(range(len(classes) + 1), [*classes, "missed"], rotation=70, fontsize=7)
    ax.set_yticks(range(len(classes)), classes, fontsize=7)
    ax.set_xlabel("detected class")
    ax.set_ylabel("true class")
    for i in range(conf.shape[0]):
        for j in range(conf.shape[1]):
            if conf[i, j]:
                ax.text(j, i, str(conf[i, j]), ha="center", va="center", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    from megapick.console import console, print_table
    from megapick.errors import MegapickError

    if args.frames < 1:
        raise MegapickError(f"--frames must be at least 1, got {args.frames}")
    if args.seed in TRAIN_SEEDS:
        console.print(f"[yellow]warning:[/] seed {args.seed} was used for training; the figures are not held-out")
    if args.compare_env:
        return _run_compare(args)
    classifier = False if args.no_classifier else args.classifier
    segmenter = False if args.no_segmenter else args.segmenter
    r = benchmark(
        args.frames,
        args.seed,
        args.weights,
        args.out,
        classifier=classifier,
        blend=args.blend,
        segmenter=segmenter,
        mask_boxes=not args.detector_boxes,
        two_cores=not args.one_core,
    )
    print_table(
        f"perception: {args.frames} frames, seed {args.seed}, {r['instances']} instances",
        ["metric", "value", "target"],
        [
            ("mAP@0.5", r["map50"], ">= 0.95"),
            ("recall", r["recall"], ""),
            ("class accuracy, upright", r["class_accuracy_upright"], ">= 0.98"),
            ("class accuracy, any pose", r["class_accuracy_any"], ">= 0.95"),
            ("position error median (m)", r["position_error_median_m"], "<= 0.003"),
            ("position error p95 (m)", r["position_error_p95_m"], "<= 0.008"),
            ("position error max (m)", r["position_error_max_m"], ""),
            ("yaw error median (deg)", r["yaw_error_median_deg"], "<= 2"),
            ("yaw error p95 (deg)", r["yaw_error_p95_deg"], ""),
            ("yaw error over 20 deg (share)", r["yaw_error_over_20deg_fraction"], ""),
            ("resting face accuracy", r["face_accuracy"], ">= 0.98"),
            ("latency median (ms)", r["latency_median_ms"], "<= 100"),
            ("latency p95 (ms)", r["latency_p95_ms"], ""),
            ("latency max (ms)", r["latency_max_ms"], ""),
            ("  of which detector, median (ms)", r["detector_latency_median_ms"], ""),
            ("  of which crop classifier, median (ms)", r["classifier_latency_median_ms"], ""),
            ("  of which crop segmenter, median (ms)", r["segmenter_latency_median_ms"], ""),
            ("  of which pose fit, median (ms)", r["pose_latency_median_ms"], ""),
            ("  pose fits done by the worker process", r["worker_fit_fraction"], ""),
            ("CPU time per frame, median (ms)", r["cpu_median_ms"], ""),
            ("machine load average (1 min)", r["load_average"], ""),
        ],
    )
    print_table(
        "class accuracy by visible fraction (blocks partly hidden by others, the arm or a patch)",
        ["visible fraction", "upright", "n", "any pose", "n"],
        [
            (name, v["upright_accuracy"], v["upright_n"], v["any_accuracy"], v["any_n"])
            for name, v in r["class_accuracy_by_visibility"].items()
        ],
    )
    print_table(
        "per class",
        ["class", "AP@0.5", "precision", "recall"],
        [(k, r["ap"].get(k, float("nan")), v["precision"], v["recall"]) for k, v in r["per_class"].items()],
    )
    if "confusion_image" in r:
        console.print(f"confusion matrix: {r['confusion_image']}")
    _write_json(args.json, r)
    return 0


def _run_compare(args: argparse.Namespace) -> int:
    """``--compare-env``: the perception step's timing in two environments, frames interleaved."""
    from megapick.console import print_table, progress
    from megapick.eval.bench.env_compare import compare, parse_overrides

    overrides = parse_overrides(args.compare_env)
    with progress(auto_refresh=False) as bar:
        task = bar.add_task("perception, two processes in turn", total=args.frames)

        def step() -> None:
            bar.advance(task)
            bar.refresh()

        r = compare(args.frames, args.seed, overrides, two_cores=not args.one_core, on_frame=step)
    names = [k for k, v in r.items() if isinstance(v, dict) and "latency_median_ms" in v]
    rows = [
        (label, *(r[n][key] for n in names))
        for label, key in (
            ("latency median (ms)", "latency_median_ms"),
            ("latency p95 (ms)", "latency_p95_ms"),
            ("  detector, median (ms)", "detect_median_ms"),
            ("  crop segmenter, median (ms)", "segment_median_ms"),
            ("  crop classifier, median (ms)", "classify_median_ms"),
            ("  pose fit, median (ms)", "pose_median_ms"),
        )
    ]
    print_table(f"perception timing: {args.frames} frames of seed {args.seed}, in turn", ["", *names], rows)
    _write_json(args.json, r)
    return 0


def _write_json(path: Path | None, r: dict[str, Any]) -> None:
    """The figures as JSON in ``path`` (its folder made), if one was given."""
    from megapick.console import console

    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r, indent=1))
        console.print(f"wrote {path}")
