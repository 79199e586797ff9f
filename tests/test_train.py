"""The entry point: metrics.json, run dirs, seeding, crash handling and multirun behaviour."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from enead.train import train
from enead.utils.run import (
    RunContext,
    guarded,
    lookup_metric,
    standard_start_method,
    stream_seed,
    write_json_atomic,
)

from .conftest import run_cli
from .metrics_doc import documented_patterns, undocumented, unwritten


def test_metrics_json_has_every_documented_key(compose_cfg):
    cfg = compose_cfg("+experiment=energy_budget", "+smoke=ci")
    returned = train(cfg)
    metrics = json.loads((Path(cfg.paths.output_dir) / "metrics.json").read_text())
    assert len(documented_patterns("energy_budget")) > 10
    assert not unwritten(metrics, "energy_budget"), "documented in docs/metrics.md, not written"
    assert not undocumented(metrics, "energy_budget"), "written, not in docs/metrics.md"
    assert returned == {
        "loads.bevfusion_20hz.dr_km_per_kwh": metrics["loads"]["bevfusion_20hz"]["dr_km_per_kwh"]
    }
    assert metrics["smoke"] is True and metrics["duration_s"] == pytest.approx(40.0)


def test_same_seed_same_results_other_seed_other_results(compose_cfg):
    first = train(compose_cfg("+experiment=energy_budget", "+smoke=ci", "seed=3"))
    again = train(compose_cfg("+experiment=energy_budget", "+smoke=ci", "seed=3"))
    other = train(compose_cfg("+experiment=energy_budget", "+smoke=ci", "seed=4"))
    assert first == again
    assert first != other


def test_run_dir_override_and_independence_from_cwd(tmp_path):
    run_dir = tmp_path / "here"
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    done = run_cli(
        "-m",
        "enead.train",
        "+experiment=energy_budget",
        "+smoke=ci",
        f"hydra.run.dir={run_dir}",
        cwd=elsewhere,
    )
    assert done.returncode == 0, done.stderr
    assert {"metrics.json", "train.log", "config_effective.yaml", "energy_budget.png"} <= {
        p.name for p in run_dir.iterdir()
    }
    assert "EneAD" in (run_dir / "train.log").read_text()
    assert list(elsewhere.iterdir()) == []  # nothing written where it was launched


def test_a_crashed_job_is_logged_with_its_config_and_the_multirun_goes_on(tmp_path):
    sweep = tmp_path / "sweep"
    done = run_cli(
        "-m",
        "enead.train",
        "-m",
        "+experiment=energy_budget",
        "+smoke=ci",
        "energy_budget.cycle.file=/no/such/cycle.csv,null",
        f"hydra.sweep.dir={sweep}",
    )
    assert done.returncode == 1  # Hydra reports the failure after running every job
    failed, succeeded = sweep / "0", sweep / "1"
    log = (failed / "train.log").read_text()
    assert "run failed" in log and "/no/such/cycle.csv" in log
    assert "energy_budget:" in log and "seed: 0" in log  # the config is in the log
    assert not (failed / "metrics.json").exists()
    assert (succeeded / "metrics.json").is_file()
    assert "cannot read the driving cycle" in done.stdout + done.stderr


def test_guarded_closes_loggers_and_reraises(tmp_path):
    from omegaconf import OmegaConf

    closed = []
    context = RunContext(cfg=OmegaConf.create({"a": 1}), output_dir=tmp_path, seed=0, smoke=True)
    context.on_close(lambda: closed.append("logger"))
    with pytest.raises(RuntimeError, match="boom"), guarded(context):
        raise RuntimeError("boom")
    assert closed == ["logger"]


def test_random_streams_are_independent_and_reproducible():
    import numpy as np

    a = np.random.default_rng(stream_seed(0, "world")).random(3)
    assert np.array_equal(a, np.random.default_rng(stream_seed(0, "world")).random(3))
    assert not np.array_equal(a, np.random.default_rng(stream_seed(0, "perception")).random(3))
    assert not np.array_equal(a, np.random.default_rng(stream_seed(1, "world")).random(3))


def test_json_is_written_whole_with_nan_as_null(tmp_path):
    path = tmp_path / "m.json"
    write_json_atomic(path, {"x": float("nan"), "y": [1.0, float("inf")]})
    assert json.loads(path.read_text()) == {"x": None, "y": [1.0, None]}
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


def test_atomic_outputs_get_the_mode_any_other_output_gets(tmp_path):
    """metrics.json, summary.json, dictionary.yaml, tables were 0600 (a temporary file's mode)
    beside 0644 outputs; a failed write leaves neither the file nor its temporary."""
    import os

    from enead.report.table import _atomic_write
    from enead.utils.run import atomic_target

    previous = os.umask(0o022)
    try:
        write_json_atomic(tmp_path / "m.json", {})
        _atomic_write(tmp_path / "t.md", "| a |\n")
        (tmp_path / "plain.txt").write_text("")
        with pytest.raises(RuntimeError), atomic_target(tmp_path / "broken.npz") as tmp:
            assert tmp.suffix == ".npz"
            tmp.write_text("half")
            raise RuntimeError("crash mid-write")
    finally:
        os.umask(previous)
    for name in ("m.json", "t.md"):
        mode = (tmp_path / name).stat().st_mode & 0o777
        assert mode == (tmp_path / "plain.txt").stat().st_mode & 0o777 == 0o644, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "plain.txt", "t.md"]


def test_sweep_metric_lookup_names_what_is_missing():
    with pytest.raises(KeyError, match="'loads.x.dr' is not in metrics.json.*available there"):
        lookup_metric({"loads": {"a": {"dr": 1.0}}}, "loads.x.dr")
    with pytest.raises(TypeError, match="not a number"):
        lookup_metric({"name": "abc"}, "name")
    # a null is passed on (a single draw's standard error): the sweeper judges it
    assert lookup_metric({"tune": {"vehicle_nds_sem": None}}, "tune.vehicle_nds_sem") is None


def _child_processes_in_a_job() -> tuple[str | None, int, int | None]:
    """What a launcher job does: a spawn pool (clip workers) and a plain Process given
    torch shared memory (torchrl's collector process)."""
    import multiprocessing
    import operator
    from concurrent.futures import ProcessPoolExecutor

    import torch

    method_before = multiprocessing.get_start_method(allow_none=True)
    standard_start_method()
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        pooled = pool.submit(operator.add, 1, 2).result()
    child = multiprocessing.Process(target=operator.neg, args=(torch.zeros(3).share_memory_(),))
    child.start()
    child.join()
    return method_before, pooled, child.exitcode


def test_a_joblib_launcher_job_can_start_processes_of_its_own():
    """In a loky worker (the joblib launcher's) the default start method is loky's: without
    standard_start_method the pool's child dies at start-up and the Process cannot pickle
    shared memory (both seen in runs)."""
    from joblib import Parallel, delayed

    results = Parallel(n_jobs=2, backend="loky")(
        delayed(_child_processes_in_a_job)() for _ in range(2)
    )
    assert all(before == "loky" for before, _, _ in results)  # the case under test
    assert [(pooled, exitcode) for _, pooled, exitcode in results] == [(3, 0), (3, 0)]


def test_smoke_sizes_are_defaults_the_users_own_values_win_over(compose_cfg):
    """+smoke=ci sizes what the user did not set; an explicit value is kept and validated (it
    used to be replaced silently: total_frames=-5 trained 600 frames, epochs=0 one epoch)."""
    from enead.config import ConfigError
    from enead.train import apply_ci_sizes, load_experiment, validate

    overrides = ["+experiment=classifier", "+smoke=ci", "classifier.epochs=3"]
    cfg = compose_cfg(*overrides)
    experiment = load_experiment(cfg.task)
    apply_ci_sizes(cfg, "classifier", overrides)
    _, settings = validate(cfg, experiment)
    assert settings.epochs == 3  # the user's, not the CI's 1
    assert settings.batch_size == 16  # the CI's, where the user said nothing

    bad = ["+experiment=decision", "+smoke=ci", "decision.training.total_frames=-5"]
    with pytest.raises(ConfigError, match=r"decision\.training\.total_frames = -5"):
        train(compose_cfg(*bad), bad)


def test_a_config_error_exits_2_with_its_message_and_writes_nothing(tmp_path):
    run_dir = tmp_path / "run"
    done = run_cli(
        "-m",
        "enead.train",
        "+experiment=classifier",
        "+smoke=ci",
        "classifier.epochs=0",
        f"hydra.run.dir={run_dir}",
    )
    assert done.returncode == 2, done.stderr
    assert "classifier.epochs = 0" in done.stdout + done.stderr
    assert not (run_dir / "metrics.json").exists()


def test_help_is_a_short_page_of_the_schemas_help_texts_units_and_ranges():
    """--help printed the whole composed config (1,253 lines, the internal `schema` group) and
    none of the schemas' help texts; now a page per experiment from the spec() metadata."""
    page = run_cli("-m", "enead.train", "+experiment=decision", "+smoke=ci", "--help")
    assert page.returncode == 0, page.stderr
    text = page.stdout
    assert len(text.splitlines()) < 300
    assert "decision.training.total_frames = 600  [int, >= 0]" in text  # the CI size, its range
    assert "environment steps of training" in text  # the schema's help text
    assert "decision.env.routes.duration_s = 8.0  [float, s," in text  # with its unit
    assert "agent: enead, pddpg, pdqn, rpdqn, rule" in text  # a group and its options
    assert "schema:" not in text and "output_root:" not in text  # no config dump
    assert "--cfg job" in text  # where the full config is

    index = run_cli("-m", "enead.train", "--help")
    assert index.returncode == 0, index.stderr
    for name in ("classifier", "decision", "end_to_end", "tune"):
        assert f"\n  {name} " in index.stdout
