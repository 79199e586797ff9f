"""The summary of a reproduction run: its stage folders read once, the frameworks' figures
per band, the claims measured against the paper's, and the diagnostics behind them
(summary.json's content; docs/metrics.md)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from enead.energy.perception import driving_range_km_per_kwh
from enead.pipeline import FRAMEWORKS
from enead.report.claims import (
    agent_claims,
    attach_premises,
    interval_claims,
    judged,
    premises,
    shield_claims,
)

BANDS = ("low", "medium", "high", "overall")
# reproduce --full's end-to-end stage at scale (its own section and summary.json key)
AT_SCALE = "end_to_end_at_scale"
REQUIREMENTS_AT_SCALE = "requirements_at_scale"
# An episode record carries its env's decision period and frames per step; records written
# before 2026-12-18 do not, and their runs used the env's default (0.1 s, two 20 Hz frames).
LEGACY_STEP_S, LEGACY_FRAMES_PER_STEP = 0.1, 2
METRIC_KEYS = (
    "ene_p",
    "ene_d",
    "ene_d_steady",
    "dr",
    "ttc_r",
    "vel",
    "ac",
    "dec",
    "collisions",
    "near_misses",
    "episodes",
    "ene_q",
    "switches_per_km",
    "distance_km",
    "perception_nds",
)
COLUMNS = (  # (key, header, format)
    ("ene_p", "Ene-P (kWh/100 km)", ".4f"),
    ("ene_d", "Ene-D (kWh/100 km)", ".2f"),
    ("ene_d_steady", "Ene-D, kinetic-energy change out", ".2f"),
    ("dr", "DR (km/kWh)", ".3f"),
    ("ttc_r", "TTC-R (%)", ".2f"),
    ("vel", "VEL (m/s)", ".2f"),
    ("ac", "AC (m/s^3)", ".2f"),
    ("dec", "DEC (m/s^2)", ".2f"),
    ("collisions", "collisions", "d"),
    ("near_misses", "near-misses (gap < minGap, no contact)", "d"),
    ("perception_nds", "perception NDS (scored in the loop)", ".3f"),
    ("episodes", "episodes", "d"),
)
PAPER = {
    "ene_p_reduction_vs_auto": (1.9, 3.5),
    "dr_increase_vs_auto_pct": (3.9, 8.5),
    "oracle_gap_max": 1.15,  # the target (the paper reports no Oracle)
    "switches_per_km": 2.3,
    "configurations": {  # the paper's configuration table at A6 (levels 1-4)
        1: "SparseBEV, skip 5, prediction",
        2: "SparseFusion, skip 2, linear",
        3: "SparseFusion, skip 0",
        4: "BEVFusion-e, skip 0",
    },
}


# -- reading the run ----------------------------------------------------------------------
def load_json(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def load_jobs(folder: Path) -> dict[str, dict[str, Any]]:
    """metrics.json of every job folder of a multirun stage, by folder name."""
    if not folder.is_dir():
        return {}
    return {
        p.name: metrics
        for p in sorted(folder.iterdir())
        if p.is_dir() and (metrics := load_json(p / "metrics.json")) is not None
    }


def _band_metrics(test: dict[str, Any]) -> dict[str, dict[str, Any]]:
    out = {band: _pick(values) for band, values in test["bands"].items()}
    out["overall"] = _pick(test["overall"])
    return out


def _pick(values: dict[str, Any]) -> dict[str, Any]:
    return {k: values.get(k) for k in METRIC_KEYS}


def _steady_dr(stats: dict[str, Any]) -> float | None:
    """DR (km/kWh) on perception plus the steady Ene-D (the kinetic-energy change out)."""
    steady = stats.get("ene_d_steady")
    return None if steady is None else driving_range_km_per_kwh(stats["ene_p"], steady)


def _pct(numerator, denominator) -> float | None:
    ratio = _ratio(numerator, denominator)
    return None if ratio is None else 100.0 * (ratio - 1.0)


def _ratio(numerator, denominator) -> float | None:
    if numerator is None or denominator is None or not denominator or math.isnan(denominator):
        return None
    return numerator / denominator


def compare_frameworks(folder: Path) -> dict[str, Any]:
    """The end-to-end comparison of one stage folder of framework jobs (the run's
    ``end_to_end``, or ``end_to_end_at_scale``): :func:`compare_jobs` of its jobs."""
    return compare_jobs(load_jobs(folder))


def compare_jobs(end_to_end: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The frameworks' figures per band, EneAD's ratios to Auto and the Oracle, and the
    paper's claims judged by their paired intervals, with what each rests on; ``end_to_end``:
    each framework job's metrics.json (load_jobs)."""
    frameworks = {name: _band_metrics(metrics["test"]) for name, metrics in end_to_end.items()}
    frameworks = {k: frameworks[k] for k in sorted(frameworks, key=framework_rank)}
    auto, enead, oracle = (frameworks.get(k, {}) for k in ("auto", "enead", "oracle"))
    bands = [b for b in BANDS if b in enead and b in auto]
    reduction = {b: _ratio(auto[b]["ene_p"], enead[b]["ene_p"]) for b in bands}
    # DR as the claim compares it (its interval, enead.report.claims): on the steady Ene-D,
    # the kinetic-energy change over each route out; the raw Ene-D's beside it
    dr_increase = {b: _pct(_steady_dr(enead[b]), _steady_dr(auto[b])) for b in bands}
    dr_increase_raw = {b: _pct(enead[b]["dr"], auto[b]["dr"]) for b in bands}
    # the share of the DR change that perception alone makes: steady Ene-D held at Auto's
    dr_perception = {
        b: _pct(_steady_dr({**auto[b], "ene_p": enead[b]["ene_p"]}), _steady_dr(auto[b]))
        for b in bands
    }
    gap = {
        b: _ratio(enead[b]["ene_p"], oracle[b]["ene_p"])
        for b in BANDS
        if b in enead and b in oracle
    }
    loop = (end_to_end.get("enead") or {}).get("in_loop_classifier")
    claims = interval_claims({k: m.get("episodes") for k, m in end_to_end.items()}, PAPER)
    targets = judged(_targets(frameworks, reduction, dr_increase, gap), claims)
    enead_job = end_to_end.get("enead") or {}
    attach_premises(
        targets,
        premises(
            loop,
            ((frameworks.get("enead") or {}).get("overall") or {}).get("perception_nds"),
            (enead_job.get("perception") or {}).get("requirement"),
            claims,
        ),
    )
    return {
        "frameworks": frameworks,
        "ene_p_reduction_vs_auto": reduction,
        "dr_increase_vs_auto_pct": dr_increase,
        "dr_increase_raw_vs_auto_pct": dr_increase_raw,
        "dr_increase_perception_only_pct": dr_perception,
        "oracle_gap": gap,
        "in_loop_classifier": loop,
        "perception_nds_per_true_level": {
            name: end_to_end[name]["perception_nds_per_true_level"]
            for name in frameworks
            if end_to_end[name].get("perception_nds_per_true_level")
        },
        # the paper's claims, judged by their paired intervals, with what each rests on
        "targets": targets,
    }


FRAMEWORK_KEYS = (  # compare_frameworks' figures, summary.json's top level
    "frameworks",
    "ene_p_reduction_vs_auto",
    "dr_increase_vs_auto_pct",
    "dr_increase_raw_vs_auto_pct",
    "dr_increase_perception_only_pct",
    "oracle_gap",
)


def summarise(root: Path) -> dict[str, Any]:
    """The summary.json content of the run folder ``root``."""
    end_to_end = load_jobs(root / "end_to_end")
    comparison = compare_jobs(end_to_end)
    return {
        "emulated": True,
        "run": root.name,
        **{k: comparison[k] for k in FRAMEWORK_KEYS},
        "requirements": requirements_of(root / "requirements"),
        "in_loop_classifier": comparison["in_loop_classifier"],
        # the one levels artefact every stage read (scenarios stage): definition, retest
        "levels": (load_json(root / "scenarios" / "metrics.json") or {}).get("levels"),
        "perception_nds_per_true_level": comparison["perception_nds_per_true_level"],
        "dictionary_at_requirement": _dictionary_at_requirement(root, end_to_end.get("enead")),
        "decision_claims": agent_claims(load_jobs(root / "decision")),
        "shield_claims": shield_claims(load_jobs(root / "decision")),
        "requirements_met_per_level": tuned_requirements_met(root),
        "targets": comparison["targets"],
        "paper": {k: v for k, v in PAPER.items() if k != "configurations"},
        # reproduce --full: the same comparison on 300 test routes of 2 min (else null)
        "at_scale": compare_frameworks(root / AT_SCALE) if (root / AT_SCALE).is_dir() else None,
        # reproduce --full: A1..A8 on 50 test routes of 2 min each (else null)
        "requirements_at_scale": requirements_of(root / REQUIREMENTS_AT_SCALE)
        if (root / REQUIREMENTS_AT_SCALE).is_dir()
        else None,
    }


def requirements_of(folder: Path) -> dict[str, Any]:
    """{requirement: threshold, drives_of and the pooled figures} of a requirements stage
    folder (one job per requirement A1..A8)."""
    requirements = {}
    for name, metrics in load_jobs(folder).items():
        requirements[name] = {
            "threshold": metrics["perception"]["requirement"],
            # the requirement whose drives these are (the same configuration at every
            # level, enead.pipeline.requirement_drives); null: driven on its own
            "drives_of": metrics.get("drives_of"),
            **_pick(metrics["test"]["overall"]),
        }
    return dict(sorted(requirements.items()))


def diagnose(root: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """This run's own measurements behind each claim against Auto (summary.json
    ``diagnostics``; {} without both frameworks): where EneAD's perception energy goes, what
    of the DR change perception makes, what the two policies do on their own, and SUMO's
    record of each collision."""
    jobs = load_jobs(root / "end_to_end")
    enead, auto = jobs.get("enead"), jobs.get("auto")
    if enead is None or auto is None:
        return {}
    pair = ("enead", "auto")
    requirement = enead["perception"].get("requirement")
    answers = summary["dictionary_at_requirement"]
    missing = sorted(
        (
            lv
            for lv, a in answers.items()
            if a.get("accuracy") is None or a["accuracy"] < requirement
        ),
        key=int,
    )
    overall = {name: summary["frameworks"][name]["overall"] for name in pair}
    decision = load_jobs(root / "decision")
    policies = {}
    for name in pair:
        agent = jobs[name]["policy"]
        metrics = decision.get(agent)
        if metrics is None:
            continue
        test = metrics["test"]["overall"]
        truth = (metrics.get("test_ground_truth") or {}).get("overall", {})
        shielded = (metrics.get("test_shielded") or {}).get("overall", {})
        policies[name] = {
            "agent": agent,
            **{k: test.get(k) for k in ("ttc_r", "vel", "ac", "dec", "collisions")},
            "collisions_ground_truth": truth.get("collisions"),
            "collisions_shielded": shielded.get("collisions"),
        }
    return {
        "ene_p": {
            "requirement": requirement,
            "levels_meeting_requirement": [
                lv for lv in sorted(answers, key=int) if lv not in missing
            ],
            "levels_below_requirement": missing,
            "time_share_at_levels_below_requirement": _time_share_at_levels(
                enead["episodes"], set(missing)
            ),
            "gflops_per_frame": {name: gflops_per_frame(jobs[name]["episodes"]) for name in pair},
        },
        "dr": {
            "perception_only_pct": summary["dr_increase_perception_only_pct"].get("overall"),
            **{
                k: {name: overall[name][k] for name in pair}
                for k in ("ene_d", "ene_d_steady", "vel")
            },
        },
        "policies": policies,
        "collisions": {name: _collision_kinds(jobs[name]["episodes"]) for name in pair},
    }


def gflops_per_frame(episodes: list[dict[str, Any]]) -> float | None:
    """FP32-equivalent GFLOPs per 20 Hz frame over ``episodes`` (classifier included)."""
    frames = sum(e["steps"] * frames_per_step(e) + 1 for e in episodes)  # + the reset's frame
    return sum(e["perception_flops"] for e in episodes) / frames / 1e9 if frames else None


def _time_share_at_levels(episodes: list[dict[str, Any]], levels: set[str]) -> dict[str, Any]:
    """Per density band and overall: the share of driving time at a (predicted) level in
    ``levels``, from the episodes' level timelines (None where no episode has one)."""
    at, total = {}, {}
    for episode in episodes:
        seconds = _level_time(episode)
        if not seconds:
            continue
        for band in (episode["band"], "overall"):
            total[band] = total.get(band, 0.0) + sum(seconds.values())
            at[band] = at.get(band, 0.0) + sum(v for lv, v in seconds.items() if lv in levels)
    return {b: (at[b] / total[b] if total.get(b) else None) for b in BANDS if b in total}


def _collision_kinds(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """SUMO's collision records counted: by type, rear-end ones registered before contact
    (bumper gap above 0: SUMO's minGap rule), and those during a lane change of the ego."""
    records = [e["collision"] for e in episodes if e.get("collision")]
    by_type: dict[str, int] = {}
    for r in records:
        by_type[r["type"]] = by_type.get(r["type"], 0) + 1
    gaps = [r["bumper_gap_m"] for r in records if r.get("bumper_gap_m") is not None]
    return {
        "recorded": len(records),
        "by_type": dict(sorted(by_type.items())),
        "rear_end_before_contact": sum(1 for g in gaps if g > 0.0),
        "during_lane_change": sum(1 for r in records if r.get("ego_changing_lane")),
    }


def _dictionary_at_requirement(root: Path, enead: dict[str, Any] | None) -> dict[str, Any]:
    """{level: {configuration, accuracy}}: the tuning stage's answer at EneAD's requirement
    and the NDS it measured for it on the level's scenarios ({} without both stages)."""
    from enead.tuning.dictionary import tuned_answers

    results = root / "tuning" / "optimization_results.json"
    if enead is None or not results.is_file():
        return {}
    requirement = enead["perception"]["requirement"]
    return {str(k): v for k, v in tuned_answers(results, requirement).items()}


def tuned_requirements_met(root: Path) -> dict[str, Any]:
    """{level: {met, of, best}}: how many of the requirements each tuned level can meet."""
    from enead.tuning.dictionary import requirements_met

    results = root / "tuning" / "optimization_results.json"
    return {str(k): v for k, v in requirements_met(results).items()} if results.is_file() else {}


def framework_rank(name: str) -> tuple[int, str]:
    order = FRAMEWORKS.index(name) if name in FRAMEWORKS else len(FRAMEWORKS)
    return order, name


def _targets(frameworks, reduction, dr_increase, gap) -> dict[str, Any]:
    """The paper's claims (and the issue's Oracle target), measured: overall figures."""
    enead = frameworks.get("enead", {}).get("overall")
    auto = frameworks.get("auto", {}).get("overall")
    if not enead or not auto:
        return {}
    low, high = PAPER["ene_p_reduction_vs_auto"]
    dr_low, dr_high = PAPER["dr_increase_vs_auto_pct"]
    bands = [b for b in ("low", "medium", "high") if reduction.get(b) is not None]
    return {
        "ene_p_reduction_vs_auto": _range_claim([reduction[b] for b in bands], low, high),
        "dr_increase_vs_auto_pct": _range_claim([dr_increase[b] for b in bands], dr_low, dr_high),
        "ttc_r_vs_auto": {
            "enead": enead["ttc_r"],
            "auto": auto["ttc_r"],
            "met": enead["ttc_r"] <= auto["ttc_r"],
        },
        "ac_vs_auto": {"enead": enead["ac"], "auto": auto["ac"], "met": enead["ac"] <= auto["ac"]},
        "dec_vs_auto": {
            "enead": enead["dec"],
            "auto": auto["dec"],
            "met": enead["dec"] <= auto["dec"],
        },
        "no_collisions": {
            "enead": enead["collisions"],
            "auto": auto["collisions"],
            "met": enead["collisions"] == 0,
        },
        "oracle_gap": {
            "measured": gap.get("overall"),
            "target_max": PAPER["oracle_gap_max"],
            "met": (
                None if gap.get("overall") is None else gap["overall"] <= PAPER["oracle_gap_max"]
            ),
        },
    }


def _range_claim(measured: list, low: float, high: float) -> dict[str, Any]:
    """A claimed range against per-band values: met when every band reaches ``low``;
    ``relation`` says per band whether it is below, within or above the range."""
    relation = [
        None if v is None else "below" if v < low else "above" if v > high else "within"
        for v in measured
    ]
    return {
        "measured": measured,
        "paper": [low, high],
        "relation": relation,
        "met": (None not in relation and "below" not in relation) if relation else None,
    }


# -- the episodes' level timelines ------------------------------------------------------


def step_s(episode: dict[str, Any]) -> float:
    """The decision period an episode was driven at (its record's, else the legacy one)."""
    return episode.get("step_s") or LEGACY_STEP_S


def frames_per_step(episode: dict[str, Any]) -> int:
    """Perception frames per decision step of an episode (its record's, else the legacy 2)."""
    return episode.get("frames_per_step") or LEGACY_FRAMES_PER_STEP


def _timeline_seconds(episode: dict[str, Any], key) -> dict[str, float]:
    """Seconds of an episode per ``key(level, knobs)`` of its level timeline's segments
    ({} without a timeline)."""
    timeline = episode.get("level_timeline") or []
    if not timeline:
        return {}
    start = timeline[0][0]
    times = [t - start for t, *_ in timeline] + [episode["steps"] * step_s(episode)]
    out: dict[str, float] = {}
    for (_, level, knobs), begin, end in zip(timeline, times, times[1:], strict=False):
        out[key(level, knobs)] = out.get(key(level, knobs), 0.0) + max(0.0, end - begin)
    return out


def configuration_time(episode: dict[str, Any]) -> dict[str, float]:
    """Seconds of an episode spent in each configuration ("model/skip/interpolation")."""

    def label(knobs):
        return "none" if knobs is None else "{model} skip {skip} {interpolation}".format(**knobs)

    return _timeline_seconds(episode, lambda _, knobs: label(knobs)) or {
        label(episode["configuration"]): episode["steps"] * step_s(episode)
    }


def _level_time(episode: dict[str, Any]) -> dict[str, float]:
    """Seconds of an episode at each level its timeline picked ({} without a timeline)."""
    return _timeline_seconds(episode, lambda level, _: str(level))
