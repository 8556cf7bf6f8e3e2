"""A second look at every detection: class and resting face from a full-resolution crop (torch).

The single-stage detector (:mod:`perception.detector`) runs at half resolution, where a block is
15-40 px across; it finds blocks reliably but mixes up classes of one size (a plain 1x2 block, its
chamfer and its twin-fillet variants) and upright from upside down. This classifier sees each
detected box again at the sensor's full resolution: a square crop around the box, resized to
``crop`` x ``crop`` pixels, with five channels (RGB, height above the table, and a mask of the
detection box so that a touching neighbour is not mistaken for the block) and three scalars (the
box's log width and height in pixels and its image row, which together carry the block's size in
metres). It predicts the class, the resting face group (``upright`` / ``upside_down`` / ``side``)
and, for a block lying on a side, which way its studs point: the image direction (unit 2-vector,
pixels) of the block's +z axis. The silhouette alone often cannot tell (the studs are a small bump
on a noisy mask), and a block fitted the wrong way round is off by the studs' height.

:class:`BlockClassifier` wraps a trained network for inference (a few milliseconds for all boxes of a
frame); :func:`train_classifier` trains one on crops cut from labelled frames (:func:`cut_crops`).
The pose step (:mod:`perception.pose`) still checks the class against the measured dimensions.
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

from perception.detector import FACE_GROUPS, HEIGHT_CLIP, HEIGHT_SCALE  # the same input encoding
from perception.errors import PerceptionError
from perception.network import TrainedNetwork, load_half_state, read_network
from perception.schedule import warmup_cosine

log = logging.getLogger(__name__)

N_SCALARS = 3  # box log width, log height, image row


@dataclass(frozen=True)
class ClassifierConfig:
    """Architecture and input of the crop classifier.

    Attributes:
        classes: class names, in output order.
        crop: side (px) of the network input; the crop is resized to it.
        context: the crop's side is ``context`` times the box's larger side (plus ``pad`` px).
        pad: pixels added to the crop side.
        width: channels of the first stage (later stages 2x, 4x, 6x).
        image_height: rows of the full-resolution image (normalises the row scalar).
        use_depth: feed the height channel (False: it is zero, an RGB-only classifier).
    """

    classes: tuple[str, ...]
    crop: int = 48
    context: float = 1.3
    pad: int = 6
    width: int = 16
    image_height: int = 556
    use_depth: bool = True

    def __post_init__(self) -> None:
        if not self.classes:
            raise PerceptionError("ClassifierConfig.classes is empty")
        if self.crop < 16 or self.crop % 8:
            raise PerceptionError(f"ClassifierConfig.crop must be a multiple of 8 and >= 16, got {self.crop}")
        if self.context < 1.0:
            raise PerceptionError(f"ClassifierConfig.context must be >= 1, got {self.context}")


def _cbr(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class CropNet(nn.Module):
    """Four conv stages (each halves the resolution), average + max pooling, an MLP head with the
    scalars. Output: (B, C + 3 + 2): class logits, face-group logits, stud direction (du, dv)."""

    def __init__(self, config: ClassifierConfig) -> None:
        super().__init__()
        w = config.width
        self.config = config
        self.features = nn.Sequential(
            _cbr(5, w),
            nn.MaxPool2d(2),
            _cbr(w, 2 * w),
            nn.MaxPool2d(2),
            _cbr(2 * w, 4 * w),
            _cbr(4 * w, 4 * w),
            nn.MaxPool2d(2),
            _cbr(4 * w, 6 * w),
        )
        self.head = nn.Sequential(
            nn.Linear(12 * w + N_SCALARS, 8 * w),
            nn.ReLU(inplace=True),
            nn.Dropout(0.2),
            nn.Linear(8 * w, len(config.classes) + len(FACE_GROUPS) + 2),
        )

    def forward(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        f = self.features(x)
        g = torch.cat([f.mean(dim=(2, 3)), f.amax(dim=(2, 3)), s], dim=1)
        return self.head(g)


# --- input ------------------------------------------------------------------------------------
def crop_geometry(box: Sequence[float], config: Any) -> tuple[float, float, float, float]:
    """Where the crop of a box lies: its centre ``(cu, cv)`` in image pixels, the scale ``k`` (crop
    pixels per image pixel) and its side in image pixels. A crop pixel ``(x, y)`` sees the image point
    ``(cu + (x - S / 2) / k, cv + (y - S / 2) / k)`` (S = ``config.crop``).

    Args:
        box: (u0, v0, u1, v1) in image pixels.
        config: anything with ``crop``, ``context`` and ``pad`` (a :class:`ClassifierConfig`).
    """
    u0, v0, u1, v1 = (float(b) for b in box)
    side = config.context * max(u1 - u0, v1 - v0, 1.0) + config.pad
    return (u0 + u1) / 2, (v0 + v1) / 2, config.crop / side, side


CROP_FIELDS = ("crop", "context", "pad", "image_height", "use_depth")  # the config fields crop_inputs reads


def crop_inputs(
    rgb: np.ndarray, height: np.ndarray, boxes: np.ndarray, config: ClassifierConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Network inputs of the boxes of one image.

    Args:
        rgb: (H, W, 3) uint8 full-resolution image.
        height: (H, W) height above the table (m), NaN = no depth.
        boxes: (n, 4) boxes (u0, v0, u1, v1) in pixels of ``rgb``.
        config: the classifier's config (or any config with its input fields: ``crop``, ``context``,
            ``pad``, ``use_depth``, ``image_height``).

    Returns:
        x (n, 5, crop, crop) float32 and scalars (n, 3) float32.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise PerceptionError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    H, W = rgb.shape[:2]
    if np.shape(height) != (H, W):
        raise PerceptionError(f"height must have shape ({H}, {W}), got {np.shape(height)}")
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    n, S = len(boxes), config.crop
    x = np.zeros((n, 5, S, S), np.float32)
    sc = np.zeros((n, N_SCALARS), np.float32)
    if n == 0:
        return x, sc
    for i, (u0, v0, u1, v1) in enumerate(boxes):
        bw, bh = max(u1 - u0, 1.0), max(v1 - v0, 1.0)
        cu, cv, k, side = crop_geometry((u0, v0, u1, v1), config)
        # only the square around the box is converted (outside the image: zeros)
        a0, b0 = int(math.floor(cu - side / 2)) - 2, int(math.floor(cv - side / 2)) - 2
        a1, b1 = int(math.ceil(cu + side / 2)) + 3, int(math.ceil(cv + side / 2)) + 3
        region = np.zeros((b1 - b0, a1 - a0, 4), np.float32)
        ca0, cb0, ca1, cb1 = max(a0, 0), max(b0, 0), min(a1, W), min(b1, H)
        if ca0 < ca1 and cb0 < cb1:
            part = region[cb0 - b0 : cb1 - b0, ca0 - a0 : ca1 - a0]
            part[..., :3] = (rgb[cb0:cb1, ca0:ca1].astype(np.float32) / 255.0 - 0.5) / 0.25
            if config.use_depth:
                hp = np.clip(height[cb0:cb1, ca0:ca1], *HEIGHT_CLIP)
                part[..., 3] = np.where(np.isfinite(hp), hp, 0.0) / HEIGHT_SCALE
        if k < 0.5:  # smooth before shrinking a large box (against aliasing)
            blur = 0.5 / k
            ks = int(2 * math.ceil(2 * blur) + 1)
            region = cv2.GaussianBlur(region, (ks, ks), blur)
        # affine map region -> crop (pixel centres), bilinear
        M = np.array([[k, 0.0, S / 2 - k * (cu - a0)], [0.0, k, S / 2 - k * (cv - b0)]])
        warped = cv2.warpAffine(region, M, (S, S), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        x[i, :4] = warped.transpose(2, 0, 1)
        mu, mv = int(round(S / 2 - k * bw / 2)), int(round(S / 2 - k * bh / 2))
        x[i, 4, max(0, mv) : min(S, S - mv), max(0, mu) : min(S, S - mu)] = 1.0
        sc[i] = (math.log(bw / 60.0), math.log(bh / 60.0), 2.0 * cv / config.image_height - 1.0)
    return x, sc


# --- inference --------------------------------------------------------------------------------
@dataclass(frozen=True)
class CropPrediction:
    """Class and face probabilities of one box: ``class_probs`` (C,) in config order, ``face_probs``
    (3,) in :data:`FACE_GROUPS` order, and ``up_dir`` (2,): the predicted image direction (du, dv) of
    the block's +z axis (meaningful for a block on a side; its length, up to 1, is the confidence)."""

    class_probs: np.ndarray
    face_probs: np.ndarray
    up_dir: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @property
    def class_index(self) -> int:
        return int(np.argmax(self.class_probs))


class BlockClassifier(TrainedNetwork):
    """A trained crop classifier.

    Args:
        model: the network (put in eval mode).
    """

    @classmethod
    def load(cls, path: str | Path) -> BlockClassifier:
        """Load weights saved by :meth:`save`.

        Raises:
            PerceptionError: the file is missing, unreadable, or not classifier weights (names the path).
        """

        def build(blob: dict[str, Any]) -> CropNet:
            cfg = dict(blob["config"])
            cfg["classes"] = tuple(cfg["classes"])
            return load_half_state(CropNet(ClassifierConfig(**cfg)), blob["state_dict"])

        return cls(read_network(path, "classifier", build))

    def save(self, path: str | Path) -> None:
        """Write the weights with their config (float16 storage)."""
        sd = self.half_state_dict()
        cfg = asdict(self.config) | {"classes": list(self.config.classes)}
        torch.save({"config": cfg, "state_dict": sd}, Path(path))

    def predict(self, rgb: np.ndarray, height: np.ndarray, boxes: np.ndarray) -> list[CropPrediction]:
        """Class and face probabilities of each box (n, 4) of one full-resolution image."""
        return self.predict_crops(*crop_inputs(rgb, height, boxes, self.config))

    @torch.inference_mode()
    def predict_crops(self, x: np.ndarray, s: np.ndarray) -> list[CropPrediction]:
        """:meth:`predict` on network inputs already cut (:func:`crop_inputs`: x (n, 5, S, S), s (n, 3))."""
        if len(x) == 0:
            return []
        out = self.inference_model()(torch.from_numpy(x), torch.from_numpy(s))
        C, G = len(self.config.classes), len(FACE_GROUPS)
        pc = torch.softmax(out[:, :C], dim=1).numpy().astype(float)
        pf = torch.softmax(out[:, C : C + G], dim=1).numpy().astype(float)
        up = torch.tanh(out[:, C + G : C + G + 2]).numpy().astype(float)
        return [CropPrediction(pc[i], pf[i], up[i]) for i in range(len(x))]


# --- training ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClassifierTrainConfig:
    """Recipe of :func:`train_classifier`.

    Attributes:
        epochs: passes over the crops.
        batch: crops per step.
        lr: AdamW learning rate (5 % warm-up, cosine decay to 5 %).
        weight_decay: AdamW weight decay.
        face_weight: weight of the face loss against the class loss.
        up_weight: weight of the stud-direction loss (1 - cosine, blocks on a side only).
        label_smoothing: of both cross-entropies.
        threads: torch threads.
        seed: of the weights' initialisation and the batches.
        time_limit: stop after this many seconds (0: no limit).
    """

    epochs: int = 30
    batch: int = 128
    lr: float = 2e-3
    weight_decay: float = 5e-4
    face_weight: float = 0.5
    up_weight: float = 0.5
    label_smoothing: float = 0.05
    threads: int = 2
    seed: int = 0
    time_limit: float = 0.0


@dataclass
class CropSet:
    """Labelled crops: x (n, 5, S, S) float16, scalars (n, 3), classes (n,), faces (n,), up (n, 2) the
    unit image direction of the block's +z axis (zeros where it does not apply: upright, upside down)."""

    x: np.ndarray
    scalars: np.ndarray
    classes: np.ndarray
    faces: np.ndarray
    up: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.up is None:
            self.up = np.zeros((len(self.classes), 2), np.float32)

    def __len__(self) -> int:
        return len(self.classes)

    FIELDS = ("x", "scalars", "classes", "faces", "up")

    @staticmethod
    def concat(parts: Sequence[CropSet]) -> CropSet:
        if not parts:
            raise PerceptionError("no crops")
        return CropSet(*(np.concatenate([getattr(p, k) for p in parts]) for k in CropSet.FIELDS))

    @staticmethod
    def allocate(n: int, crop: int) -> CropSet:
        """``n`` zero crops of side ``crop``, to be filled with :meth:`put` (no concatenation at the end)."""
        return CropSet(
            np.zeros((n, 5, crop, crop), np.float16),
            np.zeros((n, N_SCALARS), np.float32),
            np.zeros(n, np.int64),
            np.zeros(n, np.int64),
            np.zeros((n, 2), np.float32),
        )

    def put(self, at: int, part: CropSet) -> int:
        """Write ``part`` into rows ``at ..``; returns the row after it."""
        for k in CropSet.FIELDS:
            getattr(self, k)[at : at + len(part)] = getattr(part, k)
        return at + len(part)


def cut_crops(
    rgb: np.ndarray,
    height: np.ndarray,
    boxes: np.ndarray,
    classes: Sequence[int],
    faces: Sequence[int],
    config: ClassifierConfig,
    rng: np.random.Generator,
    jitters: int = 3,
    shift: float = 0.12,
    scale: float = 0.15,
    up: np.ndarray | None = None,
) -> CropSet:
    """Training crops of the labelled boxes of one frame, each ``jitters`` times with the box moved by
    up to ``shift`` of its size and scaled by up to ``scale`` (as a detector's box would be off);
    ``up`` (n, 2): the boxes' stud-direction labels (zeros: none)."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    up = np.zeros((len(boxes), 2)) if up is None else np.asarray(up, dtype=float).reshape(-1, 2)
    jb, jc, jf, ju = [], [], [], []
    for b, c, f, d in zip(boxes, classes, faces, up, strict=True):
        w, h = b[2] - b[0], b[3] - b[1]
        for _ in range(jitters):
            du, dv = rng.uniform(-shift, shift, 2) * (w, h)
            sw, sh = np.exp(rng.uniform(-scale, scale, 2))
            cu, cv = (b[0] + b[2]) / 2 + du, (b[1] + b[3]) / 2 + dv
            jb.append((cu - sw * w / 2, cv - sh * h / 2, cu + sw * w / 2, cv + sh * h / 2))
            jc.append(c)
            jf.append(f)
            ju.append(d)
    x, s = crop_inputs(rgb, height, np.array(jb).reshape(-1, 4), config)
    u = np.array(ju, np.float32).reshape(-1, 2)
    return CropSet(x.astype(np.float16), s, np.array(jc, np.int64), np.array(jf, np.int64), u)


def _augment(
    x: torch.Tensor, s: torch.Tensor, up: torch.Tensor, gen: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Left-right flips (every block is mirror-symmetric, so class and face are kept; the stud
    direction's du changes sign), colour channel permutation and gain/offset, height noise."""
    B = x.shape[0]
    flip = torch.rand(B, generator=gen) < 0.5
    x = torch.where(flip[:, None, None, None], x.flip(3), x)
    up = torch.where(flip[:, None], up * torch.tensor([-1.0, 1.0]), up)
    return jitter_channels(x, gen), s, up


def jitter_channels(x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Colour channel permutation and gain/offset, height noise of crop inputs (B, 5, S, S)."""
    B = x.shape[0]
    perm = torch.randperm(3, generator=gen)
    rgb = x[:, perm] * (0.8 + 0.4 * torch.rand(B, 1, 1, 1, generator=gen)) + 0.6 * (
        torch.rand(B, 1, 1, 1, generator=gen) - 0.5
    )
    hgt = x[:, 3:4] + 0.02 * torch.randn(x[:, 3:4].shape, generator=gen)
    return torch.cat([rgb, hgt, x[:, 4:5]], dim=1)


def _up_loss(raw: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """1 - cosine between tanh(raw) and the unit target, plus the squared error (so the length learns
    the confidence), over the rows with a target (non-zero)."""
    has = target.abs().sum(dim=1) > 0
    if not bool(has.any()):
        return raw.sum() * 0.0
    pred = torch.tanh(raw[has])
    t = target[has]
    cos = (pred * t).sum(dim=1) / (pred.norm(dim=1) + 1e-6)
    return (1.0 - cos).mean() + ((pred - t) ** 2).sum(dim=1).mean()


@dataclass
class ClassifierTrainResult:
    """The trained classifier, the steps and seconds spent and the loss history (per epoch)."""

    classifier: BlockClassifier
    steps: int
    seconds: float
    history: list[dict[str, float]] = field(default_factory=list)


def train_classifier(
    crops: CropSet,
    config: ClassifierConfig,
    recipe: ClassifierTrainConfig,
    on_step: Callable[[int, int], None] | None = None,
    validation: CropSet | None = None,
    init: BlockClassifier | None = None,
) -> ClassifierTrainResult:
    """Train a crop classifier (see :class:`ClassifierTrainConfig`); ``init``: start from its weights.

    Raises:
        PerceptionError: no crops, crops of another size than ``config.crop``, or ``init`` with another config.
    """
    if len(crops) == 0:
        raise PerceptionError("no training crops")
    if crops.x.shape[1:] != (5, config.crop, config.crop):
        raise PerceptionError(
            f"crops have shape {crops.x.shape[1:]}, the config needs (5, {config.crop}, {config.crop})"
        )
    torch.manual_seed(recipe.seed)
    torch.set_num_threads(recipe.threads)
    gen = torch.Generator().manual_seed(recipe.seed)
    model = CropNet(config)
    if init is not None:
        if init.config != config:
            raise PerceptionError(f"initial weights have config {init.config}, training asks for {config}")
        model.load_state_dict(init.model.state_dict())
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    C = len(config.classes)
    n = len(crops)
    per_epoch = max(1, n // recipe.batch)
    total = per_epoch * recipe.epochs
    X = torch.from_numpy(crops.x)
    S = torch.from_numpy(crops.scalars)
    YC = torch.from_numpy(crops.classes)
    YF = torch.from_numpy(crops.faces)
    YU = torch.from_numpy(crops.up.astype(np.float32))
    G = len(FACE_GROUPS)
    t0 = time.perf_counter()
    step = 0
    history = []
    stop = False
    for epoch in range(recipe.epochs):
        model.train()
        order = torch.randperm(n, generator=gen)
        tot = {"class": 0.0, "face": 0.0, "up": 0.0}
        for b in range(per_epoch):
            idx = order[b * recipe.batch : (b + 1) * recipe.batch]
            x, s, yu = _augment(X[idx].float(), S[idx], YU[idx], gen)
            progress = step / total
            if recipe.time_limit:
                progress = max(progress, (time.perf_counter() - t0) / recipe.time_limit)
            for g in opt.param_groups:
                g["lr"] = warmup_cosine(recipe.lr, min(progress, 1.0))
            out = model(x, s)
            lc = F.cross_entropy(out[:, :C], YC[idx], label_smoothing=recipe.label_smoothing)
            lf = F.cross_entropy(out[:, C : C + G], YF[idx], label_smoothing=recipe.label_smoothing)
            lu = _up_loss(out[:, C + G : C + G + 2], yu)
            loss = lc + recipe.face_weight * lf + recipe.up_weight * lu
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            tot["class"] += float(lc.detach())
            tot["face"] += float(lf.detach())
            tot["up"] += float(lu.detach())
            if on_step is not None:
                on_step(step, total)
            if recipe.time_limit and time.perf_counter() - t0 > recipe.time_limit:
                stop = True
                break
        row = {k: v / max(b + 1, 1) for k, v in tot.items()} | {"epoch": epoch + 1, "s": time.perf_counter() - t0}
        if validation is not None and len(validation):
            row |= evaluate_crops(BlockClassifier(model), validation)
        history.append(row)
        log.info("epoch %d: %s", epoch + 1, row)
        if stop:
            break
    model.eval()
    return ClassifierTrainResult(BlockClassifier(model), step, time.perf_counter() - t0, history)


@torch.inference_mode()
def evaluate_crops(classifier: BlockClassifier, crops: CropSet, batch: int = 512) -> dict[str, float]:
    """Class and face accuracy on labelled crops."""
    model = classifier.model
    was_training = model.training
    model.eval()
    C, G = len(classifier.config.classes), len(FACE_GROUPS)
    ok_c = ok_f = ok_u = n_u = 0
    for i in range(0, len(crops), batch):
        out = model(torch.from_numpy(crops.x[i : i + batch]).float(), torch.from_numpy(crops.scalars[i : i + batch]))
        ok_c += int((out[:, :C].argmax(1).numpy() == crops.classes[i : i + batch]).sum())
        ok_f += int((out[:, C : C + G].argmax(1).numpy() == crops.faces[i : i + batch]).sum())
        t = crops.up[i : i + batch]
        has = np.abs(t).sum(axis=1) > 0
        pred = out[:, C + G : C + G + 2].numpy()
        ok_u += int(((pred * t).sum(axis=1)[has] > 0).sum())  # the right half-plane: which way round
        n_u += int(has.sum())
    if was_training:
        model.train()
    n = max(len(crops), 1)
    return {"class_accuracy": ok_c / n, "face_accuracy": ok_f / n, "up_accuracy": ok_u / max(n_u, 1)}


def describe(result: ClassifierTrainResult) -> dict[str, Any]:
    """A JSON-able summary of a training run."""
    return {"steps": result.steps, "seconds": round(result.seconds, 1), "history": result.history}
