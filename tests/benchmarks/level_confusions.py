"""Where a trained classifier's argmax errors go, and whether the levels' shares explain them.

    .venv/bin/python tests/benchmarks/level_confusions.py CHECKPOINT MANIFEST [seed]

CHECKPOINT is a classifier run's checkpoints/last.ckpt, MANIFEST the image manifest it was
trained on (its metrics.json ``dataset.manifest``), seed the run's. The encoder runs once
per image and the head T times (the MC passes' mean probability, as the rule's argmax).
Prints per split the argmax confusion matrix (rows: true level), where each scene kind's
images go (condition/severity: a level is a set of kinds), the mean probability each
true level's images give each level, and the accuracy per true level of the prior-corrected
argmax, ``argmax_j p_j / pi_j ** tau`` with pi the training images' level shares (post-hoc
logit adjustment: tau = 0 is the plain argmax, tau = 1 divides the learnt prior out). If a
minority level's errors go to a larger level and tau = 1 recovers them, the errors are
the class imbalance's (a prior the network learnt), not images it cannot tell apart. An
analysis, not a code path.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from override_threshold import load  # this folder (a script)

from enead.classifier.datamodule import validation_scenarios
from enead.classifier.experiment import _mc_test

TAUS = (0.0, 0.5, 1.0, 1.5)


def per_level_accuracy(predicted: np.ndarray, truth: np.ndarray, levels: int) -> list[float]:
    return [float((predicted[truth == k] == k).mean()) for k in range(levels)]


def main(checkpoint: str, manifest_path: str, seed: int = 0) -> None:
    module, manifest, data = load(checkpoint, manifest_path, seed)
    k = manifest.levels
    train_truth = torch.cat([target for _, target in data.train_dataloader()]).numpy()
    prior = np.bincount(train_truth, minlength=k) / len(train_truth)
    print("training images per level:", np.bincount(train_truth, minlength=k).tolist(),
          "shares:", np.round(prior, 3).tolist())  # fmt: skip
    kind = {s["key"]: f"{s['condition']}/{s['severity']}" for s in manifest.scenarios}
    held = validation_scenarios(manifest, 0.1, seed)
    val_keys = [i.scenario for i in manifest.items("train") if i.scenario in held]
    splits = (
        ("val", data.val_dataloader(), val_keys),
        ("test", data.test_dataloader(), data.test_scenarios),
    )
    for name, loader, keys in splits:
        decision, truth = _mc_test(module, loader)
        p, truth = decision.mean_probability.numpy(), truth.numpy()
        raw = p.argmax(axis=1)
        matrix = np.zeros((k, k), dtype=int)
        np.add.at(matrix, (truth, raw), 1)
        print(f"\n{name}: {len(truth)} images; argmax confusion (rows true 1..{k}):")
        print(matrix.tolist())
        kinds = np.array([kind[key] for key in keys])
        print("argmax level per scene kind (true level: kind -> images at levels 1..k):")
        for level in range(k):
            for name_ in sorted(set(kinds[truth == level])):
                rows = (truth == level) & (kinds == name_)
                counts = np.bincount(raw[rows], minlength=k).tolist()
                print(f"  {level + 1}: {name_:8s} -> {counts}")
        print("mean probability per true level (rows) of each level (columns):")
        for level in range(k):
            print(f"  {level + 1}: {np.round(p[truth == level].mean(axis=0), 3).tolist()}")
        print("prior-corrected argmax, accuracy overall and per true level:")
        for tau in TAUS:
            adjusted = (p / prior**tau).argmax(axis=1)
            levels = per_level_accuracy(adjusted, truth, k)
            print(
                f"  tau {tau:<4g} {float((adjusted == truth).mean()):.3f}  "
                + " ".join(f"{i + 1}:{a:.3f}" for i, a in enumerate(levels))
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 0)
