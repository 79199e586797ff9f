"""Config composition, schemas and the clear errors bad config gets at start-up."""

from __future__ import annotations

import pytest
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf, open_dict

from enead.config import SHARED_SCHEMAS, ConfigError, config_dir, validate_node
from enead.config.schemas import shared_schema
from enead.train import (
    apply_ci_sizes,
    available_experiments,
    ci_sizes_key,
    load_experiment,
    validate,
)

from .conftest import run_cli

GROUPS = {
    "energy": "energy",
    "device": "device",
    "knobs": "knobs",
    "accuracy": "accuracy",
    "world": "world",
}


@pytest.mark.parametrize("group", sorted(GROUPS))
def test_every_shared_config_file_matches_its_schema(group):
    files = sorted((config_dir() / group).glob("*.yaml"))
    assert files, f"conf/{group}/ is empty"
    for file in files:
        validate_node(OmegaConf.load(file), shared_schema(GROUPS[group]), f"{group}/{file.name}")


def test_paper_knob_space_and_requirements(compose_cfg):
    cfg = compose_cfg("+experiment=energy_budget")
    shared, _ = validate(cfg, load_experiment(cfg.task))
    assert shared["knobs"].size == 80  # 4 models x 10 skips x 2 interpolations
    assert list(shared["accuracy"].thresholds.values()) == pytest.approx(
        [0.69, 0.70, 0.71, 0.72, 0.73, 0.74, 0.75, 0.76]
    )
    assert shared["accuracy"].thresholds[shared["accuracy"].default] == pytest.approx(0.74)


@pytest.mark.parametrize("name", available_experiments())
def test_every_experiment_composes_and_validates(compose_cfg, name):
    for extra in ([], ["+smoke=ci"]):
        cfg = compose_cfg(f"+experiment={name}", *extra)
        experiment = load_experiment(cfg.task)
        apply_ci_sizes(cfg, experiment.CONFIG_KEY, (), ci_sizes_key(experiment))
        validate(cfg, experiment)


def test_schemas_are_in_the_config_store():
    import enead.train  # noqa: F401  (registers the schemas)

    stored = ConfigStore.instance().repo["schema"]
    assert {f"{name}.yaml" for name in SHARED_SCHEMAS} <= set(stored)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["+energy.mas=3"], "energy.mas: unknown key. Allowed keys of energy"),
        (["energy.mass_kg=-5"], "energy.mass_kg = -5.0 kg is out of range: allowed > 0.0"),
        (["energy.propulsion_efficiency=1.5"], "energy.propulsion_efficiency = 1.5 is out of"),
        (["device.eta_gflops_per_joule=abc"], "device.eta_gflops_per_joule: Value 'abc'"),
        (["accuracy.default=A9"], "accuracy: default 'A9' is not one of the thresholds"),
        (["accuracy.thresholds.A1=1.5"], "accuracy.thresholds.A1 = 1.5 is out of range"),
        (["accuracy.metric=iou"], "accuracy.metric = 'iou' is not allowed; choose from"),
        (["knobs.knobs.skip=[0,1,1]"], "knobs: knobs.skip lists a value twice"),
        (["+energy_budget.plots=false"], "energy_budget.plots: unknown key"),
        (["energy_budget.cycle.synthetic.step_s=0"], "energy_budget.cycle.synthetic.step_s = 0.0"),
        (
            ["+energy_budget.perception_loads.x.flops=1"],
            "energy_budget.perception_loads.x.flops: unknown key",
        ),
        (["+typo=1"], "typo: unknown top-level key"),
        (["seed=-1"], "seed = -1: expected a non-negative integer"),
    ],
)
def test_bad_values_fail_at_start_naming_the_key(compose_cfg, overrides, message):
    cfg = compose_cfg("+experiment=energy_budget", *overrides)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        validate(cfg, load_experiment(cfg.task))


def test_smoke_needs_ci_sizes_for_the_experiment(compose_cfg):
    cfg = compose_cfg("+experiment=energy_budget", "+smoke=ci")
    with open_dict(cfg):
        del cfg.ci_sizes["energy_budget"]
    with pytest.raises(ConfigError, match="no CI sizes for experiment 'energy_budget'"):
        apply_ci_sizes(cfg, "energy_budget")


def test_no_experiment_lists_the_choices(compose_cfg):
    cfg = compose_cfg()
    with pytest.raises(ConfigError, match="add \\+experiment=NAME; available: .*energy_budget"):
        load_experiment(cfg.task)


def test_help_and_defaults_tree():
    done = run_cli("-m", "enead.train", "--help")
    assert done.returncode == 0, done.stderr
    assert "experiment" in done.stdout and "device" in done.stdout
    tree = run_cli("-m", "enead.train", "+experiment=energy_budget", "--info", "defaults-tree")
    assert tree.returncode == 0, tree.stderr
    assert "experiment: energy_budget" in tree.stdout and "device: rtx3090" in tree.stdout


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("energy.mass_kg=-1", "energy.mass_kg = -1.0 kg is out of range"),
        ("+energy.mas=3", "energy.mas: unknown key"),
    ],
)
def test_cli_config_error_is_a_message_not_a_traceback(tmp_path, override, message):
    done = run_cli(
        "-m", "enead.train", "+experiment=energy_budget", override, f"hydra.run.dir={tmp_path}"
    )
    assert done.returncode == 2
    assert message in done.stdout + done.stderr
    assert "Traceback" not in done.stdout + done.stderr
    assert not (tmp_path / "metrics.json").exists()


def test_hydra_rejects_overriding_a_missing_key_naming_it(tmp_path):
    done = run_cli(
        "-m",
        "enead.train",
        "+experiment=energy_budget",
        "energy.mas=3",
        f"hydra.run.dir={tmp_path}",
    )
    assert done.returncode == 1
    assert "energy.mas" in done.stderr and "Traceback" not in done.stderr


def test_a_node_validated_again_is_its_own_copy_and_a_changed_one_is_validated_anew(compose_cfg):
    """Validated nodes are kept by content per process (a launcher's worker validates the same
    shared groups in every job): the same content gives an equal, separate object; other
    content is checked again, so a bad value is still named."""
    cfg = compose_cfg("+experiment=energy_budget")
    schema = shared_schema("energy")
    first = validate_node(cfg.energy, schema, "energy")
    second = validate_node(cfg.energy, schema, "energy")
    assert second == first and second is not first
    second.mass_kg = 1.0  # a caller's change does not reach the next caller
    assert validate_node(cfg.energy, schema, "energy") == first
    cfg.energy.mass_kg = -5.0
    with pytest.raises(ConfigError, match=r"energy.mass_kg = -5.0 kg is out of range"):
        validate_node(cfg.energy, schema, "energy")
