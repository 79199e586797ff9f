"""The ablation of a decision multirun: variants found from the overrides, episodes paired by
training seed and route, intervals that say lower / higher / not distinguishable."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from enead.report import ablation, intervals

SHARED = ["+experiment=decision", "agent=enead"]


def _episodes(rng, routes, *, collide_every, speed):
    out = []
    for route in range(routes):
        steps = 400
        out.append(
            {
                "route": route,
                "band": ("low", "medium", "high")[route % 3],
                "seed": route,
                "steps": steps,
                "unsafe_steps": int(rng.integers(0, 40)),
                "speed_sum": steps * speed[route],
                "abs_jerk_sum": steps * 0.5,
                "dec_sum": 1.0,
                "dec_steps": 4,
                "distance_km": steps * 0.1 * speed[route] / 1000.0,
                "ene_p": 0.1,
                "ene_d_steady": 15.0,
                "collided": collide_every > 0 and route % collide_every == 0,
            }
        )
    return out


def _job(folder, overrides, seed, episodes):
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra/overrides.yaml").write_text(yaml.safe_dump(overrides))
    metrics = {"seed": seed, "episodes": episodes}
    (folder / "metrics.json").write_text(json.dumps(metrics))


@pytest.fixture
def sweep(tmp_path):
    """Two variants x two training seeds; each seed drives the routes at its own speeds, and the
    variant's jobs come in the other seed order than the baseline's."""
    rng = np.random.default_rng(0)
    speeds = {s: rng.uniform(15.0, 30.0, 40) for s in (0, 1)}
    jobs = [
        ("decision.agent.gamma=0.9", 0, 4),
        ("decision.agent.gamma=0.9", 1, 4),
        ("decision.agent.gamma=0.99", 1, 0),  # never collides
        ("decision.agent.gamma=0.99", 0, 0),
    ]
    for number, (variant, seed, every) in enumerate(jobs):
        speed = speeds[seed] * (1.02 if variant.endswith("0.99") else 1.0)
        episodes = _episodes(rng, 40, collide_every=every, speed=speed)
        _job(tmp_path / str(number), SHARED + [variant, f"seed={seed}"], seed, episodes)
    return tmp_path


def test_variants_are_the_overrides_that_vary_without_the_seed(sweep):
    variants, missing = ablation.load_variants(sweep)
    assert sorted(variants) == ["decision.agent.gamma=0.9", "decision.agent.gamma=0.99"]
    assert [len(v) for v in variants.values()] == [2, 2] and missing == []


def test_pairs_join_the_training_seed_so_job_order_does_not_matter(sweep):
    variants, _ = ablation.load_variants(sweep)
    result = ablation.ablation(variants, "decision.agent.gamma=0.9")["episodes"]
    faster = result["decision.agent.gamma=0.99"]["against_baseline"]["vel"]
    # every pair is the same route of the same seed 2 % faster: the change is 2 % exactly
    # (pairing by order alone would match seed 1's routes with seed 0's, and scatter it)
    assert faster["pairs"] == 80
    assert faster["estimate"] == pytest.approx(2.0, abs=1e-9)
    assert faster["ci95"] == pytest.approx([2.0, 2.0], abs=1e-6)
    assert faster["reading"] == ablation.HIGHER


def test_collisions_are_counted_with_their_exact_interval_and_compared(sweep):
    variants, _ = ablation.load_variants(sweep)
    result = ablation.ablation(variants, "decision.agent.gamma=0.9")["episodes"]
    baseline, variant = result["decision.agent.gamma=0.9"], result["decision.agent.gamma=0.99"]
    assert (baseline["collisions"], baseline["routes"]) == (20, 80)
    assert baseline["share_ci95"] == intervals.share_interval(20, 80)
    share = variant["against_baseline"]["collision_share"]
    assert share["estimate"] == pytest.approx(-0.25)
    assert share["ci95"][1] < 0 and share["reading"] == ablation.LOWER
    # TTC-R is noise around the same mean: the interval straddles 0
    assert variant["against_baseline"]["ttc_r"]["reading"] == intervals.UNDECIDED


def test_the_markdown_and_json_are_written_and_a_wrong_baseline_is_refused(sweep, capsys):
    assert ablation.main([str(sweep), "--baseline", "decision.agent.gamma=0.9"]) == 0
    text = (sweep / "ablation.md").read_text()
    assert "20 / 80" in text and "0 / 80" in text and "(baseline)" in text
    assert json.loads((sweep / "ablation.json").read_text())["baseline"].endswith("0.9")
    with pytest.raises(SystemExit) as raised:
        ablation.main([str(sweep), "--baseline", "agent=pdqn"])
    assert raised.value.code == 2
    assert "allowed" in capsys.readouterr().err


def test_a_decision_gym_sweep_compares_the_mean_return_paired_by_episode(tmp_path):
    """Two agents x two seeds on the same evaluation episodes: one agent's return is the
    other's + 0.05 on every episode, so the paired difference is 0.05 with a tight interval
    (unpaired, the episodes' own spread of about 0.3 would swamp it)."""
    rng = np.random.default_rng(1)
    shared = ["+experiment=decision_gym"]
    number = 0
    for seed in (0, 1):
        base = rng.uniform(0.0, 1.0, 60)
        for agent, shift in (("pdqn", 0.0), ("enead", 0.05)):
            episodes = [
                {"episode": i, "seed": 1_000_000 + i, "return": float(b + shift), "steps": 1}
                for i, b in enumerate(base)
            ]
            folder = tmp_path / str(number)
            (folder / ".hydra").mkdir(parents=True)
            (folder / ".hydra/overrides.yaml").write_text(
                yaml.safe_dump(shared + [f"agent={agent}", f"seed={seed}"])
            )
            metrics = {"seed": seed, "env_id": "enead/ParamTarget-v0", "episodes": episodes}
            (folder / "metrics.json").write_text(json.dumps(metrics))
            number += 1
    markdown = ablation.write(tmp_path, "agent=pdqn").read_text()
    result = json.loads((tmp_path / "ablation.json").read_text())
    assert result["kind"] == "gym"
    enead = result["episodes"]["agent=enead"]
    assert enead["routes"] == 120 and "collisions" not in enead
    difference = enead["against_baseline"]["return"]
    assert difference["pairs"] == 120
    assert difference["estimate"] == pytest.approx(0.05, abs=1e-12)
    assert difference["reading"] == "higher"
    assert difference["ci95"][1] - difference["ci95"][0] < 1e-9  # every pair differs by 0.05
    assert "mean return" in markdown and "collided" not in markdown


def test_the_interval_over_training_seeds_covers_the_seed_to_seed_spread(tmp_path):
    """The variant gains +0.2 on seed 0's episodes and loses 0.1 on seed 1's, with little
    episode noise: paired by episode (the networks fixed) its mean +0.05 reads 'higher', but
    over the training seeds the two seeds disagree, so the recipe is not distinguishable."""
    rng = np.random.default_rng(2)
    number = 0
    for seed, gain in ((0, 0.2), (1, -0.1)):
        base = rng.uniform(0.0, 1.0, 100)
        for agent, shift in (("pdqn", 0.0), ("enead", gain)):
            noise = rng.normal(0.0, 0.01, 100)
            episodes = [
                {"episode": i, "seed": i, "return": float(b + shift + e)}
                for i, (b, e) in enumerate(zip(base, noise, strict=True))
            ]
            folder = tmp_path / str(number)
            (folder / ".hydra").mkdir(parents=True)
            (folder / ".hydra/overrides.yaml").write_text(
                yaml.safe_dump(["+experiment=decision_gym", f"agent={agent}", f"seed={seed}"])
            )
            metrics = {"seed": seed, "env_id": "enead/ParamTarget-v0", "episodes": episodes}
            (folder / "metrics.json").write_text(json.dumps(metrics))
            number += 1
    variants, _ = ablation.load_variants(tmp_path)
    result = ablation.ablation(variants, "agent=pdqn")["episodes"]["agent=enead"]
    difference = result["against_baseline"]["return"]
    assert difference["estimate"] == pytest.approx(0.05, abs=0.01)
    assert difference["reading"] == "higher"  # the networks: every pair's own difference
    over_seeds = difference["over_seeds"]
    assert over_seeds["clusters"] == 2 and over_seeds["reading"] == "not distinguishable"
    low, high = over_seeds["ci95"]
    assert low < -0.05 and high > 0.15  # reaches towards each seed's own difference


def test_a_difference_reads_lower_or_higher_only_where_its_interval_excludes_0():
    """Equal drives pair to [0, 0]: no difference (it read "lower" before 2026-12-25)."""
    assert ablation.reading([0.0, 0.0]) == intervals.UNDECIDED
    assert ablation.reading([-0.27, 0.0]) == intervals.UNDECIDED
    assert ablation.reading([0.0, 0.3]) == intervals.UNDECIDED
    assert ablation.reading([-0.27, -0.01]) == ablation.LOWER
    assert ablation.reading([0.01, 0.3]) == ablation.HIGHER
    assert ablation.reading([None, None]) is None
