"""Experiment ``classifier``: the scenario-difficulty classifier, trained and evaluated.

``python -m enead.train +experiment=classifier [classifier/encoder=vit|mobilenet|resnet50]``
builds (or reuses) the labelled images, trains the encoder and head as a LightningModule
(CSV and TensorBoard logs, a progress bar, checkpoints: rerun into the same run directory and
it resumes from ``checkpoints/last.ckpt``), tests with MC dropout and writes metrics.json:
accuracy, the confusion matrix per level, FLOPs per image, Ene-Q at the classification rate,
CPU latency and the paper's uncertainty analysis. Every figure of the embedded world is
emulated: images rendered from SUMO, labels from a detector emulator.
"""

from __future__ import annotations

import logging
import statistics
import time
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from enead.classifier.dataset import ImageManifest, ImageSetSettings, build_image_dataset
from enead.classifier.model import EncoderSettings, HeadSettings, McSettings, OptimSettings
from enead.config.schemas import spec
from enead.utils.progress import lightning_progress
from enead.utils.run import RunContext, run_loggers

log = logging.getLogger(__name__)

CONFIG_KEY = "classifier"
PRECISIONS = ["auto", "32-true", "bf16-mixed", "16-mixed"]


@dataclass
class Settings:
    data: ImageSetSettings = spec(ImageSetSettings(), help="the labelled image dataset")
    manifest: str | None = spec(
        None, help="an image manifest to train on instead of building one (real images)"
    )
    encoder: EncoderSettings = spec(EncoderSettings(), help="the image encoder (config group)")
    head: HeadSettings = spec(HeadSettings(), help="the MLP head")
    mc: McSettings = spec(McSettings(), help="MC-dropout inference")
    optim: OptimSettings = spec(OptimSettings(), help="optimiser")
    epochs: int = spec(8, help="training epochs", min=1)
    batch_size: int = spec(32, help="batch size", min=1)
    val_share: float = spec(
        0.1, help="share of training scenarios held out for validation", min=0.0, exclusive_max=1.0
    )
    precision: str = spec(
        "auto",
        help="Lightning precision; auto = bf16-mixed where the hardware computes bf16 natively "
        "(a GPU with bf16, a CPU with AVX-512 BF16 or AMX), else 32-true on a CPU",
        choices=PRECISIONS,
    )
    gradient_clip_val: float = spec(
        0.0, help="clip the gradient norm at this value (0 = off; Swin's recipe uses 5)", min=0.0
    )
    accelerator: str = spec("auto", help="Lightning accelerator (cpu, gpu, auto)")
    devices: Any = spec(1, help="Lightning devices (a count, a list or 'auto')")
    strategy: str = spec("auto", help="Lightning strategy (ddp for several devices)")
    threads: int = spec(0, help="torch CPU threads (0 = torch's default)", min=0)
    classification_hz: float = spec(
        20.0,
        help="classification rate for Ene-Q (the sensor rate, as Ene-P counts)",
        unit="Hz",
        exclusive_min=0.0,
    )
    latency_runs: int = spec(20, help="timed batch-1 CPU inferences for the latency", min=1)

    def __post_init__(self) -> None:
        if self.mc.threshold_rule == "validation" and self.val_share == 0.0:
            raise ValueError(
                "classifier.mc.threshold_rule = validation calibrates G on the validation "
                "images, and classifier.val_share = 0 holds none out: set val_share > 0 "
                "(default 0.1) or threshold_rule=paper"
            )


def resolve_precision(precision: str, accelerator: str) -> str:
    """Lightning's precision for ``precision``; ``auto`` picks by hardware.

    bf16 autocast on a CPU without native bf16 is emulated: on an AMD EPYC with AVX2 only, a
    Swin-T training step (batch 32, 48 x 96) took 21 s in bf16-mixed against 0.75 s in fp32
    (docs/performance.md). So ``auto`` is bf16-mixed on a CUDA GPU that supports it (else
    16-mixed) and on a CPU with AVX-512 BF16 or AMX tiles, and 32-true on any other CPU.
    """
    if precision != "auto":
        return precision
    on_gpu = accelerator in ("gpu", "cuda") or (accelerator == "auto" and torch.cuda.is_available())
    if on_gpu:
        return "bf16-mixed" if torch.cuda.is_bf16_supported() else "16-mixed"
    native = [
        getattr(torch.cpu, name, lambda: False)()  # private probes: absent means unknown
        for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
    ]
    return "bf16-mixed" if any(native) else "32-true"


def _trainer(context: RunContext, settings: Settings):
    import pytorch_lightning as pl

    loggers = run_loggers(context)
    checkpoints = context.output_dir / "checkpoints"
    return pl.Trainer(
        max_epochs=settings.epochs,
        logger=loggers,
        default_root_dir=context.output_dir,
        callbacks=[
            # last.ckpt links to the newest epoch: one copy of a 300 MB Swin-T state on disk
            pl.callbacks.ModelCheckpoint(dirpath=checkpoints, save_last="link"),
            pl.callbacks.LearningRateMonitor(),
            # the optimizer steps of all epochs with an ETA in train.log, every 30 s (the bar
            # beside it is Lightning's own: it knows the epochs)
            lightning_progress(
                "classifier training",
                "steps",
                total=lambda trainer, module: int(trainer.estimated_stepping_batches),
                done=lambda trainer, module: trainer.global_step,
                bar=False,
            ),
        ],
        precision=resolve_precision(settings.precision, settings.accelerator),
        gradient_clip_val=settings.gradient_clip_val or None,
        accelerator=settings.accelerator,
        devices=settings.devices,
        strategy=settings.strategy,
        enable_progress_bar=True,
        enable_model_summary=False,
        log_every_n_steps=10,
    ), checkpoints / "last.ckpt"


def _mc_test(module, loader) -> tuple[Any, torch.Tensor]:
    from enead.classifier.uncertainty import McDecision

    parts, truth = [], []
    module.eval()
    for images, target in loader:
        parts.append(module.mc_predict(images.to(module.device)))
        truth.append(target)
    cat = {f: torch.cat([getattr(p, f).cpu() for p in parts]) for f in asdict(parts[0])}
    return McDecision(**cat), torch.cat(truth)


def confusion(truth: torch.Tensor, predicted: torch.Tensor, levels: int) -> list[list[int]]:
    """Rows: true level 1..k; columns: predicted level 1..k."""
    matrix = torch.zeros(levels, levels, dtype=torch.long)
    matrix.index_put_((truth, predicted), torch.ones_like(truth), accumulate=True)
    return matrix.tolist()


def scenario_accuracy(decision, truth: torch.Tensor, scenarios: list[str]) -> float:
    """Accuracy per scenario: the argmax of the mean probability over its images."""
    right = []
    for key in dict.fromkeys(scenarios):
        rows = torch.tensor([i for i, s in enumerate(scenarios) if s == key])
        level = decision.mean_probability[rows].mean(dim=0).argmax()
        right.append(bool(level == truth[rows[0]]))
    return sum(right) / len(right)


def condition_oracle_accuracy(manifest: ImageManifest) -> float | None:
    """Accuracy on test images of the majority training level of each (condition, severity,
    density band): how much of the labels the scenario's conditions alone explain."""
    from enead.world.config import density_band

    def cell(s):
        return (s["condition"], s["severity"], density_band(s["density_veh_per_km_lane"]))

    if any("condition" not in s for s in manifest.scenarios):
        return None  # a manifest of real images may not name conditions
    votes: dict[tuple, Counter] = defaultdict(Counter)
    overall: Counter = Counter()
    for s in manifest.scenarios:
        if s["split"] == "train":
            votes[cell(s)][s["level"]] += len(s["images"])
            overall[s["level"]] += len(s["images"])
    right = total = 0
    for s in manifest.scenarios:
        if s["split"] == "test":
            counter = votes.get(cell(s)) or overall
            right += len(s["images"]) * (counter.most_common(1)[0][0] == s["level"])
            total += len(s["images"])
    return right / total if total else None


def cpu_latency_ms(module, image_hw: tuple[int, int], runs: int) -> dict[str, float]:
    """Batch-1 MC inference (encode once, T head passes) on the CPU, in fp32."""
    import copy

    cpu = copy.deepcopy(module).cpu().float().eval()
    image = torch.randint(0, 256, (1, 3, *image_hw), dtype=torch.uint8)
    cpu.mc_predict(image)  # warm-up
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        cpu.mc_predict(image)
        times.append(1000.0 * (time.perf_counter() - start))
    return {"median": statistics.median(times), "p90": float(np.percentile(times, 90))}


def flops_per_image(module, image_hw: tuple[int, int]) -> dict[str, float]:
    """FLOPs (torch's flop counter) of the encoder and of the T head passes, per image."""
    import copy

    from enead.energy.flops import measure_flops

    cpu = copy.deepcopy(module).cpu().float().eval()
    image = torch.zeros(1, 3, *image_hw)
    encoder = measure_flops(cpu.encoder, image)
    head = measure_flops(cpu.head, torch.zeros_like(cpu.encoder(image)))
    passes = cpu.hparams.mc["passes"]
    return {
        "encoder": float(encoder),
        "head_per_pass": float(head),
        "total": float(encoder + passes * head),
    }


def _reference_flops(
    encoder: EncoderSettings, head: HeadSettings, passes: int, levels: int
) -> float:
    """FLOPs per image of the same encoder at its standard 224 x 224 input (comparable with
    published figures)."""
    from enead.classifier.model import create_encoder, make_head, pooled_width
    from enead.energy.flops import measure_flops

    net = create_encoder(
        EncoderSettings(**{**asdict(encoder), "pretrained": False, "pretrained_file": None}),
        (224, 224),
    ).eval()
    width = pooled_width(net, (224, 224))
    mlp = make_head(width, head.hidden, head.dropout, levels).eval()
    return float(
        measure_flops(net, torch.zeros(1, 3, 224, 224))
        + passes * measure_flops(mlp, torch.zeros(1, width))
    )


def _plots(output_dir: Path, matrix: list[list[int]], manifest: ImageManifest) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from enead.classifier.dataset import read_image

    k = manifest.levels
    figure, axes = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1, 2]})
    data = np.array(matrix, dtype=float)
    shares = data / np.maximum(1.0, data.sum(axis=1, keepdims=True))
    axes[0].imshow(shares, cmap="Blues", vmin=0, vmax=1)
    for i in range(k):
        for j in range(k):
            axes[0].text(
                j,
                i,
                int(data[i, j]),
                ha="center",
                va="center",
                color="white" if shares[i, j] > 0.5 else "black",
            )
    axes[0].set_xticks(range(k), [str(i + 1) for i in range(k)])
    axes[0].set_yticks(range(k), [str(i + 1) for i in range(k)])
    axes[0].set_xlabel("predicted level (after the uncertainty override)")
    axes[0].set_ylabel("true level (1 = easiest)")
    axes[0].set_title("test confusion matrix")
    # One test image per level, with its condition: what the classifier sees.
    tiles = []
    for level in range(1, k + 1):
        for s in manifest.scenarios:
            if s["level"] == level and s["images"]:
                path = manifest.path.parent / s["images"][len(s["images"]) // 2]["file"]
                tiles.append(
                    (
                        level,
                        s.get("condition", "?"),
                        s.get("severity", 0),
                        read_image(path, manifest.image_hw),
                    )
                )
                break
    if tiles:
        axes[1].imshow(np.vstack([t[3] for t in tiles]))
        h = manifest.image_hw[0]
        axes[1].set_yticks(
            [h * (i + 0.5) for i in range(len(tiles))],
            [f"level {t[0]}: {t[1]} {t[2]}" for t in tiles],
        )
        axes[1].set_xticks([])
        axes[1].set_title("example images (emulated: rendered SUMO scenes)")
    figure.tight_layout()
    figure.savefig(output_dir / "classifier.png", dpi=110)
    plt.close(figure)


def run(context: RunContext, settings: Settings) -> dict[str, Any] | None:
    from enead.classifier.datamodule import ScenarioImageDataModule

    if settings.threads:
        torch.set_num_threads(settings.threads)
    log.info("torch CPU threads: %d", torch.get_num_threads())
    manifest, stats = _manifest(context, settings)
    encoder = settings.encoder
    if context.smoke:  # a tiny variant of the same architecture
        encoder = EncoderSettings(
            **{**asdict(encoder), "kwargs": {**encoder.kwargs, **encoder.tiny_kwargs}}
        )
    data = ScenarioImageDataModule(manifest, settings.batch_size, settings.val_share, context.seed)
    data.setup()
    module = _module(encoder, settings, manifest, data.train_set.tensors[1])
    trainer, last = _trainer(context, settings)
    start = time.perf_counter()
    trainer.fit(module, datamodule=data, ckpt_path=str(last) if last.is_file() else None)
    train_s = time.perf_counter() - start
    # Every rank refits and calibrates (on the whole, unsharded sets), since saving the
    # checkpoint is collective under DDP; rank 0's module is the one written and evaluated
    refit = None
    if settings.head.refit_epochs:
        from enead.classifier.head_refit import refit_head

        refit = refit_head(
            module, data.train_dataloader(), settings.head.refit_epochs, settings.batch_size,
            context.seed,
        )  # fmt: skip
        trainer.save_checkpoint(last)
    threshold = _threshold(module, data, settings.mc, trainer, last)
    if trainer.global_rank != 0:
        # Lightning's DDP runs this command once per extra device; the replicas hold the
        # same weights after fit, so rank 0 alone evaluates and writes (no racing files)
        return None
    decision, truth = _mc_test(module, data.test_dataloader())
    matrix = confusion(truth, decision.level, manifest.levels)
    flops = flops_per_image(module, manifest.image_hw)
    reference = _reference_flops(encoder, settings.head, settings.mc.passes, manifest.levels)
    _plots(context.output_dir, matrix, manifest)
    metrics = {
        "emulated": True,
        "encoder": encoder.name,
        "timm_name": encoder.timm_name,
        "levels": manifest.levels,
        "image_hw": list(manifest.image_hw),
        "dataset": {
            **stats,
            "manifest": str(manifest.path),
            "train_images": len(data.train_set),
            "val_images": len(data.val_set) if data.val_set is not None else 0,
            "test_images": len(data.test_set),
        },
        "mc_threshold": threshold,
        "head_refit": refit,
        "test": _test_metrics(decision, truth, data.test_scenarios, matrix),
        "reference": {
            "condition_oracle_accuracy": condition_oracle_accuracy(manifest),
        },
        "flops_per_image": flops["total"],
        "flops": flops,
        "flops_per_image_224": reference,
        **_ene_q(context, settings, manifest, flops["total"], reference),
        "cpu_latency_ms": cpu_latency_ms(module, manifest.image_hw, settings.latency_runs),
        "train_s": train_s,
        "epochs": settings.epochs,
        "precision": trainer.precision,  # as resolved (classifier.precision=auto by default)
        # processes that trained (DDP: one per device) and the optimiser steps each took
        "trainer": {"world_size": trainer.world_size, "optimizer_steps": trainer.global_step},
    }
    ene_q = metrics["ene_q_kwh_per_100km"]
    log.info(
        "%s: test accuracy %.3f (argmax %.3f), %.2f GFLOPs/image, Ene-Q %s kWh/100 km",
        encoder.name,
        metrics["test"]["accuracy"],
        metrics["test"]["accuracy_argmax"],
        flops["total"] / 1e9,
        f"{ene_q:.4f}" if ene_q is not None else "n/a",
    )
    return metrics


def _threshold(module, data, mc: McSettings, trainer, last: Path) -> dict[str, Any]:
    """The MC-dropout rule's G: as given, or calibrated on the validation images (then
    written into the module's hyperparameters and the checkpoint, which the loop reads)."""
    if mc.threshold_rule == "paper":
        return {"rule": "paper", "G": mc.threshold, "moved_share": None, "images": None}
    from enead.classifier.uncertainty import calibrated_threshold

    decision, truth = _mc_test(module, data.val_dataloader())
    g = calibrated_threshold(decision, truth, mc.moved_share)
    module.hparams.mc["threshold"] = g
    trainer.save_checkpoint(last)
    log.info("G calibrated on %d validation images: %.4f (paper: 0.02)", len(truth), g)
    return {"rule": "validation", "G": g, "moved_share": mc.moved_share, "images": len(truth)}


def _manifest(context: RunContext, settings: Settings) -> tuple[ImageManifest, dict[str, Any]]:
    """The image dataset: the given manifest (verified), else built (or reused) here."""
    if settings.manifest:
        manifest = ImageManifest.load(settings.manifest)
        manifest.verify()
        return manifest, {}
    return build_image_dataset(
        context.shared["world"],
        context.shared["energy"],
        context.shared["perception"],
        settings.data,
        context.shared["levels"],
        context.seed,
        context.cfg.paths.cache_dir,
    )


def _module(encoder: EncoderSettings, settings: Settings, manifest: ImageManifest, labels):
    """The LightningModule, normalising images with the encoder's pretrained statistics;
    ``labels``: the training images' levels (0-based), for balanced class weights."""
    import timm

    from enead.classifier.model import DifficultyClassifier, balanced_class_weights

    pretrained_cfg = timm.models.get_pretrained_cfg(encoder.timm_name)
    mean = tuple(pretrained_cfg.mean) if pretrained_cfg else (0.485, 0.456, 0.406)
    std = tuple(pretrained_cfg.std) if pretrained_cfg else (0.229, 0.224, 0.225)
    return DifficultyClassifier(
        asdict(encoder),
        asdict(settings.head),
        asdict(settings.mc),
        asdict(settings.optim),
        manifest.levels,
        manifest.image_hw,
        mean,
        std,
        balanced_class_weights(labels, manifest.levels)
        if settings.optim.class_weights == "balanced"
        else None,
    )


def _test_metrics(decision, truth, test_scenarios, matrix) -> dict[str, Any]:
    from enead.classifier.uncertainty import uncertainty_analysis

    return {
        "accuracy": float((decision.level == truth).float().mean()),
        "accuracy_argmax": float((decision.raw_level == truth).float().mean()),
        # safe: a level at or above the true one (a costlier configuration, never a
        # cheaper one than the scene needs)
        "safe_rate": float((decision.level >= truth).float().mean()),
        "safe_rate_argmax": float((decision.raw_level >= truth).float().mean()),
        "scenario_accuracy": scenario_accuracy(decision, truth, test_scenarios),
        "confusion_matrix": matrix,
        "uncertainty": uncertainty_analysis(decision, truth),
    }


def _ene_q(context, settings: Settings, manifest, flops_per_image, reference) -> dict[str, Any]:
    """Ene-Q: the classifier's FLOPs at classification_hz over the distance the dataset's
    scenarios drive, at the run's image size and at the encoders' standard 224 x 224."""
    from enead.energy.perception import ene_p_kwh_per_100km

    seconds = sum(float(s.get("duration_s", 0.0)) for s in manifest.scenarios)
    km = sum(float(s.get("distance_km", 0.0)) for s in manifest.scenarios)
    device, hz = context.shared["device"], settings.classification_hz

    def kwh_per_100km(flops: float) -> float | None:
        return ene_p_kwh_per_100km(flops * hz * seconds, km, device) if km > 0 else None

    return {
        "classification_hz": hz,
        "ene_q_kwh_per_100km": kwh_per_100km(flops_per_image),
        "ene_q_kwh_per_100km_224": kwh_per_100km(reference),
        "device": device.name,
    }
