"""Batch-norm folding for inference: same outputs as the original networks, no batch norms left."""

from __future__ import annotations

import torch
from torch import nn

from perception.blocks import DEFAULT_CLASSIFIER, DEFAULT_SEGMENTER, DEFAULT_WEIGHTS
from perception.classifier import BlockClassifier
from perception.detector import Detector
from perception.fusion import count_batchnorms, fused_copy
from perception.segmenter import BlockSegmenter


def _close(a: torch.Tensor, b: torch.Tensor) -> bool:
    return bool((a - b).abs().max() <= 1e-4 * max(1.0, float(a.abs().max())))


def test_shipped_networks_fold_exactly() -> None:
    torch.manual_seed(0)
    det = Detector.load(DEFAULT_WEIGHTS)
    seg = BlockSegmenter.load(DEFAULT_SEGMENTER)
    clf = BlockClassifier.load(DEFAULT_CLASSIFIER)
    cases = [
        (det.model, det.inference_model(), (torch.randn(1, 3 + int(det.config.use_depth), 96, 160),)),
        (seg.model, seg.inference_model(), (torch.randn(3, 5, 48, 48),)),
        (clf.model, clf.inference_model(), (torch.randn(3, 5, 48, 48), torch.randn(3, 3))),
    ]
    for model, fast, inputs in cases:
        assert count_batchnorms(model) > 0  # the original is left as it is (training and saving use it)
        assert count_batchnorms(fast) == 0
        with torch.inference_mode():
            assert _close(model(*inputs), fast(*inputs))


def test_fold_follows_the_running_statistics() -> None:
    torch.manual_seed(1)
    net = nn.Sequential(nn.Conv2d(3, 8, 3, padding=1, bias=False), nn.BatchNorm2d(8), nn.ReLU(), nn.Conv2d(8, 2, 1))
    bn = net[1]
    bn.running_mean.uniform_(-1, 1)
    bn.running_var.uniform_(0.5, 2.0)
    bn.weight.data.uniform_(0.5, 1.5)
    bn.bias.data.uniform_(-0.5, 0.5)
    net.eval()
    x = torch.randn(2, 3, 16, 16)
    fast = fused_copy(net)
    assert isinstance(fast[1], nn.Identity) and isinstance(fast[3], nn.Conv2d)  # the 1x1 conv without a BN stays
    with torch.inference_mode():
        assert _close(net(x), fast(x))
        bn.running_mean.add_(0.5)  # a copy made before the statistics changed no longer matches
        assert not _close(net(x), fast(x))
