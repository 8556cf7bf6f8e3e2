"""A compact single-stage block detector (CenterNet-style) in plain torch.

The network sees the colour image and, optionally, the height of every pixel above the table
(from the depth image, the camera model and the table plane), and predicts at stride 4:

- a heatmap per class (sigmoid; a peak at each block's box centre),
- the box size (log of width and height in output cells) and the sub-cell offset of the centre,
- the resting face group (``upright`` / ``upside_down`` / ``side``) as logits.

Peaks are extracted by 3x3 max-pooling (no NMS needed), so decoding is a few tensor operations.
The backbone is a small conv net (strides 2-4-8-16) with a two-step upsampling path back to
stride 4. Weights are saved with their config (:meth:`Detector.save`) and loaded with a clear
:class:`~perception.errors.PerceptionError` when the file is missing or corrupt.

Training (:func:`train`) runs on CPU on random crops; the ``megapick train-detector`` command
wraps it and records the recipe next to the weights.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from perception.errors import PerceptionError
from perception.network import TrainedNetwork, load_half_state, read_network
from perception.pose import Detection
from perception.schedule import warmup_cosine

log = logging.getLogger(__name__)

STRIDE = 4
FACE_GROUPS = ("upright", "upside_down", "side")
HEIGHT_SCALE = 0.05  # m per unit of the height channel
HEIGHT_CLIP = (-0.02, 0.16)  # m


@dataclass(frozen=True)
class DetectorConfig:
    """Architecture and input of the detector.

    Attributes:
        classes: class names, in heatmap channel order.
        use_depth: add the height-above-table channel to RGB.
        input_scale: the image is resized by this factor before the network (1.0 full, 0.5 half).
        width: channels of the first stage (later stages scale from it).
    """

    classes: tuple[str, ...]
    use_depth: bool = True
    input_scale: float = 0.5
    width: int = 16

    @property
    def in_channels(self) -> int:
        return 4 if self.use_depth else 3


def _cbr(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class _Res(nn.Module):
    def __init__(self, c: int) -> None:
        super().__init__()
        self.a = _cbr(c, c)
        self.b = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.b(self.a(x)))


class CenterNet(nn.Module):
    """Backbone + heads. Output: (B, C + 2 + 2 + 3, H/4, W/4)."""

    def __init__(self, config: DetectorConfig) -> None:
        super().__init__()
        w = config.width
        self.config = config
        self.s2 = _cbr(config.in_channels, w, 2)
        self.s4 = nn.Sequential(_cbr(w, int(w * 1.5), 2), _Res(int(w * 1.5)))
        c4 = int(w * 1.5)
        self.s8 = nn.Sequential(_cbr(c4, 2 * w, 2), _Res(2 * w))
        self.s16 = nn.Sequential(_cbr(2 * w, 4 * w, 2), _Res(4 * w), _Res(4 * w))
        self.lat8 = nn.Conv2d(2 * w, 2 * w, 1)
        self.top16 = nn.Conv2d(4 * w, 2 * w, 1)
        self.up8 = _cbr(2 * w, 2 * w)
        self.lat4 = nn.Conv2d(c4, c4, 1)
        self.top8 = nn.Conv2d(2 * w, c4, 1)
        self.up4 = _cbr(c4, c4)
        n_out = len(config.classes) + 2 + 2 + len(FACE_GROUPS)
        self.head = nn.Sequential(_cbr(c4, c4), nn.Conv2d(c4, n_out, 1))
        with torch.no_grad():
            self.head[-1].bias.zero_()
            self.head[-1].bias[: len(config.classes)] = -2.19  # prior 0.1

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f4 = self.s4(self.s2(x))
        f8 = self.s8(f4)
        f16 = self.s16(f8)
        p8 = self.up8(self.lat8(f8) + F.interpolate(self.top16(f16), size=f8.shape[-2:], mode="nearest"))
        p4 = self.up4(self.lat4(f4) + F.interpolate(self.top8(p8), size=f4.shape[-2:], mode="nearest"))
        return self.head(p4)


# --- input ------------------------------------------------------------------------------------
def height_map(depth: np.ndarray, camera: Any, table_z: float) -> np.ndarray:
    """Height above the table plane (m) of every pixel, (H, W) float32, NaN where no depth.

    Args:
        depth: (H, W) z-depth (m), NaN or <= 0 = no data.
        camera: ``perception.camera.CameraModel`` of the image.
        table_z: table plane height (m).
    """
    d = np.asarray(depth, dtype=np.float32)
    if d.shape != (camera.height, camera.width):
        raise PerceptionError(f"depth must have shape ({camera.height}, {camera.width}), got {d.shape}")
    R = np.asarray(camera.T_world_cam, dtype=np.float64)[:3, :3]
    t = np.asarray(camera.T_world_cam, dtype=np.float64)[:3, 3]
    xu = ((np.arange(camera.width) - camera.cx) / camera.fx).astype(np.float32)
    yv = ((np.arange(camera.height) - camera.cy) / camera.fy).astype(np.float32)
    a = np.float32(R[2, 0]) * xu[None, :] + np.float32(R[2, 1]) * yv[:, None] + np.float32(R[2, 2])
    with np.errstate(invalid="ignore"):
        h = d * a + np.float32(t[2] - table_z)
        h[~(d > 0)] = np.nan
    return h


def prepare_input(rgb: np.ndarray, height: np.ndarray | None, config: DetectorConfig) -> np.ndarray:
    """Network input (C, h, w) float32 from an RGB image (H, W, 3) uint8 and a height map (H, W) (m).

    The image is resized by ``config.input_scale`` (area interpolation); the height channel is
    clipped to ``HEIGHT_CLIP``, divided by ``HEIGHT_SCALE`` and 0 where there is no depth.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise PerceptionError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    H, W = rgb.shape[:2]
    s = config.input_scale
    size = (max(8, round(W * s)), max(8, round(H * s)))
    img = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA) if s != 1.0 else rgb
    out = np.empty((3 + int(config.use_depth), size[1], size[0]), np.float32)
    # ((x / 255) - 0.5) / 0.25, written channel by channel into the output
    for c in range(3):
        np.multiply(img[..., c], np.float32(4.0 / 255.0), out=out[c], casting="unsafe")
    out[:3] -= np.float32(2.0)
    if config.use_depth:
        if height is None or np.shape(height) != (H, W):
            raise PerceptionError(f"the detector needs a height map of shape ({H}, {W}), got {np.shape(height)}")
        h = np.asarray(height, dtype=np.float32)
        h = np.clip(h, *HEIGHT_CLIP)  # a copy (NaN stays NaN)
        h[np.isnan(h)] = 0.0
        h *= np.float32(1.0 / HEIGHT_SCALE)
        out[3] = cv2.resize(h, size, interpolation=cv2.INTER_AREA) if s != 1.0 else h
    return out


# --- decoding ---------------------------------------------------------------------------------
def decode(
    out: torch.Tensor, config: DetectorConfig, threshold: float = 0.3, max_det: int = 40
) -> list[list[Detection]]:
    """Network output (B, C+7, h, w) -> detections per image, boxes in input pixels of the
    *original* image (divided by ``input_scale``)."""
    C = len(config.classes)
    heat = torch.sigmoid(out[:, :C])
    size = out[:, C : C + 2]
    off = out[:, C + 2 : C + 4]
    face = torch.softmax(out[:, C + 4 :], dim=1)
    agn, _ = heat.max(dim=1)
    peak = agn == F.max_pool2d(agn[:, None], 3, 1, 1)[:, 0]
    scale = STRIDE / config.input_scale
    result = []
    for b in range(out.shape[0]):
        score = torch.where(peak[b], agn[b], torch.zeros_like(agn[b])).flatten()
        k = min(max_det, score.numel())
        vals, idx = torch.topk(score, k)
        keep = vals >= threshold
        vals, idx = vals[keep], idx[keep]
        w = agn.shape[-1]
        ys, xs = (idx // w), (idx % w)
        # every map at the peaks in one gather each: (channels, k)
        probs = heat[b][:, ys, xs].numpy().astype(float)
        probs = probs / np.maximum(probs.sum(axis=0, keepdims=True), 1e-9)
        faces = face[b][:, ys, xs].numpy().astype(float)
        offs = off[b][:, ys, xs].numpy().astype(float)
        sizes = np.exp(np.minimum(size[b][:, ys, xs].numpy().astype(float), 6.0)) * scale
        cxs = (xs.numpy() + offs[0]) * scale
        cys = (ys.numpy() + offs[1]) * scale
        dets = []
        for j, v in enumerate(vals.tolist()):
            cx, cy, bw, bh = float(cxs[j]), float(cys[j]), float(sizes[0, j]), float(sizes[1, j])
            dets.append(
                Detection(
                    box=(cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2),
                    cls=config.classes[int(np.argmax(probs[:, j]))],
                    score=float(v),
                    class_probs=probs[:, j].copy(),
                    face_probs=faces[:, j].copy(),
                )
            )
        result.append(dets)
    return result


# --- the detector -----------------------------------------------------------------------------
class Detector(TrainedNetwork):
    """A trained detector ready for inference.

    Args:
        model: the network (put in eval mode).
        threads: torch intra-op threads for inference (None: leave torch's setting).
        threshold: minimum peak score of a detection.
    """

    def __init__(self, model: CenterNet, threads: int | None = None, threshold: float = 0.3) -> None:
        super().__init__(model)
        self.threshold = threshold
        if threads is not None:
            torch.set_num_threads(int(threads))

    @classmethod
    def load(cls, path: str | Path, threads: int | None = None, threshold: float = 0.3) -> Detector:
        """Load weights saved by :meth:`save`.

        Raises:
            PerceptionError: the file is missing, unreadable, or not detector weights (names the path).
        """

        def build(blob: dict[str, Any]) -> CenterNet:
            cfg = blob["config"]
            config = DetectorConfig(
                classes=tuple(cfg["classes"]),
                use_depth=bool(cfg["use_depth"]),
                input_scale=float(cfg["input_scale"]),
                width=int(cfg["width"]),
            )
            return load_half_state(CenterNet(config), blob["state_dict"])

        model = read_network(path, "detector", build)
        return cls(model, threads=threads, threshold=threshold)

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> None:
        """Write the weights with their config (float16 storage to keep the file small)."""
        sd = self.half_state_dict()
        blob = {"config": asdict(self.config), "state_dict": sd, "extra": extra or {}}
        blob["config"]["classes"] = list(self.config.classes)
        torch.save(blob, Path(path))

    @torch.inference_mode()
    def detect(self, rgb: np.ndarray, height: np.ndarray | None) -> list[Detection]:
        """Detections in one image (boxes in its pixels).

        Args:
            rgb: (H, W, 3) uint8.
            height: (H, W) height above the table (m, NaN = no depth), see :func:`height_map`;
                may be None for an RGB-only detector.
        """
        x = torch.from_numpy(prepare_input(rgb, height, self.config))[None]
        h, w = x.shape[-2:]
        ph, pw = (-h) % 16, (-w) % 16
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph))
        out = self.inference_model()(x.float())
        return decode(out, self.config, self.threshold)[0]


# --- training ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrainConfig:
    """Recipe of :func:`train`.

    Attributes:
        epochs: passes over the frames (each pass draws ``crops_per_frame`` crops per frame).
        batch: crops per step.
        crop: crop side in network-input pixels (after ``input_scale``).
        crops_per_frame: crops drawn per frame and epoch.
        lr: AdamW learning rate (5 % warm-up, cosine decay to 5 %; by steps or by time_limit, whichever is
            further along).
        weight_decay: AdamW weight decay.
        min_visible: instances seen less than this fraction are ignored in the heatmap loss.
        threads: torch threads.
        seed: torch/numpy seed of the crops and the initial weights.
        time_limit: stop after this many seconds (0: no limit).
        snapshots: keep a copy of the weights after these many seconds (a budget curve).
    """

    epochs: int = 10
    batch: int = 16
    crop: int = 128
    crops_per_frame: int = 2
    lr: float = 3e-3
    weight_decay: float = 1e-4
    min_visible: float = 0.25
    threads: int = 2
    seed: int = 0
    time_limit: float = 0.0
    snapshots: tuple[float, ...] = ()


@dataclass
class TrainFrame:
    """One training frame prepared at the network's input scale.

    Attributes:
        x: (C, h, w) float16 network input.
        boxes: (k, 4) boxes in input pixels (u0, v0, u1, v1).
        classes: (k,) class indices; faces: (k,) face-group indices; visible: (k,) visible fractions.
    """

    x: np.ndarray
    boxes: np.ndarray
    classes: np.ndarray
    faces: np.ndarray
    visible: np.ndarray


def _gaussian_targets(
    frame_boxes: np.ndarray,
    classes: np.ndarray,
    faces: np.ndarray,
    visible: np.ndarray,
    h: int,
    w: int,
    C: int,
    min_visible: float,
) -> tuple[np.ndarray, ...]:
    """CenterNet targets for one crop (h, w in input pixels)."""
    oh, ow = h // STRIDE, w // STRIDE
    heat = np.zeros((C, oh, ow), np.float32)
    ignore = np.zeros((oh, ow), np.float32)
    reg = np.zeros((4, oh, ow), np.float32)
    face = np.full((oh, ow), -1, np.int64)
    regmask = np.zeros((oh, ow), np.float32)
    yy, xx = np.mgrid[0:oh, 0:ow].astype(np.float32)
    for (u0, v0, u1, v1), c, f, vis in zip(frame_boxes, classes, faces, visible, strict=True):
        cx, cy = (u0 + u1) / 2 / STRIDE, (v0 + v1) / 2 / STRIDE
        bw, bh = max(u1 - u0, 1.0) / STRIDE, max(v1 - v0, 1.0) / STRIDE
        ix, iy = int(cx), int(cy)
        if not (0 <= ix < ow and 0 <= iy < oh):
            continue
        sigma = max(0.6, 0.15 * math.sqrt(bw * bh))
        g = np.exp(-(((xx + 0.5) - cx) ** 2 + ((yy + 0.5) - cy) ** 2) / (2 * sigma**2))
        if vis < min_visible:
            ignore = np.maximum(ignore, (g > 0.1).astype(np.float32))
            continue
        g = g / max(g[iy, ix], 1e-6)
        heat[c] = np.maximum(heat[c], np.minimum(g, 0.99))  # only the centre cell is a positive
        heat[c, iy, ix] = 1.0
        reg[:, iy, ix] = (math.log(bw), math.log(bh), cx - ix, cy - iy)
        regmask[iy, ix] = 1.0
        face[iy, ix] = f
    ignore[heat.max(axis=0) >= 1.0] = 0.0
    return heat, ignore, reg, regmask, face


def focal_loss(logits: torch.Tensor, target: torch.Tensor, ignore: torch.Tensor) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss, normalised by the number of centres."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = (target >= 1.0).float()
    neg = (1.0 - pos) * (1.0 - ignore[:, None])
    pos_loss = torch.log(p) * (1 - p) ** 2 * pos
    neg_loss = torch.log(1 - p) * p**2 * (1 - target) ** 4 * neg
    n = pos.sum().clamp(min=1.0)
    return -(pos_loss.sum() + neg_loss.sum()) / n


def detection_loss(out: torch.Tensor, targets: Sequence[torch.Tensor], C: int) -> tuple[torch.Tensor, dict[str, float]]:
    heat, ignore, reg, regmask, face = targets
    l_heat = focal_loss(out[:, :C], heat, ignore)
    m = regmask[:, None]
    n = regmask.sum().clamp(min=1.0)
    l_size = (F.l1_loss(out[:, C : C + 2], reg[:, :2], reduction="none") * m).sum() / n
    l_off = (F.l1_loss(out[:, C + 2 : C + 4], reg[:, 2:], reduction="none") * m).sum() / n
    fl = out[:, C + 4 :].permute(0, 2, 3, 1).reshape(-1, len(FACE_GROUPS))
    ft = face.reshape(-1)
    l_face = F.cross_entropy(fl[ft >= 0], ft[ft >= 0]) if bool((ft >= 0).any()) else out.sum() * 0
    loss = l_heat + 0.1 * l_size + l_off + 0.5 * l_face
    parts = {"heat": l_heat, "size": l_size, "off": l_off, "face": l_face}
    return loss, {k: float(v.detach()) for k, v in parts.items()}


def _crop_batch(
    frames: Sequence[TrainFrame], picks: Sequence[int], crop: int, C: int, rng: np.random.Generator, min_visible: float
) -> tuple[torch.Tensor, list[torch.Tensor]]:
    xs, tg = [], [[] for _ in range(5)]
    for fi in picks:
        fr = frames[fi]
        _, h, w = fr.x.shape
        # centre the crop on a random block most of the time, else anywhere
        if len(fr.boxes) and rng.random() < 0.8:
            b = fr.boxes[int(rng.integers(len(fr.boxes)))]
            cu = (b[0] + b[2]) / 2 + rng.uniform(-crop / 3, crop / 3)
            cv = (b[1] + b[3]) / 2 + rng.uniform(-crop / 3, crop / 3)
        else:
            cu, cv = rng.uniform(0, w), rng.uniform(0, h)
        u0 = int(np.clip(round(cu - crop / 2), 0, max(0, w - crop)))
        v0 = int(np.clip(round(cv - crop / 2), 0, max(0, h - crop)))
        u0 -= u0 % STRIDE
        v0 -= v0 % STRIDE
        x = np.zeros((fr.x.shape[0], crop, crop), np.float32)
        part = fr.x[:, v0 : v0 + crop, u0 : u0 + crop].astype(np.float32)
        x[:, : part.shape[1], : part.shape[2]] = part
        boxes = fr.boxes - np.array([u0, v0, u0, v0], np.float32) if len(fr.boxes) else fr.boxes
        flip = rng.random() < 0.5
        if flip:
            x = x[:, :, ::-1].copy()
            if len(boxes):
                boxes = np.stack([crop - boxes[:, 2], boxes[:, 1], crop - boxes[:, 0], boxes[:, 3]], axis=1)
        # colour decorrelation: permute and scale the RGB channels
        x[:3] = x[list(rng.permutation(3))] * rng.uniform(0.8, 1.2) + rng.uniform(-0.3, 0.3)
        t = _gaussian_targets(boxes, fr.classes, fr.faces, fr.visible, crop, crop, C, min_visible)
        xs.append(x)
        for k in range(5):
            tg[k].append(t[k])
    return torch.from_numpy(np.stack(xs)), [torch.from_numpy(np.stack(a)) for a in tg]


@dataclass
class TrainResult:
    """What :func:`train` did: the detector, steps, seconds, the loss history (per 50 steps) and the
    snapshots ``(seconds, steps, Detector)`` taken along the way."""

    detector: Detector
    steps: int
    seconds: float
    history: list[dict[str, float]] = field(default_factory=list)
    snapshots: list[tuple[float, int, Detector]] = field(default_factory=list)


def train(
    frames: Sequence[TrainFrame],
    config: DetectorConfig,
    recipe: TrainConfig,
    on_step: Callable[[int, int, dict[str, float]], None] | None = None,
    init: Detector | None = None,
) -> TrainResult:
    """Train a detector on prepared frames (see :class:`TrainConfig`); ``init``: start from its weights.

    Raises:
        PerceptionError: no frames, or frames whose channel count does not match ``config``.
    """
    if not frames:
        raise PerceptionError("no training frames")
    if frames[0].x.shape[0] != config.in_channels:
        raise PerceptionError(f"frames have {frames[0].x.shape[0]} channels, the config needs {config.in_channels}")
    torch.manual_seed(recipe.seed)
    torch.set_num_threads(recipe.threads)
    rng = np.random.default_rng(recipe.seed)
    model = CenterNet(config)
    if init is not None:
        if init.config != config:
            raise PerceptionError(f"initial weights have config {init.config}, training asks for {config}")
        model.load_state_dict(
            {k: v.float() if v.is_floating_point() else v for k, v in init.model.state_dict().items()}
        )
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    per_epoch = max(1, len(frames) * recipe.crops_per_frame // recipe.batch)
    total = per_epoch * recipe.epochs
    C = len(config.classes)
    t0 = time.perf_counter()
    history: list[dict[str, float]] = []
    acc: dict[str, float] = {}
    step = 0
    pending = sorted(recipe.snapshots)
    snapshots: list[tuple[float, int, Detector]] = []
    model.train()
    for _epoch in range(recipe.epochs):
        order = rng.permutation(np.repeat(np.arange(len(frames)), recipe.crops_per_frame))
        for s in range(per_epoch):
            picks = order[s * recipe.batch : (s + 1) * recipe.batch]
            x, tg = _crop_batch(frames, picks, recipe.crop, C, rng, recipe.min_visible)
            progress = step / total
            if recipe.time_limit:
                progress = max(progress, (time.perf_counter() - t0) / recipe.time_limit)
            for g in opt.param_groups:
                g["lr"] = warmup_cosine(recipe.lr, min(progress, 1.0))
            out = model(x)
            loss, parts = detection_loss(out, tg, C)
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            for k, v in parts.items():
                acc[k] = acc.get(k, 0.0) + v
            if step % 50 == 0:
                history.append({k: v / 50 for k, v in acc.items()} | {"step": step, "s": time.perf_counter() - t0})
                acc = {}
            if on_step is not None:
                on_step(step, total, parts)
            elapsed = time.perf_counter() - t0
            if pending and elapsed >= pending[0]:
                snap = CenterNet(config)
                snap.load_state_dict(model.state_dict())
                snapshots.append((elapsed, step, Detector(snap)))
                pending.pop(0)
            if recipe.time_limit and time.perf_counter() - t0 > recipe.time_limit:
                break
        else:
            continue
        break
    model.eval()
    return TrainResult(Detector(model), step, time.perf_counter() - t0, history, snapshots)


# --- evaluation -------------------------------------------------------------------------------
def box_iou(a: Sequence[float], b: np.ndarray) -> np.ndarray:
    """IoU of one box (4,) with boxes (k, 4), all (u0, v0, u1, v1)."""
    b = np.asarray(b, dtype=float).reshape(-1, 4)
    iw = np.clip(np.minimum(a[2], b[:, 2]) - np.maximum(a[0], b[:, 0]), 0, None)
    ih = np.clip(np.minimum(a[3], b[:, 3]) - np.maximum(a[1], b[:, 1]), 0, None)
    inter = iw * ih
    ua = (a[2] - a[0]) * (a[3] - a[1]) + (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]) - inter
    return inter / np.maximum(ua, 1e-9)


@dataclass
class MatchStats:
    """Detections matched to ground truth over a set of frames (IoU >= ``iou``, class-agnostic).

    Attributes:
        scored: per class, list of (score, is_true_positive) of its detections (for AP).
        n_gt: per class, number of ground-truth instances that count (not heavily occluded).
        confusion: (C, C + 1) counts true class x detected class (last column: missed).
        matches: list of (frame index, gt index, detection index) of class-agnostic matches.
    """

    classes: tuple[str, ...]
    iou: float = 0.5
    scored: dict[int, list[tuple[float, bool]]] = field(default_factory=dict)
    n_gt: dict[int, int] = field(default_factory=dict)
    confusion: np.ndarray | None = None
    matches: list[tuple[int, int, int]] = field(default_factory=list)

    def __post_init__(self) -> None:
        C = len(self.classes)
        self.confusion = np.zeros((C, C + 1), np.int64)

    def add(
        self,
        frame: int,
        gt_boxes: np.ndarray,
        gt_classes: Sequence[int],
        gt_counts: Sequence[bool],
        det_boxes: np.ndarray,
        det_classes: Sequence[int],
        det_scores: Sequence[float],
    ) -> None:
        """Add one frame. ``gt_counts[i]`` False (heavily occluded): neither a miss nor a false positive."""
        gt_boxes = np.asarray(gt_boxes, float).reshape(-1, 4)
        det_boxes = np.asarray(det_boxes, float).reshape(-1, 4)
        order = np.argsort(-np.asarray(det_scores, float))
        # class-aware matching for AP
        used = np.zeros(len(gt_boxes), bool)
        for c in set(list(gt_classes) + list(det_classes)):
            gi = [i for i, g in enumerate(gt_classes) if g == c]
            self.n_gt[c] = self.n_gt.get(c, 0) + sum(bool(gt_counts[i]) for i in gi)
            taken = set()
            for d in order:
                if det_classes[d] != c:
                    continue
                best, bj = self.iou, -1
                if gi:
                    ious = box_iou(det_boxes[d], gt_boxes[gi])
                    for k in np.argsort(-ious):
                        if ious[k] >= best and gi[k] not in taken:
                            bj = gi[k]
                            break
                if bj >= 0:
                    taken.add(bj)
                    if gt_counts[bj]:
                        self.scored.setdefault(c, []).append((float(det_scores[d]), True))
                else:
                    self.scored.setdefault(c, []).append((float(det_scores[d]), False))
        # class-agnostic matching for the confusion matrix and pose errors
        taken_d: set[int] = set()
        for gi in range(len(gt_boxes)):
            ious = box_iou(gt_boxes[gi], det_boxes) if len(det_boxes) else np.zeros(0)
            cand = [(ious[d], d) for d in range(len(det_boxes)) if d not in taken_d and ious[d] >= self.iou]
            if cand:
                _, d = max(cand)
                taken_d.add(d)
                used[gi] = True
                self.matches.append((frame, gi, d))
                if gt_counts[gi]:
                    self.confusion[gt_classes[gi], det_classes[d]] += 1
            elif gt_counts[gi]:
                self.confusion[gt_classes[gi], -1] += 1

    def average_precision(self) -> dict[str, float]:
        """AP per class (all-point interpolation)."""
        out = {}
        for c, name in enumerate(self.classes):
            n = self.n_gt.get(c, 0)
            sc = sorted(self.scored.get(c, []), key=lambda t: -t[0])
            if n == 0:
                continue
            tp = np.cumsum([t for _, t in sc]) if sc else np.zeros(0)
            fp = np.cumsum([not t for _, t in sc]) if sc else np.zeros(0)
            rec = tp / n if len(tp) else np.zeros(0)
            prec = tp / np.maximum(tp + fp, 1) if len(tp) else np.zeros(0)
            mrec = np.concatenate([[0.0], rec, [1.0]])
            mpre = np.concatenate([[0.0], prec, [0.0]])
            for i in range(len(mpre) - 2, -1, -1):
                mpre[i] = max(mpre[i], mpre[i + 1])
            idx = np.nonzero(mrec[1:] != mrec[:-1])[0]
            out[name] = float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))
        return out

    def map50(self) -> float:
        ap = self.average_precision()
        return float(np.mean(list(ap.values()))) if ap else 0.0

    def precision_recall(self) -> dict[str, tuple[float, float]]:
        """Per class (precision, recall) at the detector's threshold."""
        out = {}
        for c, name in enumerate(self.classes):
            sc = self.scored.get(c, [])
            tp = sum(t for _, t in sc)
            n = self.n_gt.get(c, 0)
            out[name] = (tp / len(sc) if sc else float("nan"), tp / n if n else float("nan"))
        return out
