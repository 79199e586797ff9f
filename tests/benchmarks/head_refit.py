"""Is it the encoder or the head? New heads fitted on a trained classifier's frozen features.

    .venv/bin/python tests/benchmarks/head_refit.py CHECKPOINT MANIFEST [seed] [epochs]

CHECKPOINT is a classifier run's checkpoints/last.ckpt, MANIFEST its image manifest, seed the
run's (its validation split). The trained encoder encodes every image once (training images
mirrored too, as training mirrors them); then, on those frozen features, heads are fitted
from scratch with the run's optimiser settings (AdamW, its lr and weight decay, batch 32,
``epochs`` epochs, cosine decay; seeded): the paper's head (256-128-64, dropout 0.5) as the
run trained it, with less dropout, with its input standardised (the training features' mean
and std), and with balanced class weights; and a multinomial logistic regression on the
standardised features (no hidden layer, no dropout). Prints each head's accuracy per true
level on the training and test images (argmax of the MC passes' mean probability, T = 10,
the classifier's rule before the override) and the trained run's own head beside them. If a
linear model reads a level that the paper's head, refitted on the same features, does not,
the head is what loses it. An analysis, not a code path.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from override_threshold import load  # this folder (a script)
from torch import nn

from enead.classifier.head_refit import encode_training_images, fit_head
from enead.classifier.model import balanced_class_weights


def mc_argmax(head: nn.Module, features: torch.Tensor, passes: int = 10) -> np.ndarray:
    head.train()  # dropout on: the MC passes
    with torch.no_grad():
        p = torch.stack([torch.softmax(head(features), dim=1) for _ in range(passes)]).mean(0)
    head.eval()
    return p.argmax(dim=1).numpy()


def refitted(features, labels, levels, dropout, optim, epochs, standardise, weights, seed):
    """The library's fit_head with one variant's settings, as a predictor."""
    weight = None
    if weights:
        weight = torch.tensor(balanced_class_weights(labels, levels), dtype=torch.float32)
    head = fit_head(
        features, labels, {"hidden": [256, 128, 64], "dropout": dropout}, levels, optim,
        (epochs, 32, seed), weight, standardise,
    )  # fmt: skip
    return lambda x: mc_argmax(head, x)


def report(name: str, predict, splits, levels: int) -> None:
    cells = []
    for features, truth in splits:
        predicted, truth = predict(features), truth.numpy()
        per_level = "/".join(f"{(predicted[truth == k] == k).mean():.2f}" for k in range(levels))
        cells.append(f"{(predicted == truth).mean():.3f} ({per_level})")
    print(f"| {name} | " + " | ".join(cells) + " |")


def main(checkpoint: str, manifest_path: str, seed: int = 0, epochs: int = 8) -> None:
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    module, manifest, data = load(checkpoint, manifest_path, seed)
    module.eval()
    k, optim = manifest.levels, module.hparams.optim
    train_x, train_y = encode_training_images(module, data.train_dataloader(), mirror=True)
    plain_x, plain_y = encode_training_images(module, data.train_dataloader(), mirror=False)
    test_x, test_y = encode_training_images(module, data.test_dataloader(), mirror=False)
    splits = ((plain_x, plain_y), (test_x, test_y))
    print(f"{len(plain_y)} training images ({len(train_y)} with mirrors), {len(test_y)} test; "
          f"features {train_x.shape[1]}; heads fitted for {epochs} epochs\n")  # fmt: skip
    print("| head | training images: accuracy (per true level) | test images |")
    print("|---|---|---|")
    report("the run's own head (trained with the encoder)",
           lambda x: mc_argmax(module.head.float(), x), splits, k)  # fmt: skip
    variants = (
        ("paper's head refitted (dropout 0.5)", 0.5, False, False),
        ("dropout 0.2", 0.2, False, False),
        ("dropout 0.5, input standardised", 0.5, True, False),
        ("dropout 0.5, balanced class weights", 0.5, False, True),
    )
    for name, dropout, standardise, weights in variants:
        predict = refitted(train_x, train_y, k, dropout, optim, epochs, standardise, weights, seed)
        report(name, predict, splits, k)
    linear = make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000))
    linear.fit(train_x.numpy(), train_y.numpy())
    report("logistic regression, standardised", lambda x: linear.predict(x.numpy()), splits, k)


if __name__ == "__main__":
    main(
        sys.argv[1],
        sys.argv[2],
        int(sys.argv[3]) if len(sys.argv) > 3 else 0,
        int(sys.argv[4]) if len(sys.argv) > 4 else 8,
    )
