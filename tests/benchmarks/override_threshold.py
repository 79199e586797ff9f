"""What the MC-dropout override's threshold G does to a trained classifier, on its own splits.

    .venv/bin/python tests/benchmarks/override_threshold.py CHECKPOINT MANIFEST [seed]

CHECKPOINT is a classifier run's checkpoints/last.ckpt, MANIFEST the image manifest it was
trained on (its metrics.json ``dataset.manifest``), seed the run's (the validation split
depends on it). The encoder runs once per image and the head T times (the paper's rule,
enead.classifier.uncertainty); the override for any G is then ``u > G -> hardest``, so
every G is read off one pass. Prints, per G, accuracy and safe rate (predicted level >=
true) on the validation and the test images and the test accuracy per true level, and
the share of images the override moves, and the G that ``classifier.mc.threshold_rule=
validation`` would calibrate on the validation images for a few moved shares (the MC
passes seeded, so a rerun prints the same). An analysis, not a code path: it finds what the
paper's G = 0.02 costs on this model before anything is changed.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from enead.classifier.datamodule import ScenarioImageDataModule
from enead.classifier.dataset import ImageManifest
from enead.classifier.experiment import _mc_test
from enead.classifier.model import DifficultyClassifier
from enead.classifier.uncertainty import calibrated_threshold

GRID = (0.0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.08, 0.12, float("inf"))
MOVED_SHARES = (0.01, 0.02, 0.05, 0.10)


def rates(decision, truth: torch.Tensor, threshold: float, hardest: int) -> dict[str, object]:
    level = torch.where(decision.uncertainty > threshold, hardest, decision.raw_level)
    per_level = {
        int(k) + 1: float((level[truth == k] == k).float().mean()) for k in torch.unique(truth)
    }
    return {
        "accuracy": float((level == truth).float().mean()),
        "safe": float((level >= truth).float().mean()),
        "moved": float((level != decision.raw_level).float().mean()),
        "per_level": per_level,
    }


def load(checkpoint: str, manifest_path: str, seed: int):
    """(the trained classifier, its manifest, its splits as the run made them): the inputs
    of this folder's classifier analyses (also level_confusions.py)."""
    torch.set_num_threads(2)
    torch.manual_seed(seed)  # the MC passes' dropout masks
    module = DifficultyClassifier.load_from_checkpoint(checkpoint, map_location="cpu")
    manifest = ImageManifest.load(manifest_path)
    data = ScenarioImageDataModule(manifest, 64, 0.1, seed)
    data.setup()
    return module, manifest, data


def main(checkpoint: str, manifest_path: str, seed: int = 0) -> None:
    module, manifest, data = load(checkpoint, manifest_path, seed)
    hardest = manifest.levels - 1
    splits = {
        "val": _mc_test(module, data.val_dataloader()),
        "test": _mc_test(module, data.test_dataloader()),
    }
    for name, (decision, truth) in splits.items():
        u = decision.uncertainty.numpy()
        print(
            f"{name}: {len(truth)} images; u quantiles 50/90/99 %: "
            + ", ".join(f"{q:.4f}" for q in np.quantile(u, [0.5, 0.9, 0.99]))
        )
    print("G        val acc  val safe  test acc  test safe  moved  test acc per true level")
    for threshold in GRID:
        val = rates(*splits["val"], threshold, hardest)
        test = rates(*splits["test"], threshold, hardest)
        levels = " ".join(f"{k}:{v:.3f}" for k, v in test["per_level"].items())
        print(
            f"{threshold:<8g} {val['accuracy']:.3f}    {val['safe']:.3f}     "
            f"{test['accuracy']:.3f}     {test['safe']:.3f}      {test['moved']:.3f}  {levels}"
        )
    calibrated = {m: calibrated_threshold(*splits["val"], m) for m in MOVED_SHARES}
    print(
        "validation-calibrated G by moved_share: "
        + ", ".join(f"{m:g}: {g:.4f}" for m, g in calibrated.items())
    )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 0)
