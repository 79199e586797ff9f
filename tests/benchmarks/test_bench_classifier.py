"""Classifier throughput: rendering + corruption per image, training and MC inference per
image of each encoder at the default image size (48 x 96), on this machine's CPU.

Targets (issue: classifier): the default ``+experiment=classifier`` within 20 minutes on 2
cores; its wall time is measured by the command in docs/performance.md. These figures say
where that time goes.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enead.classifier.corruption import corrupt
from enead.classifier.render import RoadGeometry, SurroundRenderer

from ..test_classifier_data import one_box_clip

pytestmark = pytest.mark.benchmark

HW = (48, 96)
ENCODERS = {
    "swin_t": "swin_tiny_patch4_window7_224",
    "vit": "vit_base_patch16_224",
    "mobilenet": "mobilenetv2_100",
    "resnet50": "resnet50",
}


def test_render_and_corrupt_one_image(benchmark):
    renderer = SurroundRenderer(RoadGeometry(3, 3.75), (HW[0] // 2, HW[1] // 3))
    clip = one_box_clip((20.0, 0.0, 1.4))
    image = benchmark(lambda: corrupt(renderer.render(clip, 0), "rain", 2, 0))
    assert image.shape == (*HW, 3)


def _module(timm_name: str):
    from enead.classifier.model import DifficultyClassifier

    return DifficultyClassifier(
        {"name": "x", "timm_name": timm_name},
        {"hidden": [256, 128, 64], "dropout": 0.5},
        {"passes": 10, "threshold": 0.02},
        {"lr": 1e-3, "weight_decay": 0.05, "warmup_epochs": 1.0, "label_smoothing": 0.0},
        4,
        HW,
        (0.5,) * 3,
        (0.25,) * 3,
    )


@pytest.mark.parametrize("name", list(ENCODERS))
def test_train_step_bf16_batch_32(benchmark, name):
    net = _module(ENCODERS[name]).train()
    optimizer = torch.optim.AdamW(net.parameters(), 1e-3)
    images = torch.randint(0, 256, (32, 3, *HW), dtype=torch.uint8)
    target = torch.randint(0, 4, (32,))

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            loss = torch.nn.functional.cross_entropy(net(images).float(), target)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad()

    benchmark.pedantic(step, rounds=3, warmup_rounds=1)


@pytest.mark.parametrize("name", list(ENCODERS))
def test_mc_inference_batch_1_fp32(benchmark, name):
    net = _module(ENCODERS[name]).eval()
    image = torch.randint(0, 256, (1, 3, *HW), dtype=torch.uint8)
    decision = benchmark.pedantic(lambda: net.mc_predict(image), rounds=10, warmup_rounds=2)
    assert np.isfinite(decision.uncertainty.numpy()).all()
