"""``make reproduce``: every stage at CI size, handed on stage to stage, cached, reported."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from enead.pipeline.requirement_drives import requirement_thresholds
from enead.reproduce import FRAMEWORKS, REQUIREMENTS, STAGES, main

from .metrics_doc import undocumented, unwritten


def test_the_whole_pipeline_runs_hands_on_its_outputs_caches_and_reports(tmp_path, capsys):
    assert main(["--smoke", "--reports", str(tmp_path)]) == 0
    first = capsys.readouterr().out
    run = tmp_path / "smoke"
    assert all(f"{s.name}: done" in first for s in STAGES)
    for stage in STAGES:
        folders = [run / stage.name / job for job in stage.jobs] or [run / stage.name]
        for folder in folders:
            assert json.loads((folder / "metrics.json").read_text())["smoke"] is True
    # the tuning stage's dictionary reads back as one configuration per level, for the zoo
    from enead.config import compose_groups
    from enead.perception.configuration import Configuration
    from enead.tuning.dictionary import configurations_by_level

    dictionary = run / "tuning" / "dictionary.yaml"
    zoo = compose_groups("perception")[1]["perception"]
    by_level = configurations_by_level(dictionary, 0.74)
    assert len(by_level) == 2  # +smoke=ci tunes two levels
    for knobs in by_level:
        Configuration.from_knobs(knobs, zoo)
    # each answer with the standard error of its NDS over the emulator draws it averaged
    results = yaml.safe_load((run / "tuning" / "optimization_results.yaml").read_text())
    for instance in results["instances"]:
        assert all(isinstance(sem, float) and sem >= 0 for sem in instance["sems"].values())
    # ... the decision stage drove each test route with its level's answer from it
    for agent in ("enead", "rpdqn"):
        decision = json.loads((run / "decision" / agent / "metrics.json").read_text())
        assert decision["agent"] == agent and (run / "decision" / agent / "policy.pt").is_file()
        for episode in decision["episodes"]:
            assert episode["configuration"] == by_level[episode["level"] - 1]
    # ... the Oracle drove each route with its true level's answer, EneAD with the levels its
    # classifier predicted in the loop, the baselines with their fixed configuration
    end_to_end = {
        f: json.loads((run / "end_to_end" / f / "metrics.json").read_text()) for f in FRAMEWORKS
    }
    for episode in end_to_end["oracle"]["episodes"]:
        assert episode["configuration"] == by_level[episode["level"] - 1]
    enead = end_to_end["enead"]
    assert enead["in_loop_classifier"]["classifications"] > 0
    for episode in enead["episodes"]:
        assert sum(episode["predictions"].values()) >= 1
        for _, level, knobs in episode["level_timeline"]:
            assert knobs == by_level[level - 1]
        assert 0 < episode["classifier_flops"] < episode["perception_flops"]
    assert end_to_end["auto"]["perception"]["configurations"] == [
        {"model": "bevfusion", "skip": 0, "interpolation": "linear"}
    ]
    assert {f: end_to_end[f]["policy"] for f in FRAMEWORKS} == {
        **{f: "rpdqn" for f in ("auto", "sparse", "quantize", "distill", "ecofusion")},
        "enead": "enead",
        "oracle": "enead",
    }
    # the report: summary.json with every documented key, each framework and band
    summary = json.loads((run / "summary.json").read_text())
    missing = unwritten(summary, "summary.json")
    assert not missing, f"documented in docs/metrics.md but not in summary.json: {missing}"
    extra = undocumented(summary, "summary.json")
    assert not extra, f"in summary.json but not documented in docs/metrics.md: {extra}"
    assert list(summary["frameworks"]) == list(FRAMEWORKS)
    auto, ours = summary["frameworks"]["auto"], summary["frameworks"]["enead"]
    for band, ratio in summary["ene_p_reduction_vs_auto"].items():
        assert ratio == auto[band]["ene_p"] / ours[band]["ene_p"]
    assert sorted(summary["requirements"]) == list(REQUIREMENTS)
    report = (run / "report.md").read_text()
    figures = re.findall(r"!\[[^]]*\]\((figures/[^)]+)\)", report)
    assert len(figures) >= 5 and all((run / f).is_file() for f in figures)
    for table in ("end_to_end", "requirements", "configurations", "decision"):
        assert (run / "tables" / f"{table}.csv").is_file()
    for stage in STAGES:
        assert f"| {stage.name} | done |" in report
    # a rerun finds every stage cached
    assert main(["--smoke", "--reports", str(tmp_path)]) == 0
    second = capsys.readouterr().out
    assert all(f"{s.name}: cached" in second for s in STAGES)


def test_a_stage_with_other_settings_starts_afresh_and_an_interrupted_one_resumes(tmp_path):
    """A stage folder left by other settings (here: a planted checkpoint and another key) is
    removed before the stage runs, so nothing of it is resumed; a run of the same key that was
    interrupted (its record written, no metrics.json) keeps its folder and resumes there."""
    from enead.reproduce import run_stage

    (energy,) = [s for s in STAGES if s.name == "energy"]
    folder = tmp_path / "energy"
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "checkpoints" / "last.ckpt").write_text("another configuration's weights")
    (folder / "stage.json").write_text(json.dumps({"overrides": ["other"]}) + "\n")
    status, seconds = run_stage(energy, folder, smoke=True)
    assert status == "done" and seconds > 0
    assert not (folder / "checkpoints").exists() and (folder / "metrics.json").is_file()
    # cached, with the time it took when it ran (a resumed reproduction's report keeps it)
    assert run_stage(energy, folder, smoke=True) == ("cached", pytest.approx(seconds))
    # interrupted: same record, metrics.json not yet written, a checkpoint to resume from
    (folder / "metrics.json").unlink()
    (folder / "checkpoints").mkdir()
    (folder / "checkpoints" / "last.ckpt").write_text("this run's weights")
    assert run_stage(energy, folder, smoke=True)[0] == "done"
    assert (folder / "checkpoints" / "last.ckpt").read_text() == "this run's weights"


def test_a_change_of_enead_code_reruns_a_cached_stage(tmp_path, monkeypatch):
    import enead.reproduce as reproduce

    (energy,) = [s for s in STAGES if s.name == "energy"]
    folder = tmp_path / "energy"
    assert reproduce.run_stage(energy, folder, smoke=True)[0] == "done"
    assert reproduce.run_stage(energy, folder, smoke=True)[0] == "cached"
    real = reproduce.code_fingerprint()
    assert real == reproduce.code_fingerprint() and len(real) == 16  # stable
    monkeypatch.setattr(reproduce, "code_fingerprint", lambda: "edited-emulator")
    assert reproduce.run_stage(energy, folder, smoke=True)[0] == "done"


def test_a_run_at_another_seed_passes_it_to_every_experiment_and_caches_apart(tmp_path, capsys):
    """--seed N: every experiment stage runs at seed N (its own cache key); seed 0 adds no
    override, so the default run's keys, and its cached stages, are unchanged."""
    import enead.reproduce as reproduce

    (energy,) = [s for s in STAGES if s.name == "energy"]
    folder = tmp_path / "energy"
    assert reproduce.run_stage(energy, folder, smoke=True)[0] == "done"
    key = json.loads((folder / "stage.json").read_text())
    assert not any(o.startswith("seed=") for o in key["overrides"])
    assert json.loads((folder / "metrics.json").read_text())["seed"] == 0
    assert reproduce.run_stage(energy, folder, smoke=True, seed=3)[0] == "done"
    assert json.loads((folder / "metrics.json").read_text())["seed"] == 3
    assert "seed=3" in json.loads((folder / "stage.json").read_text())["overrides"]
    assert reproduce.run_stage(energy, folder, smoke=True, seed=3)[0] == "cached"
    with pytest.raises(SystemExit):
        reproduce.main(["--seed", "-1", "--reports", str(tmp_path)])
    assert "--seed -1: expected a seed >= 0" in capsys.readouterr().err


def test_the_full_runs_extra_stages_by_recipe_or_module_until_their_table_exists(
    tmp_path, monkeypatch
):
    """--full's stages: a recipe sweep or a command-line module, finished when its table
    file exists (then cached); the commands get the CI sizes, the inputs and the folder."""
    import subprocess

    import enead.reproduce as reproduce

    stages = {s.name: s for s in reproduce.EXTENDED}
    assert list(stages) == [
        "encoders",
        "tuning_study",
        "agents",
        "end_to_end_at_scale",
        "requirements_at_scale",
    ]
    commands = []

    def fake_run(command, *args, **kwargs):  # the stage's job: its table, or its jobs' metrics
        commands.append(command)
        out = [c.split("=", 1)[1] for c in command if c.startswith("hydra.sweep.dir=")]
        folder = Path(out[0] if out else command[command.index("--out") + 1])
        stage = stages[folder.name]
        if stage.marker:
            (folder / stage.marker).write_text("# a table\n")
        driven = [c.split("=", 1)[1].split(",") for c in command if "accuracy.default=" in c]
        for job in driven[0] if driven else stage.jobs:  # requirements: the driven ones
            (folder / job).mkdir()
            metrics = {"perception": {"requirement": thresholds[job]}} if driven else {}
            (folder / job / "metrics.json").write_text(json.dumps(metrics) + "\n")
        return subprocess.CompletedProcess(command, 0)

    thresholds = requirement_thresholds(["+experiment=end_to_end", "+smoke=ci"])

    monkeypatch.setattr(reproduce.subprocess, "run", fake_run)
    (tmp_path / "tuning").mkdir()
    (tmp_path / "tuning" / "dictionary.yaml").write_text("instances: []\n")
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "levels.json").write_text("{}\n")
    for relative in ("decision/enead/policy.pt", "decision/rpdqn/policy.pt"):
        (tmp_path / relative).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / relative).write_bytes(b"policy")
    (tmp_path / "classifier" / "checkpoints").mkdir(parents=True)
    (tmp_path / "classifier" / "checkpoints" / "last.ckpt").write_bytes(b"weights")
    for name in stages:
        assert reproduce.run_stage(stages[name], tmp_path / name, smoke=True)[0] == "done"
        assert reproduce.run_stage(stages[name], tmp_path / name, smoke=True)[0] == "cached"
    encoders, study, agents, at_scale, requirements = commands
    # the requirements A1..A8 on 50 test routes of 2 min, one drive each
    assert "+experiment=end_to_end" in requirements and "end_to_end.repeats=1" in requirements
    assert "env@end_to_end.env=requirements_at_scale" in requirements
    # no dictionary instance (this test's): every requirement has A1's configuration map
    assert "accuracy.default=A1" in requirements
    shared = json.loads((tmp_path / "requirements_at_scale" / "A8" / "metrics.json").read_text())
    assert shared["drives_of"] == "A1"
    # the end-to-end recipe on 300 test routes of 2 min, one drive each, the CI's under smoke
    assert "+experiment=end_to_end" in at_scale and "+smoke=ci" in at_scale
    assert "env@end_to_end.env=test_at_scale" in at_scale and "end_to_end.repeats=1" in at_scale
    policy = f"end_to_end.policies.enead={tmp_path / 'decision' / 'enead' / 'policy.pt'}"
    assert policy in at_scale
    study_folder = str(tmp_path / "tuning_study")
    assert study[1:] == [
        "-m",
        "enead.tuning.study",
        "--smoke",
        "--seeds",
        "2",
        "--levels",
        str(tmp_path / "scenarios" / "levels.json"),
        "--out",
        study_folder,
    ]
    assert "classifier/encoder=swin_t,vit,mobilenet,resnet50" in encoders
    assert "+smoke=ci" in encoders and "+smoke=ci" in agents
    assert f"decision.env.perception.dictionary={tmp_path / 'tuning' / 'dictionary.yaml'}" in agents
    assert "agent=enead,pdqn,rpdqn,pddpg,rule" in agents
    levels = f"levels.file={tmp_path / 'scenarios' / 'levels.json'}"  # the one levels artefact
    assert levels in encoders and levels in agents
    # without --smoke the study takes its 10 seeds (another key: it runs again)
    assert reproduce.run_stage(stages["tuning_study"], Path(study_folder), smoke=False)[0] == "done"
    assert commands[-1][3:5] == ["--seeds", "10"]


def test_the_report_embeds_the_full_runs_tables_and_names_the_command_without_them(tmp_path):
    from enead.report.end_to_end import write_report

    decision = tmp_path / "decision" / "enead"
    decision.mkdir(parents=True)
    test = {"ttc_r": 1.0, "vel": 20.0, "ac": 0.1, "dec": 0.1, "collisions": 0}
    training = {"frames": 10, "seconds": 1.0}
    (decision / "metrics.json").write_text(
        json.dumps({"test": {"overall": test}, "training": training})
    )
    write_report(tmp_path)
    assert "`make reproduce-full`, not part of this run" in (tmp_path / "report.md").read_text()
    (tmp_path / "agents").mkdir()
    (tmp_path / "agents" / "decision_agents.md").write_text(
        "# Robust decision: the agents\n\n| agent | runs |\n|---|---|\n| enead | 3 |\n"
    )
    write_report(tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert "### Robust decision: the agents\n\n| agent | runs |\n|---|---|\n| enead | 3 |" in report
    assert "`make reproduce-full`, not part of this run" not in report
