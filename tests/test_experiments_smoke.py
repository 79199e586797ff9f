"""Every experiment and every sweep recipe at CI size (+smoke=ci), as a user runs them."""

from __future__ import annotations

import json

import pytest

from enead.sweep import available as available_sweeps
from enead.train import available_experiments

from .conftest import run_cli
from .metrics_doc import undocumented

# experiments and recipes that drive with earlier stages' outputs (policies, classifier,
# dictionary): test_reproduce runs them with those; here they must name what is missing
NEEDS_INPUTS = {"end_to_end"}
RECIPES_NEEDING_INPUTS = {"end_to_end", "accuracy_requirements"}
# recipes that test_reproduce's whole pipeline runs at CI size as a stage (decision_policies:
# its decision stage) and checks job by job
RECIPES_RUN_BY_REPRODUCE = {"decision_policies"}
# experiments whose own test file runs this very command and checks its metrics against
# docs/metrics.md (test_classifier_experiment's smoke_run, test_decision_experiment's first
# run): running them here again cost the suite about 75 s
RUN_BY_THEIR_OWN_TESTS = {"classifier", "decision"}


@pytest.mark.parametrize(
    "name", sorted(set(available_experiments()) - NEEDS_INPUTS - RUN_BY_THEIR_OWN_TESTS)
)
def test_experiment_runs_at_ci_size(tmp_path, name):
    done = run_cli(
        "-m",
        "enead.train",
        f"+experiment={name}",
        "+smoke=ci",
        f"hydra.run.dir={tmp_path}",
        timeout=600,  # a hang guard, not a speed check (CI machines may be loaded)
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["smoke"] is True and metrics["experiment"]
    # docs/metrics.md lists every key the run writes (the classifier wrote 7 it did not)
    assert not undocumented(metrics, name), f"written but not in docs/metrics.md ({name})"


# recipes of many jobs (decision_agents: 5 agents x 5 seeds; decision_ablation: 2 x 2, about
# 3 min; gym_agents: 2 x 5) take minutes even at CI size; the ablation's pairing is tested in
# test_report_ablation
SLOW_RECIPES = {"decision_agents", "decision_ablation", "gym_agents"}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.slow) if n in SLOW_RECIPES else n
        for n in available_sweeps()
        if n not in RECIPES_NEEDING_INPUTS | RECIPES_RUN_BY_REPRODUCE
    ],
)
def test_sweep_recipe_runs_at_ci_size(tmp_path, name):
    done = run_cli(
        "-m", "enead.sweep", name, "+smoke=ci", f"hydra.sweep.dir={tmp_path}", timeout=900
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    jobs = sorted(p for p in tmp_path.iterdir() if p.is_dir())
    assert len(jobs) >= 2
    assert all((job / "metrics.json").is_file() for job in jobs)
    if name == "decision_ablation":  # its callback pairs the variants when the sweep ends
        result = json.loads((tmp_path / "ablation.json").read_text())
        assert set(result["episodes"]) == {"decision.agent.gamma=0.9", "decision.agent.gamma=0.99"}
        routes = {len(json.loads((j / "metrics.json").read_text())["episodes"]) for j in jobs}
        assert result["episodes"]["decision.agent.gamma=0.9"]["routes"] == 2 * routes.pop()
    if name == "gym_agents":  # the agents' returns against P-DQN's, paired by episode
        result = json.loads((tmp_path / "ablation.json").read_text())
        assert result["kind"] == "gym" and set(result["episodes"]) == {"agent=pdqn", "agent=enead"}
        assert result["episodes"]["agent=enead"]["against_baseline"]["return"]["pairs"] == 5 * 50


def test_unknown_sweep_lists_the_recipes():
    done = run_cli("-m", "enead.sweep", "nope")
    assert done.returncode == 2 and "available: " in done.stderr  # bad input (docs/cli.md)


@pytest.mark.parametrize(
    ("framework", "missing"),
    [
        ("auto", "end_to_end.policies.rpdqn is not set"),
        ("enead", "end_to_end.classifier.checkpoint"),
        ("oracle", "end_to_end.env.perception.dictionary"),
    ],
)
def test_end_to_end_without_its_inputs_names_the_missing_one(tmp_path, framework, missing):
    done = run_cli(
        "-m",
        "enead.train",
        "+experiment=end_to_end",
        "+smoke=ci",
        f"framework={framework}",
        f"hydra.run.dir={tmp_path}",
        timeout=120,
    )
    assert done.returncode == 2, done.stdout[-2000:] + done.stderr[-2000:]
    assert missing in done.stdout + done.stderr
    assert not (tmp_path / "metrics.json").exists()


@pytest.mark.parametrize("bad", ["dictionary", "checkpoint"])
def test_end_to_end_names_a_corrupt_input_before_it_drives(tmp_path, bad):
    """A truncated dictionary.yaml or a garbage classifier checkpoint: before, an
    AttributeError or torch's weights_only advice, after about 50 s, naming no file."""
    dictionary, checkpoint = tmp_path / "dictionary.yaml", tmp_path / "last.ckpt"
    dictionary.write_text("instances:\n- overrides:\n  - tune.level=1\n  dictionary:\n")
    checkpoint.write_bytes(b"\x80\x04 not a checkpoint")
    overrides = [f"end_to_end.classifier.checkpoint={checkpoint}"]
    if bad == "dictionary":
        overrides.append(f"end_to_end.env.perception.dictionary={dictionary}")
    done = run_cli(
        "-m",
        "enead.train",
        "+experiment=end_to_end",
        "+smoke=ci",
        "framework=enead",
        *overrides,
        f"hydra.run.dir={tmp_path / 'run'}",
        timeout=300,
    )
    output = done.stdout + done.stderr
    assert done.returncode != 0, output[-2000:]
    named = dictionary if bad == "dictionary" else checkpoint
    assert f"{named}" in output, output[-2000:]
    assert "instance 0 is incomplete" in output or bad == "checkpoint"
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_a_configuration_outside_the_knob_space_is_refused_before_any_work(tmp_path):
    """Before, these failed after the dataset work (28-55 s), and distillbev (a zoo model
    outside the knob space) ran and exited 0. One run through the command line; the other
    values through the same check the run makes first (enead.tuning.experiment)."""
    from enead.config import ConfigError, compose_groups
    from enead.tuning.experiment import Settings, check_knobs

    done = run_cli(
        "-m",
        "enead.train",
        "+experiment=tune",
        "tune.skip=12",
        f"hydra.run.dir={tmp_path}",
        timeout=120,
    )
    output = done.stdout + done.stderr
    assert done.returncode == 2, output[-2000:]
    assert "tune.skip = 12 is not in the knob space 'paper'" in output and "allowed" in output
    assert not (tmp_path / "metrics.json").exists()
    _, shared = compose_groups("knobs", "perception")
    for value in ({"model": "yolo"}, {"model": "distillbev"}, {"interpolation": "cubic"}):
        with pytest.raises(ConfigError, match=rf"tune.{next(iter(value))} = .* knob space"):
            check_knobs(Settings(**value), shared["knobs"], shared["perception"])
    check_knobs(Settings(), shared["knobs"], shared["perception"])  # the default is in it


def test_the_two_stage_draws_settings_are_refused_by_name_before_any_work():
    from enead.config import ConfigError
    from enead.tuning.experiment import Settings, check_draws

    for bad in ({"target_sem": 0.002}, {"target_sem": 0.002, "draws": 8, "max_draws": 4}):
        with pytest.raises(ConfigError, match=r"tune.target_sem = 0.002 needs tune.draws >= 2"):
            check_draws(Settings(**bad))
    check_draws(Settings(target_sem=0.002, draws=4))  # the default max_draws, 32
    check_draws(Settings(draws=5))  # no target: exactly 5 draws
