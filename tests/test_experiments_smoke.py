"""Every experiment and every sweep recipe at CI size (+smoke=ci), as a user runs them."""

from __future__ import annotations

import json

import pytest

from enead.sweep import available as available_sweeps
from enead.train import available_experiments

from .conftest import run_cli

# experiments and recipes that drive with earlier stages' outputs (policies, classifier,
# dictionary): test_reproduce runs them with those; here they must name what is missing
NEEDS_INPUTS = {"end_to_end"}
RECIPES_NEEDING_INPUTS = {"end_to_end", "accuracy_requirements"}


@pytest.mark.parametrize("name", sorted(set(available_experiments()) - NEEDS_INPUTS))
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


# recipes of many jobs (decision_agents: 5 agents x 3 seeds) take minutes even at CI size
SLOW_RECIPES = {"decision_agents"}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.slow) if n in SLOW_RECIPES else n
        for n in available_sweeps()
        if n not in RECIPES_NEEDING_INPUTS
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


def test_unknown_sweep_lists_the_recipes():
    done = run_cli("-m", "enead.sweep", "nope")
    assert done.returncode != 0 and "available: " in done.stderr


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
