"""The scenario-difficulty classifier: a timm encoder, an MLP head with dropout, MC-dropout.

h = Encoder(x); P = softmax(MLP(h)); training minimises -log p_y (cross-entropy). At
inference the encoder runs once and the head T times with its dropout active
(enead.classifier.uncertainty has the decision rule).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pytorch_lightning as pl
import torch
from torch import nn

from enead.classifier.uncertainty import McDecision, mc_dropout_decision
from enead.config.schemas import spec


@dataclass
class EncoderSettings:
    name: str = spec("swin_t", help="short name of the encoder (names the baseline in tables)")
    timm_name: str = spec("swin_tiny_patch4_window7_224", help="timm model name")
    kwargs: dict[str, Any] = spec({}, help="extra timm.create_model kwargs (depths, embed_dim...)")
    tiny_kwargs: dict[str, Any] = spec(
        {}, help="kwargs over `kwargs` for a tiny variant of the architecture (+smoke=ci runs)"
    )
    pretrained: bool = spec(False, help="timm's pretrained weights (needs the hub: internet)")
    pretrained_file: str | None = spec(
        None, help="a local checkpoint loaded as timm's pretrained weights (pretrained_cfg_overlay)"
    )
    stage_pooling: str = spec(
        "mean_std",
        help="what the head sees: `mean_std` (default) = the encoder's pooled features plus "
        "every earlier stage's feature map pooled to its mean and standard deviation over "
        "positions (timm forward_intermediates; no extra encoder compute): global contrast "
        "and brightness, which the last stage's pooled features carry poorly when trained "
        "from scratch (docs/classifier.md); `none` = the pooled features only (the paper's)",
        choices=["none", "mean_std"],
    )


@dataclass
class HeadSettings:
    hidden: list[int] = spec([256, 128, 64], help="hidden units of the MLP's linear layers")
    dropout: float = spec(
        0.5, help="dropout rate (training and MC passes)", min=0.0, exclusive_max=1.0
    )
    refit_epochs: int = spec(
        8,
        help="after training, re-initialise the head behind a fixed standardisation of its "
        "input and fit it for this many epochs on the frozen encoder's features (decoupled "
        "classifier re-training, enead.classifier.head_refit; docs/classifier.md); 0 = the "
        "paper's joint training only",
        min=0,
    )


@dataclass
class McSettings:
    passes: int = spec(10, help="stochastic head passes T", min=1, max=1000)
    threshold: float = spec(0.02, help="uncertainty threshold G (u > G -> hardest level)", min=0.0)
    threshold_rule: str = spec(
        "paper",
        help="where G comes from: `paper` = `threshold` as given (the paper's 0.02); "
        "`validation` = calibrated after training on the validation images, the smallest G "
        "that moves at most `moved_share` of the right answers to the hardest level "
        "(enead.classifier.uncertainty.calibrated_threshold; saved in the checkpoint, which "
        "the loop reads)",
        choices=["paper", "validation"],
    )
    moved_share: float = spec(
        0.05,
        help="threshold_rule `validation`: the share of right validation answers G may move",
        exclusive_min=0.0,
        exclusive_max=1.0,
    )


class StagePooledEncoder(nn.Module):
    """A timm encoder whose pooled features are followed by each earlier stage's mean and
    standard deviation over positions: [pool(last), mean_1, std_1, ..., mean_{S-1},
    std_{S-1}]. The encoder's own forward path, once (``forward_intermediates``)."""

    def __init__(self, encoder: nn.Module) -> None:
        super().__init__()
        self.encoder = encoder
        stages = encoder.feature_info[:-1]
        self.num_features = int(encoder.num_features) + 2 * sum(s["num_chs"] for s in stages)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        final, stages = self.encoder.forward_intermediates(x)
        pooled = [self.encoder.forward_head(final, pre_logits=True)]
        for stage in stages[:-1]:  # NCHW
            flat = stage.flatten(2)
            pooled += [flat.mean(dim=2), flat.std(dim=2)]
        return torch.cat(pooled, dim=1)


def create_encoder(settings: EncoderSettings, image_hw: tuple[int, int]) -> nn.Module:
    """The timm encoder with its classifier removed (``num_classes=0``: pooled features)."""
    import timm

    kwargs: dict[str, Any] = {
        k: list(v) if isinstance(v, tuple) else v for k, v in settings.kwargs.items()
    }
    if settings.pretrained_file:
        from pathlib import Path

        if not Path(settings.pretrained_file).is_file():
            raise FileNotFoundError(
                f"encoder.pretrained_file = {settings.pretrained_file}: no such file"
            )
        kwargs["pretrained_cfg_overlay"] = {"file": str(settings.pretrained_file)}
    pretrained = settings.pretrained or bool(settings.pretrained_file)
    # Transformers fix their token grid at construction (timm: fixed_input_size); build them for
    # the dataset's image size. Convolutional encoders take any size.
    default_cfg = timm.models.get_pretrained_cfg(settings.timm_name)
    if default_cfg is not None and default_cfg.fixed_input_size:
        kwargs.setdefault("img_size", tuple(image_hw))
    encoder = timm.create_model(settings.timm_name, pretrained=pretrained, num_classes=0, **kwargs)
    return StagePooledEncoder(encoder) if settings.stage_pooling == "mean_std" else encoder


def pooled_width(encoder: nn.Module, image_hw: tuple[int, int]) -> int:
    """Width of the encoder's pooled features, read off one blank image: ``num_features``
    for timm's default pooling, twice that for ``global_pool=catavgmax`` (average and max
    concatenated), whatever the encoder keeps its pooling in. In eval mode, so that the
    probe neither moves BatchNorm statistics nor draws drop-path noise from torch's RNG."""
    was_training = encoder.training
    encoder.eval()
    with torch.no_grad():
        width = int(encoder(torch.zeros(1, 3, *image_hw)).shape[1])
    encoder.train(was_training)
    return width


def balanced_class_weights(labels: torch.Tensor, levels: int) -> list[float]:
    """n / (k n_j) per level j of the training labels (0-based): every level's images weigh
    as much in the loss as a whole; a level without images is refused."""
    counts = torch.bincount(labels, minlength=levels)
    if (counts == 0).any():
        missing = [j + 1 for j in range(levels) if counts[j] == 0]
        raise ValueError(f"class_weights balanced: no training image at level(s) {missing}")
    return (len(labels) / (levels * counts.double())).tolist()


def make_head(features: int, hidden: list[int], dropout: float, levels: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    width = features
    for units in hidden:
        layers += [nn.Linear(width, units), nn.ReLU(), nn.Dropout(dropout)]
        width = units
    layers.append(nn.Linear(width, levels))
    return nn.Sequential(*layers)


@dataclass
class OptimSettings:
    lr: float = spec(3e-4, help="AdamW learning rate", exclusive_min=0.0)
    weight_decay: float = spec(0.05, help="decoupled weight decay (AdamW; 0 = Adam)", min=0.0)
    warmup_epochs: float = spec(1.0, help="linear warm-up before the cosine decay", min=0.0)
    label_smoothing: float = spec(0.0, help="cross-entropy label smoothing", min=0.0, max=0.5)
    class_weights: str = spec(
        "none",
        help="cross-entropy class weights: `none` (the paper's plain loss) or `balanced` "
        "(n / (k n_level) of the training images, sklearn's rule: the minority levels' "
        "errors weigh as much as the majority's)",
        choices=["none", "balanced"],
    )
    hflip: float = spec(
        0.5,
        help="probability of mirroring a training image left-right (a mirrored surround view"
        " has the same weather, light and traffic: the same level)",
        min=0.0,
        max=1.0,
    )


class DifficultyClassifier(pl.LightningModule):
    def __init__(
        self,
        encoder: dict[str, Any],
        head: dict[str, Any],
        mc: dict[str, Any],
        optim: dict[str, Any],
        levels: int,
        image_hw: tuple[int, int],
        mean: tuple[float, float, float],
        std: tuple[float, float, float],
        class_weight: list[float] | None = None,
    ) -> None:
        """``class_weight``: the loss's weight per level (``optim.class_weights: balanced``,
        computed from the training images by :func:`balanced_class_weights`), None = 1."""
        super().__init__()
        self.save_hyperparameters()
        # a checkpoint saved before stage pooling existed (4826d99) was the paper's encoder
        encoder = {"stage_pooling": "none", **encoder}
        self.encoder = create_encoder(EncoderSettings(**encoder), tuple(image_hw))
        features = pooled_width(self.encoder, tuple(image_hw))
        self.head = make_head(features, head["hidden"], head["dropout"], levels)
        if head.get("refit_epochs", 0) > 0:  # its statistics are set by the refit, then saved
            from enead.classifier.head_refit import Standardise

            self.head = nn.Sequential(Standardise(features), *self.head)
        self.register_buffer("mean", torch.tensor(mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std).view(1, 3, 1, 1), persistent=False)
        weight = torch.tensor(class_weight, dtype=torch.float32) if class_weight else None
        self.register_buffer("class_weight", weight, persistent=False)

    def normalise(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 (B, 3, H, W) -> the encoder's normalised float input."""
        return (images.float() / 255.0 - self.mean) / self.std

    def encode(self, images: torch.Tensor) -> torch.Tensor:
        return self.encoder(self.normalise(images))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.encode(images))

    def _step(self, batch, stage: str) -> torch.Tensor:
        images, target = batch
        flip = self.hparams.optim.get("hflip", 0.0)  # absent in checkpoints before it existed
        if stage == "train" and flip > 0.0:
            mirrored = torch.rand(images.shape[0], device=images.device) < flip
            images = torch.where(mirrored[:, None, None, None], images.flip(-1), images)
        logits = self(images)
        loss = nn.functional.cross_entropy(
            logits.float(),
            target,
            weight=self.class_weight,
            label_smoothing=self.hparams.optim["label_smoothing"],
        )
        accuracy = (logits.argmax(dim=1) == target).float().mean()
        self.log(f"{stage}/loss", loss, prog_bar=True, on_epoch=True, on_step=stage == "train")
        self.log(f"{stage}/accuracy", accuracy, prog_bar=True, on_epoch=True, on_step=False)
        return loss

    def training_step(self, batch, batch_index):
        return self._step(batch, "train")

    def validation_step(self, batch, batch_index):
        self._step(batch, "val")

    def test_step(self, batch, batch_index):
        self._step(batch, "test")

    @torch.no_grad()
    def mc_predict(self, images: torch.Tensor, threshold: float | None = None) -> McDecision:
        """Encode once, run the head T times with dropout active, apply the paper's rule
        (``threshold``: G, by default the trained model's ``mc.threshold``)."""
        was_training = self.training
        if was_training:  # eval() walks every module: in the loop, the model is in eval
            self.eval()
        features = self.encode(images).float()
        head = self.head.float()  # once, not per pass (it walks the head's modules)
        dropouts = [m for m in head.modules() if isinstance(m, nn.Dropout)]
        for module in dropouts:
            module.train()  # only the head's dropout: the encoder stays deterministic
        passes = self.hparams.mc["passes"]
        try:
            probabilities = torch.stack(
                [torch.softmax(head(features), dim=1) for _ in range(passes)]
            )
        finally:
            if was_training:
                self.train()
            else:
                for module in dropouts:
                    module.eval()
        if threshold is None:
            threshold = self.hparams.mc["threshold"]
        return mc_dropout_decision(probabilities, threshold)

    def configure_optimizers(self):
        optim = self.hparams.optim
        decay, no_decay = [], []
        for name, parameter in self.named_parameters():
            # Norms, biases and position tables are not decayed (timm's and Swin's practice).
            (no_decay if parameter.ndim <= 1 or "position" in name else decay).append(parameter)
        optimizer = torch.optim.AdamW(
            [
                {"params": decay, "weight_decay": optim["weight_decay"]},
                {"params": no_decay, "weight_decay": 0.0},
            ],
            lr=optim["lr"],
        )
        total = max(1, int(self.trainer.estimated_stepping_batches))
        warmup = min(
            total - 1, int(optim["warmup_epochs"] * total / max(1, self.trainer.max_epochs))
        )

        def factor(step: int) -> float:
            if step < warmup:
                return (step + 1) / (warmup + 1)
            progress = (step - warmup) / max(1, total - warmup)
            return 0.5 * (1.0 + torch.cos(torch.tensor(progress * torch.pi)).item())

        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, factor)
        return {
            "optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler, "interval": "step"},
        }
