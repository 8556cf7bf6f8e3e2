"""Which pixels belong to each detected block: a small U-Net on the crop of every detection (torch).

The pose fit (:mod:`perception.pose`) matches the projected block model to the block's pixels in the
image. Taken from the depth alone (above the table plane), those pixels are unreliable at the far end of
the table, where the sensor's noise (11-20 mm) is as large as a lying block's height: the mask then loses
the block's lower part or takes in the table. With ground-truth masks instead, the position error's 95th
percentile falls from 19 to 5 mm on the same frames. This module learns that mask from RGB and height.

Input: the crop of :func:`perception.classifier.crop_inputs` (the same five channels: RGB, height above
the table, box mask; square, ``context`` times the box, resized to ``crop`` px). Output: per crop pixel,
the logit that it shows the block the box was drawn around (not a touching neighbour, not the table).
:meth:`BlockSegmenter.predict` maps the logits back to the image (bilinear, so the boundary is finer than a
crop pixel) and returns one :class:`perception.pose.MaskPatch` per box, ready for
``PoseEstimator.estimate(..., masks=...)``. :func:`train_segmenter` trains it on crops cut from frames
with instance masks (:func:`cut_mask_crops`).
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

from perception.classifier import crop_geometry, crop_inputs, jitter_channels
from perception.errors import PerceptionError
from perception.network import TrainedNetwork, load_half_state, read_network
from perception.pose import MaskPatch
from perception.schedule import warmup_cosine

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SegmenterConfig:
    """Architecture and input of the crop segmenter.

    Attributes:
        crop: side (px) of the network input (a multiple of 8).
        context: the crop's side is ``context`` times the box's larger side (plus ``pad`` px).
        pad: pixels added to the crop side.
        width: channels of the first stage (later stages 2x, 4x).
        image_height: rows of the full-resolution image (part of the shared input encoding).
        use_depth: feed the height channel (False: zero, RGB only).
    """

    crop: int = 48
    context: float = 1.3
    pad: int = 6
    width: int = 16
    image_height: int = 556
    use_depth: bool = True

    def __post_init__(self) -> None:
        if self.crop < 16 or self.crop % 8:
            raise PerceptionError(f"SegmenterConfig.crop must be a multiple of 8 and >= 16, got {self.crop}")
        if self.context < 1.0:
            raise PerceptionError(f"SegmenterConfig.context must be >= 1, got {self.context}")
        if self.width < 4:
            raise PerceptionError(f"SegmenterConfig.width must be >= 4, got {self.width}")


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, 1, 1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, 1, 1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class SegNet(nn.Module):
    """A three-level U-Net: (B, 5, S, S) crops -> (B, S, S) logits."""

    def __init__(self, config: SegmenterConfig) -> None:
        super().__init__()
        w = config.width
        self.config = config
        self.enc1 = _block(5, w)
        self.enc2 = _block(w, 2 * w)
        self.enc3 = _block(2 * w, 4 * w)
        self.mid = _block(4 * w, 4 * w)
        self.dec3 = _block(8 * w, 2 * w)
        self.dec2 = _block(4 * w, w)
        self.dec1 = _block(2 * w, w)
        self.out = nn.Conv2d(w, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e1 = self.enc1(x)
        e2 = self.enc2(F.max_pool2d(e1, 2))
        e3 = self.enc3(F.max_pool2d(e2, 2))
        m = self.mid(F.max_pool2d(e3, 2))
        d3 = self.dec3(torch.cat([F.interpolate(m, scale_factor=2.0, mode="nearest"), e3], dim=1))
        d2 = self.dec2(torch.cat([F.interpolate(d3, scale_factor=2.0, mode="nearest"), e2], dim=1))
        d1 = self.dec1(torch.cat([F.interpolate(d2, scale_factor=2.0, mode="nearest"), e1], dim=1))
        return self.out(d1)[:, 0]


# --- geometry ---------------------------------------------------------------------------------
def crop_masks(mask: np.ndarray, boxes: np.ndarray, config: SegmenterConfig) -> np.ndarray:
    """An image mask seen through the crops of ``boxes``: (n, crop, crop) float32 in [0, 1].

    Args:
        mask: (H, W) bool or float image mask; or (n, H, W), one per box.
        boxes: (n, 4) boxes (u0, v0, u1, v1), image pixels.
        config: the crop geometry.
    """
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    mask = np.asarray(mask, dtype=np.float32)
    S = config.crop
    out = np.zeros((len(boxes), S, S), np.float32)
    for i, box in enumerate(boxes):
        m = mask[i] if mask.ndim == 3 else mask
        cu, cv, k, _ = crop_geometry(box, config)
        if k < 0.5:  # as the inputs: smoothed before shrinking
            blur = 0.5 / k
            ks = int(2 * math.ceil(2 * blur) + 1)
            a0, b0 = max(0, int(cu - S / (2 * k)) - ks), max(0, int(cv - S / (2 * k)) - ks)
            a1, b1 = int(cu + S / (2 * k)) + ks + 1, int(cv + S / (2 * k)) + ks + 1
            region = cv2.GaussianBlur(np.ascontiguousarray(m[b0:b1, a0:a1]), (ks, ks), blur)
        else:
            a0 = b0 = 0
            region = m
        M = np.array([[k, 0.0, S / 2 - k * (cu - a0)], [0.0, k, S / 2 - k * (cv - b0)]])
        out[i] = cv2.warpAffine(region, M, (S, S), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return out


def uncrop(
    logits: np.ndarray, box: Sequence[float], config: SegmenterConfig, image_shape: tuple[int, int]
) -> MaskPatch:
    """Crop logits (S, S) of a box back in the image: the pixels with a positive (bilinearly
    interpolated) logit, on the window of the image the crop covers."""
    H, W = image_shape
    S = config.crop
    cu, cv, k, side = crop_geometry(box, config)
    u0, v0 = max(0, int(math.floor(cu - side / 2))), max(0, int(math.floor(cv - side / 2)))
    u1, v1 = min(W, int(math.ceil(cu + side / 2)) + 1), min(H, int(math.ceil(cv + side / 2)) + 1)
    if u0 >= u1 or v0 >= v1:
        return MaskPatch(0, 0, np.zeros((0, 0), bool))
    # image pixel (u, v) of the window <- crop point (k (u - cu) + S/2, k (v - cv) + S/2)
    M = np.array([[k, 0.0, k * (u0 - cu) + S / 2], [0.0, k, k * (v0 - cv) + S / 2]])
    win = cv2.warpAffine(
        np.asarray(logits, np.float32),
        M,
        (u1 - u0, v1 - v0),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=-10.0,
    )
    return MaskPatch(u0, v0, win > 0.0)


# --- inference --------------------------------------------------------------------------------
class BlockSegmenter(TrainedNetwork):
    """A trained crop segmenter.

    Args:
        model: the network (put in eval mode).
    """

    @classmethod
    def load(cls, path: str | Path) -> BlockSegmenter:
        """Load weights saved by :meth:`save`.

        Raises:
            PerceptionError: the file is missing, unreadable, or not segmenter weights (names the path).
        """

        def build(blob: dict[str, Any]) -> SegNet:
            if blob.get("kind") != "segmenter":
                raise ValueError(f"kind {blob.get('kind')!r}, expected 'segmenter'")
            return load_half_state(SegNet(SegmenterConfig(**dict(blob["config"]))), blob["state_dict"])

        return cls(read_network(path, "segmenter", build))

    def save(self, path: str | Path) -> None:
        """Write the weights with their config (float16 storage)."""
        sd = self.half_state_dict()
        torch.save({"kind": "segmenter", "config": asdict(self.config), "state_dict": sd}, Path(path))

    def logits(self, rgb: np.ndarray, height: np.ndarray, boxes: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        """(n, S, S) crop logits of the boxes (n, 4) of one full-resolution image (``x``: their network
        inputs when already cut, see :func:`crop_inputs`)."""
        if x is None:
            x, _ = crop_inputs(rgb, height, boxes, self.config)
        if len(x) == 0:
            return np.zeros((0, self.config.crop, self.config.crop), np.float32)
        with torch.inference_mode():
            return self.inference_model()(torch.from_numpy(x)).numpy()

    def predict(
        self, rgb: np.ndarray, height: np.ndarray, boxes: np.ndarray, x: np.ndarray | None = None
    ) -> list[MaskPatch]:
        """Each box's block pixels in the image (see :func:`uncrop`).

        Args:
            rgb: (H, W, 3) uint8 image; height: (H, W) height above the table (m, NaN = no depth);
            boxes: (n, 4) detection boxes in pixels of ``rgb``.
            x: the boxes' network inputs when already cut (:func:`crop_inputs` with this config).
        """
        boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
        lg = self.logits(rgb, height, boxes, x)
        return [uncrop(lg[i], boxes[i], self.config, rgb.shape[:2]) for i in range(len(boxes))]


# --- training ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class SegmenterTrainConfig:
    """Recipe of :func:`train_segmenter`.

    Attributes:
        epochs: passes over the crops.
        batch: crops per step.
        lr: AdamW learning rate (5 % warm-up, cosine decay to 5 %).
        weight_decay: AdamW weight decay.
        dice_weight: weight of the soft Dice loss beside the per-pixel cross-entropy.
        threads: torch threads.
        seed: of the weights' initialisation and the batches.
        time_limit: stop after this many seconds (0: no limit).
    """

    epochs: int = 20
    batch: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-4
    dice_weight: float = 0.5
    threads: int = 2
    seed: int = 0
    time_limit: float = 0.0


@dataclass
class MaskCropSet:
    """Crops with their target masks: x (n, 5, S, S) float16, masks (n, S, S) float16 in [0, 1]."""

    x: np.ndarray
    masks: np.ndarray

    def __len__(self) -> int:
        return len(self.x)

    @staticmethod
    def concat(parts: Sequence[MaskCropSet]) -> MaskCropSet:
        if not parts:
            raise PerceptionError("no mask crops")
        return MaskCropSet(np.concatenate([p.x for p in parts]), np.concatenate([p.masks for p in parts]))


def cut_mask_crops(
    rgb: np.ndarray,
    height: np.ndarray,
    boxes: np.ndarray,
    masks: Sequence[np.ndarray],
    config: SegmenterConfig,
    rng: np.random.Generator,
    jitters: int = 2,
    shift: float = 0.12,
    scale: float = 0.15,
) -> MaskCropSet:
    """Training crops of the labelled boxes of one frame, each ``jitters`` times with the box moved by up
    to ``shift`` of its size and scaled by up to ``scale`` (as a detector's box would be off).

    Args:
        rgb, height: the frame (see :meth:`BlockSegmenter.predict`).
        boxes: (n, 4) the blocks' boxes (pixel edges).
        masks: n (H, W) bool masks, the pixels of each block.
        config: the crop geometry.
        rng: for the jitter.
    """
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    if len(masks) != len(boxes):
        raise PerceptionError(f"{len(masks)} masks for {len(boxes)} boxes")
    jb, jm = [], []
    for b, m in zip(boxes, masks, strict=True):
        w, h = b[2] - b[0], b[3] - b[1]
        for _ in range(jitters):
            du, dv = rng.uniform(-shift, shift, 2) * (w, h)
            sw, sh = np.exp(rng.uniform(-scale, scale, 2))
            cu, cv = (b[0] + b[2]) / 2 + du, (b[1] + b[3]) / 2 + dv
            box = (cu - sw * w / 2, cv - sh * h / 2, cu + sw * w / 2, cv + sh * h / 2)
            jb.append(box)
            jm.append(crop_masks(m, np.array([box]), config)[0])
    x, _ = crop_inputs(rgb, height, np.array(jb).reshape(-1, 4), config)
    return MaskCropSet(x.astype(np.float16), np.array(jm, np.float16).reshape(-1, config.crop, config.crop))


def _loss(logits: torch.Tensor, target: torch.Tensor, dice_weight: float) -> torch.Tensor:
    bce = F.binary_cross_entropy_with_logits(logits, target)
    p = torch.sigmoid(logits)
    inter = (p * target).sum(dim=(1, 2))
    dice = 1.0 - (2 * inter + 1.0) / (p.sum(dim=(1, 2)) + target.sum(dim=(1, 2)) + 1.0)
    return bce + dice_weight * dice.mean()


@dataclass
class SegmenterTrainResult:
    """The trained segmenter, the steps and seconds spent and the history (per epoch)."""

    segmenter: BlockSegmenter
    steps: int
    seconds: float
    history: list[dict[str, float]] = field(default_factory=list)


def train_segmenter(
    crops: MaskCropSet,
    config: SegmenterConfig,
    recipe: SegmenterTrainConfig,
    on_step: Callable[[int, int], None] | None = None,
    validation: MaskCropSet | None = None,
    init: BlockSegmenter | None = None,
) -> SegmenterTrainResult:
    """Train a crop segmenter (see :class:`SegmenterTrainConfig`); ``init``: start from its weights.

    Raises:
        PerceptionError: no crops, crops of another size than ``config.crop``, or ``init`` with another config.
    """
    if len(crops) == 0:
        raise PerceptionError("no training crops")
    if crops.x.shape[1:] != (5, config.crop, config.crop) or crops.masks.shape[1:] != (config.crop, config.crop):
        raise PerceptionError(
            f"crops have shape {crops.x.shape[1:]} / masks {crops.masks.shape[1:]}, "
            f"the config needs (5, {config.crop}, {config.crop})"
        )
    torch.manual_seed(recipe.seed)
    torch.set_num_threads(recipe.threads)
    gen = torch.Generator().manual_seed(recipe.seed)
    model = SegNet(config)
    if init is not None:
        if init.config != config:
            raise PerceptionError(f"initial weights have config {init.config}, training asks for {config}")
        model.load_state_dict(init.model.state_dict())
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    n = len(crops)
    per_epoch = max(1, n // recipe.batch)
    total = per_epoch * recipe.epochs
    X = torch.from_numpy(crops.x)
    Y = torch.from_numpy(crops.masks)
    t0 = time.perf_counter()
    step = 0
    history = []
    stop = False
    for epoch in range(recipe.epochs):
        model.train()
        order = torch.randperm(n, generator=gen)
        tot = 0.0
        for b in range(per_epoch):
            idx = order[b * recipe.batch : (b + 1) * recipe.batch]
            x, y = X[idx].float(), Y[idx].float()
            flip = torch.rand(len(idx), generator=gen) < 0.5  # blocks are mirror-symmetric: so are their masks
            x = torch.where(flip[:, None, None, None], x.flip(3), x)
            y = torch.where(flip[:, None, None], y.flip(2), y)
            x = jitter_channels(x, gen)
            progress = step / total
            if recipe.time_limit:
                progress = max(progress, (time.perf_counter() - t0) / recipe.time_limit)
            for g in opt.param_groups:
                g["lr"] = warmup_cosine(recipe.lr, min(progress, 1.0))
            loss = _loss(model(x), y, recipe.dice_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            tot += float(loss.detach())
            if on_step is not None:
                on_step(step, total)
            if recipe.time_limit and time.perf_counter() - t0 > recipe.time_limit:
                stop = True
                break
        row = {"loss": tot / max(b + 1, 1), "epoch": epoch + 1, "s": time.perf_counter() - t0}
        if validation is not None and len(validation):
            row |= evaluate_mask_crops(BlockSegmenter(model), validation)
        history.append(row)
        log.info("epoch %d: %s", epoch + 1, row)
        if stop:
            break
    model.eval()
    return SegmenterTrainResult(BlockSegmenter(model), step, time.perf_counter() - t0, history)


@torch.inference_mode()
def evaluate_mask_crops(segmenter: BlockSegmenter, crops: MaskCropSet, batch: int = 256) -> dict[str, float]:
    """Mask IoU (threshold 0.5) on labelled crops: the mean and the 5th percentile over crops."""
    model = segmenter.model
    was_training = model.training
    model.eval()
    ious = []
    for i in range(0, len(crops), batch):
        pred = model(torch.from_numpy(crops.x[i : i + batch]).float()).numpy() > 0
        t = crops.masks[i : i + batch].astype(np.float32) > 0.5
        inter = (pred & t).sum(axis=(1, 2))
        union = (pred | t).sum(axis=(1, 2))
        ious.append(np.where(union > 0, inter / np.maximum(union, 1), 1.0))
    if was_training:
        model.train()
    iou = np.concatenate(ious) if ious else np.zeros(0)
    return {
        "mask_iou": float(iou.mean()) if len(iou) else 0.0,
        "mask_iou_p5": float(np.percentile(iou, 5)) if len(iou) else 0.0,
    }


def describe(result: SegmenterTrainResult) -> dict[str, Any]:
    """A JSON-able summary of a training run."""
    return {"steps": result.steps, "seconds": round(result.seconds, 1), "history": result.history}
