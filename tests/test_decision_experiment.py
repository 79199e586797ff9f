"""`+experiment=decision` as a user runs it: metrics.json, resume, bad input."""

from __future__ import annotations

import json
import re

import pytest

from .conftest import run_cli
from .metrics_doc import undocumented

pytestmark = pytest.mark.sumo


def run(directory, *overrides: str):
    return run_cli(
        "-m",
        "enead.train",
        "+experiment=decision",
        "+smoke=ci",
        f"hydra.run.dir={directory}",
        *overrides,
        timeout=300,
    )


def test_metrics_are_documented_and_a_rerun_resumes(tmp_path):
    first = run(tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["emulated"] is True and metrics["agent"] == "enead"
    assert metrics["smoke"] is True and metrics["experiment"]
    assert not undocumented(metrics, "decision"), "written but not in docs/metrics.md"
    for scope in [metrics["test"]["overall"], *metrics["test"]["bands"].values()]:
        assert {"ttc_r", "vel", "ac", "dec", "collisions", "ene_d", "ene_p"} <= set(scope)
    assert len(metrics["episodes"]) == metrics["test"]["overall"]["episodes"]
    # the same routes once more under the safety shield, aggregated as `test`
    shielded = metrics["test_shielded"]
    assert shielded["overall"]["episodes"] == metrics["test"]["overall"]["episodes"]
    assert set(shielded["overall"]) == set(metrics["test"]["overall"])
    assert isinstance(shielded["collided_routes"], list)
    # each record carries its decision period and frames per step (the report reads them)
    assert {(e["step_s"], e["frames_per_step"]) for e in metrics["episodes"]} == {(0.1, 2)}
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()
    assert (tmp_path / "decision.png").is_file()
    frames, updates = metrics["training"]["frames"], metrics["training"]["updates"]
    policy = (tmp_path / "policy.pt").read_bytes()
    # progress with its total and an ETA reaches train.log (the bar read "Epoch 0/-2 12/--")
    log = (tmp_path / "train.log").read_text()
    assert re.search(r"decision training: \d+ / 600 frames \(\d+ %\), .* elapsed, ETA ", log)
    assert "decision training: 600 / 600 frames (100 %)" in log
    # and the evaluation's, counted by test episode (at scale it runs for half an hour)
    episodes = metrics["test"]["overall"]["episodes"]
    assert f"test episodes: {episodes} / {episodes} episodes (100 %)" in log

    # a finished run rerun: its final checkpoint, so no training again, the same network
    same = run(tmp_path)
    assert same.returncode == 0, same.stderr[-3000:]
    assert "training finished at frame 600 already" in same.stderr + same.stdout
    rerun = json.loads((tmp_path / "metrics.json").read_text())
    assert rerun["training"] == metrics["training"] and rerun["test"] == metrics["test"]
    assert (tmp_path / "policy.pt").read_bytes() == policy

    # a larger budget set on the command line wins over +smoke=ci's size
    again = run(tmp_path, "decision.training.total_frames=1200")
    assert again.returncode == 0, again.stderr[-3000:]
    assert "resuming from" in again.stderr + again.stdout
    resumed = json.loads((tmp_path / "metrics.json").read_text())["training"]
    assert resumed["frames"] >= 1200 > frames
    assert resumed["updates"] > updates  # it went on from the stored updates and buffer
    assert resumed["buffer"] > frames
    assert resumed["seconds"] > metrics["training"]["seconds"]  # both runs' training time
    assert [p.name for p in (tmp_path / "checkpoints").glob("last*.ckpt")] == ["last.ckpt"]
    assert "decision training: 1,200 / 1,200 frames (100 %)" in (tmp_path / "train.log").read_text()


def test_an_unknown_agent_lists_the_choices(tmp_path):
    done = run(tmp_path, "agent=dqn")
    assert done.returncode != 0
    message = done.stderr + done.stdout
    assert "agent" in message and "enead" in message and "pddpg" in message


def test_test_routes_drive_the_same_in_worker_processes(tmp_path):
    """Each episode's randomness is seeded by its route and repeat, not by the process that
    drives it: two evaluation workers give the episodes one process gives."""
    one = run(tmp_path / "one", "agent=rule")
    two = run(tmp_path / "two", "agent=rule", "ci_sizes.decision.eval_workers=2")
    assert one.returncode == 0 and two.returncode == 0, one.stderr[-2000:] + two.stderr[-2000:]
    first, second = (
        json.loads((tmp_path / name / "metrics.json").read_text())["episodes"]
        for name in ("one", "two")
    )
    assert [e["seed"] for e in first] == [e["seed"] for e in second] == [0, 1]
    keys = ("steps", "unsafe_steps", "speed_sum", "perception_flops", "collided")
    assert [{k: e[k] for k in keys} for e in first] == [{k: e[k] for k in keys} for e in second]


def test_the_ground_truth_drive_is_the_run_on_ground_truth(tmp_path):
    """test_ground_truth (the trained network driven once more with the true surroundings)
    equals what a run with ground-truth perception measures as its test; a ground-truth run
    has no second drive."""
    emulated = run(tmp_path / "emulated", "agent=rule")
    truth = run(tmp_path / "truth", "agent=rule", "decision.env.perception.mode=ground_truth")
    assert emulated.returncode == 0 and truth.returncode == 0, emulated.stderr[-2000:]
    first, second = (
        json.loads((tmp_path / name / "metrics.json").read_text()) for name in ("emulated", "truth")
    )
    assert second["test_ground_truth"] is None
    driven = first["test_ground_truth"]
    assert driven.pop("collided_routes") == [
        e["route"] for e in second["episodes"] if e["collided"]
    ]
    assert driven.pop("episodes") == second["episodes"]  # route by route, as the ablation pairs
    assert driven == second["test"]
    assert first["test"]["overall"]["ene_p"] > 0 == second["test"]["overall"]["ene_p"]


def test_a_seed_trains_the_same_run_again_with_the_env_in_process(tmp_path):
    """collector_process=false (the recipes' mode) repeats a seed exactly: the same test
    metrics, episodes and network. (With the collector process, the default, it does not:
    the worker reads the weights while the learner writes them; docs/decision.md.)"""
    overrides = ("decision.training.collector_process=false", "decision.eval_ground_truth=false")
    first = run(tmp_path / "first", *overrides)
    second = run(tmp_path / "second", *overrides)
    assert first.returncode == 0 and second.returncode == 0, first.stderr[-2000:]
    a, b = (
        json.loads((tmp_path / name / "metrics.json").read_text()) for name in ("first", "second")
    )
    assert a["training"]["updates"] > 0  # it learned, so the network's updates are compared
    assert a["test"] == b["test"] and a["episodes"] == b["episodes"]
    assert (tmp_path / "first" / "policy.pt").read_bytes() == (
        tmp_path / "second" / "policy.pt"
    ).read_bytes()


def test_a_run_trains_under_the_shield_and_counts_what_it_changed(tmp_path):
    """decision.training.shield: the collector acts under the shield's checks (here both:
    the longitudinal cap changes many commands), metrics.json names them and counts the
    collected steps whose action the shield changed; an unknown check is refused at start,
    naming the key and the allowed checks."""
    done = run(
        tmp_path / "shielded",
        "decision.training.shield=[longitudinal,lane_change]",
        "decision.training.collector_process=false",
        "decision.eval_ground_truth=false",
        "decision.eval_shielded=false",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    training = json.loads((tmp_path / "shielded" / "metrics.json").read_text())["training"]
    assert training["shield"] == ["longitudinal", "lane_change"]
    assert 0 < training["shield_overrides"] <= training["frames"]
    refused = run(tmp_path / "bad", "decision.training.shield=[brakes]")
    assert refused.returncode != 0
    message = refused.stderr + refused.stdout
    assert (
        "decision.training.shield: ['brakes'] not a check" in message and "lane_change" in message
    )
    assert not (tmp_path / "bad" / "metrics.json").exists()
