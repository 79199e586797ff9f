"""The refit step alone on a trained classifier checkpoint: what ``classifier.head.refit_epochs``
does after training, applied to a run that trained without it.

    .venv/bin/python tests/benchmarks/refit_checkpoint.py CHECKPOINT MANIFEST SEED EPOCHS OUT

Loads CHECKPOINT (trained on MANIFEST with ``seed=SEED``), refits its head for EPOCHS epochs
on the frozen encoder's training features with enead.classifier.head_refit.refit_head (the
function the experiment calls, with the run's batch size), and writes OUT, a checkpoint that
``DifficultyClassifier.load_from_checkpoint`` and ``end_to_end.classifier.checkpoint`` read
(its hyperparameters say ``head.refit_epochs``). So a recipe's two steps can be ablated on
one trained encoder. An analysis, not a code path.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch
from override_threshold import load  # this folder (a script)

from enead.classifier.head_refit import refit_head


def main(checkpoint: str, manifest_path: str, seed: int, epochs: int, out: str) -> None:
    module, _, data = load(checkpoint, manifest_path, seed)
    batch_size = 32  # the experiment's default classifier.batch_size
    data.batch_size = batch_size
    print(refit_head(module, data.train_dataloader(), epochs, batch_size, seed))
    saved = torch.load(checkpoint, map_location="cpu", weights_only=False)
    saved["state_dict"] = module.state_dict()
    saved["hyper_parameters"]["head"] = {
        **saved["hyper_parameters"]["head"],
        "refit_epochs": epochs,
    }
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    torch.save(saved, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5])
