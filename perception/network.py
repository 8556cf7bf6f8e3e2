"""What the wrappers of the project's trained networks (detector, crop classifier, crop segmenter)
share: the model in eval mode, its batch-norm-folded copy for inference (:mod:`perception.fusion`), and
float16 storage of the weights."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from perception.errors import PerceptionError
from perception.fusion import fused_copy


class TrainedNetwork:
    """Base of the network wrappers.

    Args:
        model: the network (put in eval mode); its ``config`` becomes ``self.config``.
    """

    def __init__(self, model: nn.Module) -> None:
        self.model = model.eval()
        self.config = model.config
        self._fast: nn.Module | None = None

    def inference_model(self) -> nn.Module:
        """The network with its batch normalisations folded into the convolutions and its weights in
        channels-last layout (built on first use from ``model``; build a new wrapper after changing the
        weights).

        Channels-last lets the CPU convolutions run on their fastest kernels: measured on this machine
        the detector ran in 6-8 ms instead of 10-16 ms, the crop networks in about half the time; the
        outputs agree with the model's to float rounding (tests/test_fusion.py)."""
        if self._fast is None:
            self._fast = fused_copy(self.model).to(memory_format=torch.channels_last)
        return self._fast

    def half_state_dict(self) -> dict[str, torch.Tensor]:
        """The weights with floating-point tensors in float16 (a file half the size)."""
        return {k: (v.half() if v.is_floating_point() else v) for k, v in self.model.state_dict().items()}


def load_half_state(model: nn.Module, state: Mapping[str, torch.Tensor]) -> nn.Module:
    """Load weights stored by :meth:`TrainedNetwork.half_state_dict` into ``model`` (as float32)."""
    model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
    return model


def read_network(path: str | Path, what: str, build: Callable[[dict[str, Any]], nn.Module]) -> nn.Module:
    """The network saved in ``path``: ``build`` makes it from the file's contents (config and weights).

    Raises:
        PerceptionError: the file is missing, unreadable or not ``what`` weights (names the path); a
            ``PerceptionError`` from ``build`` (e.g. a config out of range) passes unchanged.
    """
    path = Path(path)
    if not path.is_file():
        raise PerceptionError(f"{what} weights not found: {path}")
    try:
        return build(torch.load(path, map_location="cpu", weights_only=True))
    except PerceptionError:
        raise
    except Exception as exc:  # torch raises many kinds on a damaged file
        raise PerceptionError(f"{what} weights {path} are corrupt or not megapick {what} weights: {exc}") from exc
