"""Inference copies of the project's networks with every batch normalisation folded into the
convolution before it.

In eval mode a ``BatchNorm2d`` after a ``Conv2d`` is an affine map per channel, so it can be merged
into the convolution's weights and bias: the same outputs (up to float rounding) with one layer less
to run. The detector, the crop classifier and the crop segmenter are built from ``nn.Sequential``
blocks of (conv, batch norm, ReLU); :func:`fused_copy` folds every such pair. The original model is
left as it is (training and saving use it).
"""

from __future__ import annotations

import copy

from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval


def fused_copy(model: nn.Module) -> nn.Module:
    """An eval-mode deep copy of ``model`` in which each ``BatchNorm2d`` that directly follows a
    ``Conv2d`` inside an ``nn.Sequential`` is folded into it (and replaced by ``nn.Identity``)."""
    fast = copy.deepcopy(model).eval()
    for seq in [m for m in fast.modules() if isinstance(m, nn.Sequential)]:
        names = list(seq._modules)
        for a, b in zip(names, names[1:], strict=False):
            conv, bn = seq._modules[a], seq._modules[b]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                seq._modules[a] = fuse_conv_bn_eval(conv, bn)
                seq._modules[b] = nn.Identity()
    return fast


def count_batchnorms(model: nn.Module) -> int:
    """How many ``BatchNorm2d`` layers ``model`` still has."""
    return sum(isinstance(m, nn.BatchNorm2d) for m in model.modules())
