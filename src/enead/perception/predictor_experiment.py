"""Experiment ``predictor``: train the trajectory predictor of the ``prediction`` knob.

``python -m enead.train +experiment=predictor`` takes the ground-truth tracks of the scenario
dataset (train split for training and validation, test split held out), draws samples with
detector-like noise, trains the network as a LightningModule, and reports its ADE/FDE beside
constant velocity on the held-out tracks, and its FLOPs per predicted object. The trained
weights go to ``<paths.cache_dir>/predictor/current.pt``, where configuration evaluation
finds them (a ``+smoke=ci`` run writes ``smoke.pt`` instead, so it never replaces them); a
killed run resumes from its last Lightning checkpoint.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from enead.config.schemas import spec
from enead.perception.prediction import (
    FEATURES,
    TrackSet,
    TrajectoryNet,
    ade_fde,
    clip_tracks,
    samples,
)
from enead.utils.run import RunContext, atomic_target
from enead.world.dataset import build_dataset
from enead.world.scenario import ScenarioSetSettings

log = logging.getLogger(__name__)

CONFIG_KEY = "predictor"


@dataclass
class Settings:
    dataset: ScenarioSetSettings = spec(ScenarioSetSettings(), help="the scenario dataset")
    train_samples: int = spec(200_000, help="training samples", min=100)
    eval_samples: int = spec(20_000, help="validation and test samples each", min=100)
    hidden: int = spec(64, help="hidden width of the MLP", min=4, max=4096)
    epochs: int = spec(8, help="training epochs", min=1)
    batch_size: int = spec(1024, help="batch size", min=1)
    lr: float = spec(3e-3, help="Adam learning rate", exclusive_min=0.0)
    workers: int = spec(2, help="processes generating missing clips", min=0)


def _module_class():
    import pytorch_lightning as pl

    class TrajectoryModule(pl.LightningModule):
        """MSE on the displacements at every horizon; Adam."""

        def __init__(self, hidden: int, lr: float) -> None:
            super().__init__()
            self.save_hyperparameters()
            self.net = TrajectoryNet(hidden)

        def forward(self, feats: torch.Tensor) -> torch.Tensor:
            return self.net(feats)

        def _loss(self, batch: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
            feats, target = batch
            return torch.nn.functional.mse_loss(self.net(feats), target)

        def training_step(self, batch, batch_index):
            loss = self._loss(batch)
            self.log("train/loss", loss, prog_bar=True)
            return loss

        def validation_step(self, batch, batch_index):
            self.log("val/loss", self._loss(batch), prog_bar=True)

        def configure_optimizers(self):
            return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)

    return TrajectoryModule


def _tracks(records) -> TrackSet:
    xy, velocity = [], []
    for record in records:
        tracks = clip_tracks(record.load())
        xy += tracks.xy
        velocity += tracks.velocity
    return TrackSet(xy, velocity)


def _loader(feats: np.ndarray, target: np.ndarray, batch: int, shuffle: bool, seed: int):
    data = torch.utils.data.TensorDataset(torch.from_numpy(feats), torch.from_numpy(target))
    generator = torch.Generator().manual_seed(seed)
    return torch.utils.data.DataLoader(data, batch_size=batch, shuffle=shuffle, generator=generator)


def save_weights(net: TrajectoryNet, hidden: int, path: Path) -> None:
    with atomic_target(path) as tmp:
        torch.save({"state_dict": net.state_dict(), "hidden": hidden}, tmp)


def run(context: RunContext, settings: Settings) -> dict[str, Any]:
    import pytorch_lightning as pl
    from pytorch_lightning.loggers import CSVLogger, TensorBoardLogger

    step_s = context.shared["world"].step_s
    dataset, _ = build_dataset(
        context.shared["world"],
        settings.dataset,
        context.seed,
        context.shared["energy"],
        context.cfg.paths.cache_dir,
        workers=settings.workers,
    )
    train_tracks, test_tracks = _tracks(dataset.split("train")), _tracks(dataset.split("test"))
    log.info("tracks: %d train, %d held out", len(train_tracks.xy), len(test_tracks.xy))
    train = samples(train_tracks, settings.train_samples, context.rng("predictor", "train"), step_s)
    val = samples(train_tracks, settings.eval_samples, context.rng("predictor", "val"), step_s)
    test = samples(test_tracks, settings.eval_samples, context.rng("predictor", "test"), step_s)

    module = _module_class()(settings.hidden, settings.lr)
    loggers = [
        CSVLogger(context.output_dir, name="logs"),
        TensorBoardLogger(context.output_dir, name="tensorboard"),
    ]
    for logger in loggers:  # closed however the run ends (Lightning finalizes on success)
        context.on_close(lambda logger=logger: logger.finalize("finished"))
    checkpoints = context.output_dir / "checkpoints"
    trainer = pl.Trainer(
        max_epochs=settings.epochs,
        logger=loggers,
        default_root_dir=context.output_dir,
        callbacks=[pl.callbacks.ModelCheckpoint(dirpath=checkpoints, save_last=True)],
        enable_progress_bar=True,
        deterministic=True,
        accelerator="auto",
        devices=1,
        enable_model_summary=False,
    )
    last = checkpoints / "last.ckpt"
    trainer.fit(
        module,
        _loader(train[0], train[1], settings.batch_size, True, context.seed),
        _loader(val[0], val[1], settings.batch_size, False, context.seed),
        ckpt_path=str(last) if last.is_file() else None,
    )

    net = module.net.cpu().eval()
    with torch.no_grad():
        predicted = net(torch.from_numpy(test[0])).numpy()
    learned_ade, learned_fde = ade_fde(predicted, test[1])
    cv_ade, cv_fde = ade_fde(test[3], test[1])
    from enead.energy.flops import measure_flops

    flops = measure_flops(net, torch.zeros(1, FEATURES))
    # a CI-sized run must not replace the predictor that configuration evaluation uses
    name = "smoke.pt" if context.smoke else "current.pt"
    weights = Path(context.cfg.paths.cache_dir) / "predictor" / name
    save_weights(net, settings.hidden, weights)
    save_weights(net, settings.hidden, context.output_dir / "predictor.pt")
    log.info(
        "held-out ADE %.3f m (constant velocity %.3f m), FDE %.3f m (%.3f m)",
        learned_ade,
        cv_ade,
        learned_fde,
        cv_fde,
    )
    return {
        "tracks": {"train": len(train_tracks.xy), "held_out": len(test_tracks.xy)},
        "samples": {"train": settings.train_samples, "test": settings.eval_samples},
        "held_out": {
            "ade_m": learned_ade,
            "fde_m": learned_fde,
            "constant_velocity_ade_m": cv_ade,
            "constant_velocity_fde_m": cv_fde,
            "ade_improvement_pct": 100.0 * (1.0 - learned_ade / cv_ade),
        },
        "flops_per_object": flops,
        "weights": str(weights),
        "final_val_loss": float(trainer.callback_metrics.get("val/loss", float("nan"))),
    }
