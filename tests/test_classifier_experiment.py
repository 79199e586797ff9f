"""+experiment=classifier end to end at CI size: metrics, plots, checkpoints, resume, table."""

from __future__ import annotations

import json
import re

import pytest
import torch
from omegaconf import OmegaConf

from enead.report.table import tabulate

from .conftest import run_cli
from .metrics_doc import documented_patterns, undocumented, unwritten


def run_smoke(run_dir, *overrides):
    return run_cli(
        "-m",
        "enead.train",
        "+experiment=classifier",
        "+smoke=ci",
        f"hydra.run.dir={run_dir}",
        *overrides,
        timeout=300,
    )


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("classifier")
    done = run_smoke(run_dir)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return run_dir, done


def test_metrics_json_has_every_documented_key(smoke_run):
    run_dir, _ = smoke_run
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert len(documented_patterns("classifier")) > 20
    assert not unwritten(metrics, "classifier"), "documented in docs/metrics.md, not written"
    assert not undocumented(metrics, "classifier"), "written, not in docs/metrics.md"
    k = metrics["levels"]
    matrix = metrics["test"]["confusion_matrix"]
    assert len(matrix) == k and sum(map(sum, matrix)) == metrics["dataset"]["test_images"]
    right = sum(matrix[i][i] for i in range(k))
    assert metrics["test"]["accuracy"] == pytest.approx(right / metrics["dataset"]["test_images"])
    assert metrics["flops_per_image"] == pytest.approx(
        metrics["flops"]["encoder"] + 10 * metrics["flops"]["head_per_pass"]
    )
    assert metrics["emulated"] is True
    from enead.classifier.experiment import resolve_precision

    assert metrics["precision"] == resolve_precision("auto", "auto")  # the default, resolved


def test_outputs_and_resume_from_the_last_checkpoint(smoke_run):
    run_dir, _ = smoke_run
    assert (run_dir / "classifier.png").stat().st_size > 10_000
    assert (run_dir / "checkpoints" / "last.ckpt").is_file()
    assert list((run_dir / "logs").rglob("metrics.csv"))
    assert list((run_dir / "tensorboard").rglob("events.out.tfevents.*"))
    # the long parts' progress, with its total, reaches train.log (it went to the bar only)
    log = (run_dir / "train.log").read_text()
    assert re.search(r"rendering images: (\d+) / \1 scenarios \(100 %\)", log)
    assert re.search(r"classifier training: (\d+) / \1 steps \(100 %\), .* ETA 0 s", log)
    # A rerun into the same directory resumes: Lightning restores the finished epoch and
    # trains no further (max_epochs reached), so the run takes no training steps.
    again = run_smoke(run_dir)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "Restoring states from the checkpoint" in again.stdout + again.stderr


def test_two_devices_train_one_model_and_rank_0_alone_writes(smoke_run, tmp_path):
    """Lightning's DDP on two CPU processes (gloo): the training set is sharded (each rank
    takes half the optimiser steps of one device), and only rank 0 evaluates and writes
    metrics.json; the helper rank says so in its own log. The head refit (default) and G's
    calibration on validation save the checkpoint after training, a collective step under
    DDP: every rank takes it (rank 0 alone hung there, then failed)."""
    one_device = json.loads((smoke_run[0] / "metrics.json").read_text())
    done = run_smoke(
        tmp_path,
        "classifier.accelerator=cpu",
        "classifier.devices=2",
        "classifier.strategy=ddp",
        "classifier.mc.threshold_rule=validation",
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["trainer"]["world_size"] == 2
    assert metrics["head_refit"]["epochs"] > 0 and metrics["mc_threshold"]["rule"] == "validation"
    saved = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    assert saved["hyper_parameters"]["mc"]["threshold"] == metrics["mc_threshold"]["G"]
    assert one_device["trainer"]["world_size"] == 1
    images = metrics["dataset"]["train_images"]
    batch = OmegaConf.load(tmp_path / "config_effective.yaml").classifier.batch_size
    per_rank = -(-images // 2)  # DistributedSampler: ceil(n / 2) images each
    assert metrics["trainer"]["optimizer_steps"] == -(-per_rank // batch) * metrics["epochs"]
    assert one_device["trainer"]["optimizer_steps"] == -(-images // batch) * metrics["epochs"]
    helper_logs = list(tmp_path.glob("*_ddp_process_1.log"))
    assert helper_logs, sorted(p.name for p in tmp_path.iterdir())
    helper = helper_logs[0].read_text()
    assert "helper rank of a multi-device run" in helper
    assert "metrics:" not in helper


def test_a_threshold_calibrated_on_validation_is_the_checkpoints_and_the_tests(tmp_path):
    """`classifier.mc.threshold_rule=validation`: G is read off the validation images after
    training, recorded in metrics.json and written into the checkpoint the loop loads; the
    test decisions use it. Without validation images the run is refused before any work.
    The same run refits its head on stage-pooled features (`classifier.head.refit_epochs`,
    `classifier.encoder.stage_pooling`): the refitted head, its input statistics and its
    hyperparameters are the checkpoint's, and G is calibrated on it."""
    import torch

    done = run_smoke(
        tmp_path / "run",
        "classifier.mc.threshold_rule=validation",
        "classifier.head.refit_epochs=2",
        "classifier.encoder.stage_pooling=mean_std",
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    threshold = metrics["mc_threshold"]
    assert threshold["rule"] == "validation" and threshold["moved_share"] == 0.05
    assert threshold["images"] == metrics["dataset"]["val_images"] > 0
    saved = torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=False)
    assert saved["hyper_parameters"]["mc"]["threshold"] == threshold["G"]
    assert saved["hyper_parameters"]["head"]["refit_epochs"] == 2
    assert metrics["head_refit"]["epochs"] == 2
    assert metrics["head_refit"]["images"] == 2 * metrics["dataset"]["train_images"]  # mirrors
    assert float(saved["state_dict"]["head.0.std"].min()) > 0.0
    assert not torch.all(saved["state_dict"]["head.0.mean"] == 0)  # set by the refit
    assert metrics["flops_per_image"] == pytest.approx(
        metrics["flops"]["encoder"] + 10 * metrics["flops"]["head_per_pass"]
    )
    refused = run_smoke(
        tmp_path / "refused", "classifier.mc.threshold_rule=validation", "classifier.val_share=0"
    )
    assert refused.returncode == 2 and "classifier.val_share" in refused.stdout + refused.stderr
    assert not (tmp_path / "refused" / "metrics.json").exists()


def test_a_bad_manifest_is_a_config_message(tmp_path):
    done = run_smoke(tmp_path / "run", f"classifier.manifest={tmp_path / 'none.json'}")
    assert done.returncode != 0
    assert "none.json does not exist" in done.stdout + done.stderr


def test_table_has_a_row_per_job_and_names_a_failed_one(tmp_path):
    for job, metrics in (("0", {"encoder": "swin_t", "test": {"accuracy": 0.5}}), ("1", None)):
        (tmp_path / job).mkdir()
        if metrics:
            (tmp_path / job / "metrics.json").write_text(json.dumps(metrics))
    columns = [
        {"header": "Encoder", "key": "encoder"},
        {"header": "Accuracy (%)", "key": "test.accuracy", "scale": 100.0, "format": ".1f"},
    ]
    reference = {"swin_t": {"accuracy_pct": 94.9}}
    header, rows = tabulate(
        tmp_path,
        columns,
        "encoder",
        reference,
        [{"header": "paper", "key": "accuracy_pct", "format": ".1f"}],
    )
    assert header == ["Encoder", "Accuracy (%)", "paper"]
    assert rows[0] == ["swin_t", "50.0", "94.9"]
    assert rows[1][0] == "job 1: failed (no metrics.json)"


@pytest.mark.parametrize(
    ("accelerator", "cuda", "cuda_bf16", "avx512_bf16", "amx", "expected"),
    [
        ("cpu", False, False, False, False, "32-true"),  # AVX2 only: bf16 would be emulated
        ("cpu", False, False, True, False, "bf16-mixed"),
        ("cpu", False, False, False, True, "bf16-mixed"),
        ("auto", False, False, False, False, "32-true"),
        ("cpu", True, True, False, False, "32-true"),  # asked for the CPU: its own probes
        ("auto", True, True, False, False, "bf16-mixed"),
        ("gpu", True, False, True, True, "16-mixed"),  # a GPU without bf16
    ],
)
def test_precision_auto_follows_the_hardware(
    monkeypatch, accelerator, cuda, cuda_bf16, avx512_bf16, amx, expected
):
    import torch

    from enead.classifier.experiment import resolve_precision

    monkeypatch.setattr(torch.cuda, "is_available", lambda: cuda)
    monkeypatch.setattr(torch.cuda, "is_bf16_supported", lambda *a, **k: cuda_bf16)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)
    assert resolve_precision("auto", accelerator) == expected
    assert resolve_precision("32-true", accelerator) == "32-true"  # an explicit choice stays
