"""The head refitted on the trained encoder's frozen features (classifier re-training).

Trained from scratch jointly with the encoder, the paper's head (three dropout-0.5 layers)
can end on features it learnt to ignore: the encoder's features come to separate a minority
level late in training, when the cosine schedule has all but stopped the head, so the level
is never predicted, not even on the training images (docs/classifier.md, "Why level 3 is
not learnt", measured by tests/benchmarks/head_refit.py). Decoupled training (Kang et al.,
"Decoupling Representation and Classifier for Long-Tailed Recognition", ICLR 2020) fits the
classifier again on the final representation: here the same head architecture, re-initialised,
behind a fixed standardisation of its input (the training features' mean and std, computed
once), fitted for ``epochs`` epochs with the run's optimiser settings on the training images
(each also mirrored when training mirrors), encoded once. The encoder is not touched.
"""

from __future__ import annotations

import logging
import math

import torch
from torch import nn

log = logging.getLogger(__name__)


class Standardise(nn.Module):
    """x -> (x - mean) / std with fixed (saved, untrained) statistics; identity until set."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.in_features = width
        self.register_buffer("mean", torch.zeros(width))
        self.register_buffer("std", torch.ones(width))

    def set(self, features: torch.Tensor) -> None:
        self.mean.copy_(features.mean(dim=0))
        self.std.copy_(features.std(dim=0).clamp_min(1e-6))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


@torch.no_grad()
def encode_training_images(module, loader, mirror: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """The frozen encoder's features of every training image (and of its mirror image)."""
    module.eval()
    features, labels = [], []
    for images, target in loader:
        images = images.to(module.device)
        for view in (images, images.flip(-1)) if mirror else (images,):
            features.append(module.encode(view).float().cpu())
            labels.append(target)
    return torch.cat(features), torch.cat(labels)


def fit_head(
    features: torch.Tensor,
    labels: torch.Tensor,
    shape: dict,
    levels: int,
    optim: dict,
    schedule: tuple[int, int, int],
    weight: torch.Tensor | None = None,
    standardise: bool = True,
) -> nn.Sequential:
    """A head of ``shape`` (``hidden``, ``dropout``) fitted from scratch on fixed features:
    AdamW with ``optim``'s lr and weight decay, cosine decay over ``schedule`` = (epochs,
    batch size, seed), cross-entropy with the optional class ``weight``; behind a
    :class:`Standardise` set to the features' statistics unless ``standardise`` is False."""
    from enead.classifier.model import make_head

    epochs, batch_size, seed = schedule
    torch.manual_seed(seed)
    layers = [*make_head(features.shape[1], shape["hidden"], shape["dropout"], levels)]
    if standardise:
        front = Standardise(features.shape[1])
        front.set(features)
        layers.insert(0, front)
    head = nn.Sequential(*layers)
    optimiser = torch.optim.AdamW(
        head.parameters(), lr=optim["lr"], weight_decay=optim["weight_decay"]
    )
    steps = epochs * math.ceil(len(labels) / batch_size)
    cosine = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, steps)
    head.train()
    for _ in range(epochs):
        order = torch.randperm(len(labels))
        for start in range(0, len(labels), batch_size):
            rows = order[start : start + batch_size]
            loss = nn.functional.cross_entropy(head(features[rows]), labels[rows], weight=weight)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            cosine.step()
    return head.eval()


def refit_head(module, loader, epochs: int, batch_size: int, seed: int) -> dict[str, float]:
    """Replace ``module.head`` by one of the same shape behind a :class:`Standardise`, fitted
    on the frozen features of ``loader``'s images; returns what it did (for metrics.json)."""
    optim = module.hparams.optim
    features, labels = encode_training_images(module, loader, optim.get("hflip", 0.0) > 0.0)
    weight = module.class_weight.cpu() if module.class_weight is not None else None
    head = fit_head(
        features, labels, module.hparams.head, module.hparams.levels, optim,
        (epochs, batch_size, seed), weight,
    )  # fmt: skip
    with torch.no_grad():
        accuracy = float((head(features).argmax(dim=1) == labels).float().mean())
    module.head = head.to(module.device)
    log.info("head refitted on %d frozen features, %d epochs: training accuracy %.3f",
             len(labels), epochs, accuracy)  # fmt: skip
    return {"epochs": epochs, "images": len(labels), "train_accuracy": accuracy}
