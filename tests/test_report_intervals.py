"""Claims with intervals: the paired bootstrap against scipy's own, the pooled metrics against
enead.decision.metrics, and verdicts that say "not distinguishable" where noise decides."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from enead.decision.metrics import summarise as pool_episodes
from enead.report import intervals
from enead.report.claims import interval_claims, premises
from enead.report.end_to_end import write_report
from enead.report.summary import PAPER, summarise

KNOBS = {"model": "bevfusion_e", "skip": 0, "interpolation": "linear"}


def route_episodes(rng, n, *, ene_p, ene_d, unsafe=0.02, band="low", seed=0, noise=0.05):
    """n route records as the driving env writes them (the fields the pooling reads)."""
    episodes = []
    for route in range(n):
        steps = int(rng.integers(300, 400))
        distance = steps * 0.1 * 25.0 / 1000.0
        energy_factor = 1.0 + noise * rng.standard_normal()
        episodes.append(
            {
                "route": route,
                "band": band,
                "seed": seed,
                "steps": steps,
                "unsafe_steps": int(rng.binomial(steps, unsafe)),
                "speed_sum": steps * (25.0 + rng.normal()),
                "abs_jerk_sum": steps * abs(rng.normal(0.5, 0.1)),
                "dec_sum": float(rng.uniform(0, 5)),
                "dec_steps": int(rng.integers(0, 20)),
                "collided": False,
                "distance_km": distance,
                "ene_p": ene_p * energy_factor,
                "ene_d": ene_d * (1.0 + noise * rng.standard_normal()),
                "ene_d_steady": ene_d * energy_factor,
            }
        )
    return episodes


def test_the_paired_interval_is_scipys_paired_bootstrap():
    """With one step per route the pooled VEL is a mean, so the comparison is a difference
    of paired means: scipy.stats.bootstrap(paired=True) with the same generator must give
    the same interval."""
    rng = np.random.default_rng(0)
    a_speed, b_speed = rng.normal(25, 2, 40), rng.normal(24, 2, 40)
    a = [{"band": "low", "route": i, "speed_sum": v, "steps": 1} for i, v in enumerate(a_speed)]
    b = [{"band": "low", "route": i, "speed_sum": v, "steps": 1} for i, v in enumerate(b_speed)]
    ours = intervals.compare(a, b, "vel", "difference", seed=3, resamples=999)
    theirs = stats.bootstrap(
        (a_speed, b_speed),
        lambda x, y, axis=-1: x.mean(axis=axis) - y.mean(axis=axis),
        paired=True,
        vectorized=True,
        n_resamples=999,
        method="BCa",
        random_state=np.random.default_rng(3),
    ).confidence_interval
    assert ours["pairs"] == 40
    assert ours["estimate"] == pytest.approx(a_speed.mean() - b_speed.mean())
    assert ours["ci95"] == pytest.approx([theirs.low, theirs.high], rel=1e-12)


def test_pooling_matches_the_env_metrics_module():
    """The same episodes through enead.decision.metrics.summarise (the figures the report's
    tables show) and through the intervals' pooling."""
    from enead.config.schemas import DeviceProfile
    from enead.energy.perception import ene_p_kwh_per_100km

    device = DeviceProfile()
    rng = np.random.default_rng(2)
    episodes = route_episodes(rng, 25, ene_p=0.3, ene_d=15.0)
    for e in episodes:
        e["perception_flops"] = float(rng.uniform(1e13, 5e13))
        e["ene_p"] = ene_p_kwh_per_100km(e["perception_flops"], e["distance_km"], device)
        e["energy_wh"] = e["ene_d"] * e["distance_km"] * 10.0
        e["kinetic_wh"] = (e["ene_d"] - e["ene_d_steady"]) * e["distance_km"] * 10.0
    pooled = pool_episodes(episodes, device)
    for metric in ("ttc_r", "vel", "ac", "dec", "ene_p", "ene_d", "ene_d_steady"):
        assert intervals.pooled(episodes, metric) == pytest.approx(pooled[metric], rel=1e-9)


@pytest.mark.parametrize(
    ("ci95", "direction", "expected"),
    [
        ([2.0, 2.5], ">=", "met"),
        ([1.0, 1.8], ">=", "not met"),
        ([1.5, 2.5], ">=", "not distinguishable"),
        ([-0.3, -0.1], "<=", "met"),
        ([0.1, 0.3], "<=", "not met"),
        ([-0.1, 0.1], "<=", "not distinguishable"),
        ([None, None], "<=", None),
    ],
)
def test_verdicts(ci95, direction, expected):
    bound = 1.9 if direction == ">=" else 0.0
    assert intervals.verdict(ci95, bound, direction) == expected


def test_noise_is_not_distinguishable_and_a_real_difference_is_met():
    """Two frameworks whose Ene-D differs by noise only: the point estimate picks a side, the
    interval does not. A real 3x Ene-P reduction on the same routes: met."""
    rng = np.random.default_rng(4)
    auto = route_episodes(rng, 12, ene_p=0.9, ene_d=15.0, noise=0.2)
    enead = route_episodes(rng, 12, ene_p=0.3, ene_d=15.0, noise=0.2)
    same = intervals.claim(enead, auto, "ene_d_steady", "difference", 0.0, "<=")
    assert same["verdict"] == "not distinguishable"
    assert same["ci95"][0] < 0.0 < same["ci95"][1]
    reduction = intervals.claim(auto, enead, "ene_p", "ratio", 1.9, ">=")
    assert reduction["verdict"] == "met" and reduction["ci95"][0] > 1.9


def test_routes_pair_by_band_route_and_seed_whatever_their_order():
    rng = np.random.default_rng(5)
    a = route_episodes(rng, 6, ene_p=0.5, ene_d=15.0)
    b = [dict(e, ene_p=e["ene_p"] / 2.0) for e in reversed(a[1:])]  # route 0 missing in b
    left, right = intervals.pair_routes(a, b)
    assert len(left) == 5
    assert all(x["route"] == y["route"] for x, y in zip(left, right, strict=True))
    result = intervals.compare(a, b, "ene_p", "ratio")
    assert result["pairs"] == 5 and result["estimate"] == pytest.approx(2.0)
    assert result["ci95"] == pytest.approx([2.0, 2.0])  # the same ratio on every route
    one = intervals.compare(a[:1], a[:1], "ene_p", "ratio")
    assert one["pairs"] == 1 and one["ci95"] == [None, None]  # one pair: no interval


def test_collision_share_interval_is_clopper_pearson():
    low, high = intervals.share_interval(0, 100)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** (1 / 100), rel=1e-6)
    low, high = intervals.share_interval(3, 10)
    assert (low, high) == pytest.approx((0.0667, 0.6525), abs=1e-4)


def framework(name, episodes):
    values = pool_like(episodes)
    return {
        "framework": name,
        "label": name,
        "policy": "rule",
        "perception": {"requirement": 0.74},
        "classifier_rate_hz": None,
        "test": {"overall": values, "bands": {"low": values}},
        "episodes": [
            dict(e, perception_flops=1e12, level_timeline=[], configuration=KNOBS) for e in episodes
        ],
    }


def pool_like(episodes):
    ene_p, ene_d = (intervals.pooled(episodes, m) for m in ("ene_p", "ene_d"))
    return {
        "ene_p": ene_p,
        "ene_d": ene_d,
        "ene_d_steady": intervals.pooled(episodes, "ene_d_steady"),
        "dr": 100.0 / (ene_p + ene_d),
        **{m: intervals.pooled(episodes, m) for m in ("ttc_r", "vel", "ac", "dec")},
        "collisions": 0,
        "episodes": len(episodes),
        "ene_q": 0.0,
        "switches_per_km": 0.0,
        "distance_km": sum(e["distance_km"] for e in episodes),
    }


def test_the_report_judges_each_claim_by_its_interval(tmp_path):
    rng = np.random.default_rng(6)
    runs = {
        "auto": route_episodes(rng, 20, ene_p=0.9, ene_d=15.0, unsafe=0.02),
        "enead": route_episodes(rng, 20, ene_p=0.3, ene_d=15.0, unsafe=0.02),
        "oracle": route_episodes(rng, 20, ene_p=0.28, ene_d=15.0),
    }
    for name, episodes in runs.items():
        folder = tmp_path / "end_to_end" / name
        folder.mkdir(parents=True)
        job = framework(name, episodes)
        if name == "enead":  # the classifier in the loop near chance (the recorded run: 31 %)
            job["in_loop_classifier"] = {"accuracy": 0.31, "per_true_level": {"1": 0.5, "3": 0.02}}
        (folder / "metrics.json").write_text(json.dumps(job))
    claims = interval_claims(runs, PAPER)
    assert claims["ene_p_reduction_vs_auto"]["verdict"] == "met"
    assert claims["oracle_gap"]["verdict"] == "met"  # 0.3 / 0.28 = 1.07 <= 1.15
    assert claims["dr_increase_vs_auto_pct"]["verdict"] in ("not met", "not distinguishable")
    summary = summarise(tmp_path)
    targets = summary["targets"]
    assert targets["ene_p_reduction_vs_auto"]["met"] is True
    assert targets["ttc_r_vs_auto"]["interval"]["pairs"] == 20
    # the same TTC share: the sign of the point estimate is chance, the verdict is not
    assert targets["ttc_r_vs_auto"]["verdict"] == "not distinguishable"
    assert targets["ttc_r_vs_auto"]["met"] is None
    # a verdict says what it rests on: the Oracle gap is met, but on a classifier near chance
    (agreement,) = targets["oracle_gap"]["rests_on"]
    assert agreement["holds"] is False and agreement["measured"]["3"] == 0.02
    (meets,) = targets["ene_p_reduction_vs_auto"]["rests_on"]
    assert meets["holds"] is None  # the run scored no perception NDS: not measured
    assert targets["ttc_r_vs_auto"]["rests_on"] == []
    write_report(tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert "met; its premise fails (below)" in report
    assert "**Ene-P, EneAD / Oracle (x)** rests on: EneAD's in-loop classifier" in report
    assert "| 95 % interval | verdict |" in report
    assert "(20 routes)" in report and "**not distinguishable**" in report
    assert (tmp_path / "figures" / "claims_intervals.png").stat().st_size > 5000
    assert math.isfinite(targets["oracle_gap"]["interval"]["ci95"][1])


def test_agents_are_compared_route_by_route_in_the_decision_section(tmp_path):
    """EneAD's policy against RP-DQN on the same 30 test routes: a clearly lower TTC-R is met,
    the same VEL is within 5 %, and the collision shares differ by noise only."""
    rng = np.random.default_rng(7)
    enead = route_episodes(rng, 30, ene_p=0.3, ene_d=15.0, unsafe=0.01)
    rpdqn = route_episodes(rng, 30, ene_p=0.3, ene_d=15.0, unsafe=0.05)
    enead[3]["collided"] = rpdqn[5]["collided"] = True
    for name, episodes in (("enead", enead), ("rpdqn", rpdqn)):
        folder = tmp_path / "decision" / name
        folder.mkdir(parents=True)
        job = {
            "test": {"overall": pool_like(episodes)},
            "test_ground_truth": {"overall": {"collisions": 0}},
            "training": {"frames": 1000, "seconds": 10.0},
            "episodes": episodes,
        }
        (folder / "metrics.json").write_text(json.dumps(job))
    from enead.report.claims import agent_claims
    from enead.report.summary import load_jobs

    claims = agent_claims(load_jobs(tmp_path / "decision"))["rpdqn"]
    assert claims["ttc_r"]["verdict"] == "met" and claims["ttc_r"]["pairs"] == 30
    assert claims["vel"]["verdict"] == "met"  # the same speeds: within 5 %
    assert claims["collision_share"]["verdict"] == "not distinguishable"
    write_report(tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert "| rpdqn | TTC-R: EneAD - other (%) |" in report


def test_the_shield_is_compared_with_the_same_network_route_by_route(tmp_path):
    """EneAD under the shield against itself on the same 30 routes: 8 collided routes
    without it, 0 with it, is fewer (met); the same speeds are within 5 %; an agent driven
    without the shield has no comparison."""
    rng = np.random.default_rng(3)
    plain = route_episodes(rng, 30, ene_p=0.3, ene_d=15.0, unsafe=0.05)
    shielded = [dict(e, unsafe_steps=e["unsafe_steps"] // 2) for e in plain]
    for e in plain[:8]:
        e["collided"] = True
    for name, test_shielded in (("enead", shielded), ("rpdqn", None)):
        folder = tmp_path / "decision" / name
        folder.mkdir(parents=True)
        job = {
            "test": {"overall": pool_like(plain)},
            "test_shielded": None
            if test_shielded is None
            else {"overall": pool_like(test_shielded), "episodes": test_shielded},
            "training": {"frames": 1000, "seconds": 10.0},
            "episodes": plain,
        }
        (folder / "metrics.json").write_text(json.dumps(job))
    from enead.report.claims import shield_claims
    from enead.report.summary import load_jobs

    claims = shield_claims(load_jobs(tmp_path / "decision"))
    assert list(claims) == ["enead"]
    share = claims["enead"]["collision_share"]
    assert share["estimate"] == pytest.approx(-8 / 30) and share["verdict"] == "met"
    assert claims["enead"]["ttc_r"]["verdict"] == "met" and claims["enead"]["ttc_r"]["pairs"] == 30
    assert claims["enead"]["vel"]["estimate"] == pytest.approx(0.0)
    summary = write_report(tmp_path)
    assert summary["shield_claims"]["enead"]["collision_share"]["verdict"] == "met"
    report = (tmp_path / "report.md").read_text()
    assert "| enead | collided routes: shielded - unshielded (share) | -0.267 |" in report


def test_a_dr_gain_made_by_crashed_drives_fails_its_premise(tmp_path):
    """EneAD and Auto drive alike on the routes neither crashes; on a third of the routes
    Auto crashes early, where its drive's steady Ene-D is high: the DR increase is met
    over all the pairs, not on the whole drives, so its premise fails and the report says
    so. Without a crash both verdicts agree and the premise holds."""
    rng = np.random.default_rng(8)
    auto = route_episodes(rng, 30, ene_p=0.3, ene_d=15.0, noise=0.01)
    enead = [dict(e) for e in auto]
    for e in auto[:10]:
        e.update(collided=True, ene_d_steady=60.0)  # a short drive that ends braking hard
    claims = interval_claims({"enead": enead, "auto": auto}, PAPER)
    assert claims["dr_increase_vs_auto_pct"]["verdict"] == "met"
    whole = claims["dr_increase_vs_auto_pct_whole_drives"]
    assert (whole["pairs"], whole["whole_pairs"]) == (30, 20)
    assert whole["bands"]["low"]["estimate"] == pytest.approx(0.0, abs=1e-9)
    assert whole["verdict"] == "not met"
    for name, episodes in (("enead", enead), ("auto", auto)):
        folder = tmp_path / "end_to_end" / name
        folder.mkdir(parents=True)
        (folder / "metrics.json").write_text(json.dumps(framework(name, episodes)))
    targets = summarise(tmp_path)["targets"]
    _, whole_drives = targets["dr_increase_vs_auto_pct"]["rests_on"]
    assert whole_drives["holds"] is False
    assert whole_drives["measured"]["pairs without a collision"] == 20
    write_report(tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert "rests on: the DR verdict does not rest on the drives a collision cut short" in report
    # the same routes without the crashes: both verdicts are "not met", the premise holds
    for e in auto[:10]:
        e.update(collided=False, ene_d_steady=15.0)
    same = premises(None, None, None, interval_claims({"enead": enead, "auto": auto}, PAPER))
    assert same["dr_increase_vs_auto_pct"][1]["holds"] is True
    # a band whose every pair crashed: the whole drives cannot judge it, so not measured
    high = route_episodes(rng, 6, ene_p=0.3, ene_d=15.0, band="high")
    crashed = [dict(e, collided=True) for e in high]
    claims = interval_claims({"enead": enead + high, "auto": auto + crashed}, PAPER)
    (_, whole_drives) = premises(None, None, None, claims)["dr_increase_vs_auto_pct"]
    assert whole_drives["holds"] is None
    assert whole_drives["measured"]["verdict on them"].startswith("none (a band with too few")
