"""The reproduction report: every stage's results side by side, beside the paper's.

``python -m enead.report reports/<run>`` (``make reproduce`` calls it at the end) reads the
stage folders of a reproduction run and writes into the run folder:

- ``summary.json``, fixed keys (docs/metrics.md): ``frameworks`` -> name -> band (``low``,
  ``medium``, ``high``, ``overall``) -> {ene_p, ene_d, dr, ttc_r, vel, ac, dec, collisions,
  ...}; ``ene_p_reduction_vs_auto``, ``dr_increase_vs_auto_pct`` and ``oracle_gap`` -> band
  -> EneAD's figure; ``requirements`` -> A1..A8 -> {threshold, ene_p, ene_d, ttc_r, ...};
  ``targets`` (measured against the paper's claims); ``diagnostics`` (this run's records
  behind each claim, which the report's "Why" bullets are written from); ``stages``;
- ``report.md`` with every table and each figure embedded, the figures as PNG under
  ``figures/`` and the tables as CSV under ``tables/``.

Every number comes from the stage outputs of this run (emulated perception on the embedded
SUMO world); the paper's figures are quoted beside them, never used to produce them.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

from enead.energy.perception import driving_range_km_per_kwh
from enead.report.claims import (
    agent_claims,
    agent_claims_table,
    claims_table,
    interval_claims,
    judged,
    plot_intervals,
)
from enead.report.markdown import cell as _cell
from enead.report.markdown import table as _table
from enead.report.markdown import write_csv as _csv
from enead.utils.run import write_json_atomic

BANDS = ("low", "medium", "high", "overall")
DECISION_STEP_S = 0.1  # the env's decision period: two 20 Hz perception frames per step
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
    ("perception_nds", "perception NDS (scored in the loop)", ".3f"),
    ("episodes", "episodes", "d"),
)
FRAMEWORK_ORDER = ("auto", "sparse", "quantize", "distill", "ecofusion", "enead", "oracle")
PAPER = {
    "ene_p_reduction_vs_auto": (1.9, 3.5),
    "dr_increase_vs_auto_pct": (3.9, 8.5),
    "oracle_gap_max": 1.15,  # the issue's target (the paper reports no Oracle)
    "switches_per_km": 2.3,
    "configurations": {  # the paper's configuration table at A6 (levels 1-4)
        1: "SparseBEV, skip 5, prediction",
        2: "SparseFusion, skip 2, linear",
        3: "SparseFusion, skip 0",
        4: "BEVFusion-e, skip 0",
    },
}


# -- reading the run ----------------------------------------------------------------------
def _load(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _jobs(folder: Path) -> dict[str, dict[str, Any]]:
    """metrics.json of every job folder of a multirun stage, by folder name."""
    if not folder.is_dir():
        return {}
    return {
        p.name: metrics
        for p in sorted(folder.iterdir())
        if p.is_dir() and (metrics := _load(p / "metrics.json")) is not None
    }


def _band_metrics(test: dict[str, Any]) -> dict[str, dict[str, Any]]:
    out = {band: _pick(values) for band, values in test["bands"].items()}
    out["overall"] = _pick(test["overall"])
    return out


def _pick(values: dict[str, Any]) -> dict[str, Any]:
    return {k: values.get(k) for k in METRIC_KEYS}


def _ratio(numerator, denominator) -> float | None:
    if numerator is None or denominator is None or not denominator or math.isnan(denominator):
        return None
    return numerator / denominator


def summarise(root: Path) -> dict[str, Any]:
    """The summary.json content of the run folder ``root``."""
    end_to_end = _jobs(root / "end_to_end")
    frameworks = {name: _band_metrics(metrics["test"]) for name, metrics in end_to_end.items()}
    frameworks = {k: frameworks[k] for k in sorted(frameworks, key=_framework_rank)}
    auto, enead, oracle = (frameworks.get(k, {}) for k in ("auto", "enead", "oracle"))
    bands = [b for b in BANDS if b in enead and b in auto]
    reduction = {b: _ratio(auto[b]["ene_p"], enead[b]["ene_p"]) for b in bands}
    dr_increase = {}
    for b in bands:
        ratio = _ratio(enead[b]["dr"], auto[b]["dr"])
        dr_increase[b] = None if ratio is None else 100.0 * (ratio - 1.0)
    # the share of the DR change that perception alone makes: Ene-D held at Auto's
    dr_perception = {}
    for b in bands:
        ours = driving_range_km_per_kwh(enead[b]["ene_p"], auto[b]["ene_d"])
        ratio = _ratio(ours, auto[b]["dr"])
        dr_perception[b] = None if ratio is None else 100.0 * (ratio - 1.0)
    gap = {
        b: _ratio(enead[b]["ene_p"], oracle[b]["ene_p"])
        for b in BANDS
        if b in enead and b in oracle
    }
    requirements = {}
    for name, metrics in _jobs(root / "requirements").items():
        overall = metrics["test"]["overall"]
        requirements[name] = {
            "threshold": metrics["perception"]["requirement"],
            **_pick(overall),
        }
    requirements = dict(sorted(requirements.items()))
    loop = (end_to_end.get("enead") or {}).get("in_loop_classifier")
    per_level = {
        name: end_to_end[name]["perception_nds_per_true_level"]
        for name in frameworks
        if end_to_end[name].get("perception_nds_per_true_level")
    }
    return {
        "emulated": True,
        "run": root.name,
        "frameworks": frameworks,
        "ene_p_reduction_vs_auto": reduction,
        "dr_increase_vs_auto_pct": dr_increase,
        "dr_increase_perception_only_pct": dr_perception,
        "oracle_gap": gap,
        "requirements": requirements,
        "in_loop_classifier": loop,
        # the one levels artefact every stage read (scenarios stage): definition, retest
        "levels": (_load(root / "scenarios" / "metrics.json") or {}).get("levels"),
        "perception_nds_per_true_level": per_level,
        "dictionary_at_requirement": _dictionary_at_requirement(root, end_to_end.get("enead")),
        "decision_claims": agent_claims(_jobs(root / "decision")),
        "requirements_met_per_level": _requirements_met(root),
        # the paper's claims, judged by their paired intervals (enead.report.claims)
        "targets": judged(
            _targets(frameworks, reduction, dr_increase, gap),
            interval_claims({k: m.get("episodes") for k, m in end_to_end.items()}, PAPER),
        ),
        "paper": {k: v for k, v in PAPER.items() if k != "configurations"},
    }


def diagnose(root: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """This run's own measurements behind each claim against Auto (summary.json
    ``diagnostics``; {} without both frameworks): where EneAD's perception energy goes, what
    of the DR change perception makes, what the two policies do on their own, and SUMO's
    record of each collision."""
    jobs = _jobs(root / "end_to_end")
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
    decision = _jobs(root / "decision")
    policies = {}
    for name in pair:
        agent = jobs[name]["policy"]
        metrics = decision.get(agent)
        if metrics is None:
            continue
        test = metrics["test"]["overall"]
        truth = (metrics.get("test_ground_truth") or {}).get("overall", {})
        policies[name] = {
            "agent": agent,
            **{k: test.get(k) for k in ("ttc_r", "vel", "ac", "dec", "collisions")},
            "collisions_ground_truth": truth.get("collisions"),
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
            "gflops_per_frame": {name: _gflops_per_frame(jobs[name]["episodes"]) for name in pair},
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


def _gflops_per_frame(episodes: list[dict[str, Any]]) -> float | None:
    """FP32-equivalent GFLOPs per 20 Hz frame over ``episodes`` (classifier included)."""
    frames = sum(e["steps"] * 2 + 1 for e in episodes)  # two frames a step, plus the reset's
    return sum(e["perception_flops"] for e in episodes) / frames / 1e9 if frames else None


def _time_share_at_levels(episodes: list[dict[str, Any]], levels: set[str]) -> dict[str, Any]:
    """Per density band and overall: the share of driving time at a (predicted) level in
    ``levels``, from the episodes' level timelines (None where no episode has one)."""
    at, total = {}, {}
    for episode in episodes:
        seconds = _level_time(episode, DECISION_STEP_S)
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


def _requirements_met(root: Path) -> dict[str, Any]:
    """{level: {met, of, best}}: how many of the requirements each tuned level can meet."""
    from enead.tuning.dictionary import requirements_met

    results = root / "tuning" / "optimization_results.json"
    return {str(k): v for k, v in requirements_met(results).items()} if results.is_file() else {}


def _framework_rank(name: str) -> tuple[int, str]:
    order = FRAMEWORK_ORDER.index(name) if name in FRAMEWORK_ORDER else len(FRAMEWORK_ORDER)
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


# -- writing ------------------------------------------------------------------------------
def _bar_charts(path: Path, frameworks: dict[str, dict[str, Any]]) -> list[str]:
    """The paper's figures: one bar chart per metric, frameworks grouped by density band;
    returns the titles of the visible panels in order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    metrics = [c for c in COLUMNS if c[0] != "episodes"]
    bands = [b for b in BANDS if any(b in f for f in frameworks.values())]
    names = list(frameworks)
    columns = math.ceil(len(metrics) / 2)  # a grid of two rows that fits every metric
    figure, axes = plt.subplots(2, columns, figsize=(3.5 * columns, 7), squeeze=False)
    width = 0.8 / max(1, len(names))
    for axis, (key, header, _) in zip(axes.flat, metrics, strict=False):
        for offset, name in enumerate(names):
            values = [frameworks[name].get(b, {}).get(key) for b in bands]
            values = [np.nan if v is None else v for v in values]
            axis.bar(
                np.arange(len(bands)) + (offset - (len(names) - 1) / 2) * width,
                values,
                width=width,
                label=name,
            )
        axis.set_xticks(range(len(bands)), bands)
        axis.set_title(header)
    for axis in axes.flat[len(metrics) :]:  # an odd count leaves one panel empty
        axis.axis("off")
    axes.flat[0].legend(fontsize=7, ncol=2)
    figure.suptitle("End to end per density band (embedded SUMO world, emulated perception)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return [axis.get_title() for axis in axes.flat if axis.axison]


def _requirement_plot(path: Path, requirements: dict[str, dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(requirements)
    figure, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for axis, (key, header) in zip(
        axes,
        (("ene_p", "Ene-P (kWh/100 km)"), ("ene_d", "Ene-D (kWh/100 km)"), ("ttc_r", "TTC-R (%)")),
        strict=True,
    ):
        values = [requirements[n].get(key) for n in names]
        axis.plot(names, [math.nan if v is None else v for v in values], "o-")
        axis.set_title(header)
        axis.set_xlabel("accuracy requirement")
    figure.suptitle("EneAD end to end at the accuracy requirements A1..A8")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _tuning_curve(path: Path, results: dict[str, Any]) -> None:
    """Normalised hypervolume of each level's evaluations so far (BO with meta-surrogate)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from enead.tuning.ehvi import hypervolume

    figure, axis = plt.subplots(figsize=(6, 3.8))
    for instance in results.get("instances", []):
        points = [
            (h["values"]["flops_per_s"], h["values"]["vehicle_nds"])
            for h in instance["history"]
            if h["status"] == "ok"
        ]
        if len(points) < 2:
            continue
        values = np.array(points, dtype=float)
        scale = np.array([values[:, 0].max(), 1.0])
        # minimise both: FLOPs / max and 1 - NDS, reference point (1.1, 1.1)
        normal = np.column_stack([values[:, 0] / scale[0], 1.0 - values[:, 1]])
        curve = [hypervolume(normal[: i + 1], np.array([1.1, 1.1])) for i in range(len(normal))]
        curve = np.array(curve) / max(curve[-1], 1e-12)
        axis.plot(np.arange(1, len(curve) + 1), curve, label=" ".join(instance["overrides"]))
    axis.set_xlabel("evaluations")
    axis.set_ylabel("hypervolume / final")
    axis.set_title(f"tuning curves ({results.get('method')}, meta={results.get('meta')})")
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _embed_table(lines: list[str], path: Path) -> bool:
    """Append a stage's markdown table (``make reproduce-full``), its title as a sub-heading;
    False when the stage did not run."""
    if not path.is_file():
        return False
    text = path.read_text().strip().splitlines()
    title = text[0].lstrip("# ").strip() if text and text[0].startswith("#") else path.stem
    body = text[1:] if text and text[0].startswith("#") else text
    while body and not body[0].strip():
        body = body[1:]
    lines += [f"### {title}", "", *body, ""]
    return True


def _figure(lines: list[str], name: str, caption: str) -> None:
    lines += [f"![{caption}](figures/{name})", "", f"*{caption}*", ""]


def write_report(root: Path, stages: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """Write summary.json, report.md, figures/ and tables/ into ``root``; returns the summary."""
    root = Path(root)
    summary = summarise(root)
    summary["diagnostics"] = diagnose(root, summary)
    summary["stages"] = stages or {}
    figures, tables = root / "figures", root / "tables"
    figures.mkdir(parents=True, exist_ok=True)
    tables.mkdir(parents=True, exist_ok=True)
    lines = [
        f"# EneAD reproduction: {root.name}",
        "",
        "Every number below was measured by this run on EneAD's embedded world: real SUMO traffic "
        "at 20 Hz, **emulated** detectors calibrated to published figures "
        "(docs/perception.md), energy by SUMO's EV model and FLOPs / eta. The paper's figures "
        "(CARLA, real detectors) are quoted beside them and were not used to produce them.",
        "",
    ]
    if stages:
        lines += ["## Stages", ""]
        lines += _table(
            ["stage", "status", "seconds", "outputs"],
            [
                [name, s["status"], _cell(s.get("seconds"), ".0f"), f"[{name}/]({name}/)"]
                for name, s in stages.items()
            ],
        )
    _end_to_end_section(lines, root, summary, figures, tables)
    _requirements_section(lines, summary, figures, tables)
    _classifier_section(lines, root, figures)
    _tuning_section(lines, root, figures, tables)
    _decision_section(lines, root, summary, figures, tables)
    text = "\n".join(lines) + "\n"
    write_json_atomic(root / "summary.json", summary)
    tmp = root / ".report.md.tmp"
    tmp.write_text(text)
    tmp.replace(root / "report.md")
    return summary


def _end_to_end_section(lines, root, summary, figures, tables) -> None:
    frameworks = summary["frameworks"]
    lines += ["## End to end: EneAD against the paper's baselines", ""]
    if not frameworks:
        lines += ["The end_to_end stage has no results in this run.", ""]
        return
    jobs = _jobs(root / "end_to_end")
    lines += _table(
        ["framework", "what", "policy", "episodes"],
        [
            [
                name,
                jobs[name]["label"],
                jobs[name]["policy"],
                str(jobs[name]["test"]["overall"]["episodes"]),
            ]
            for name in frameworks
        ],
    )
    header = ["framework", "band"] + [c[1] for c in COLUMNS]
    rows, csv_rows = [], []
    for name, bands in frameworks.items():
        for band in BANDS:
            if band not in bands:
                continue
            values = bands[band]
            rows.append([name, band] + [_cell(values[k], f) for k, _, f in COLUMNS])
            csv_rows.append([name, band] + [values[k] for k, _, _ in COLUMNS])
    lines += _table(header, rows)
    _csv(tables / "end_to_end.csv", header, csv_rows)
    _bar_charts(figures / "end_to_end_bands.png", frameworks)
    _figure(lines, "end_to_end_bands.png", "Each metric per density band and framework")
    lines += ["### Against the paper", ""]
    rows = []
    for band in BANDS:
        if band in summary["ene_p_reduction_vs_auto"]:
            rows.append(
                [
                    band,
                    _cell(summary["ene_p_reduction_vs_auto"][band], ".2f") + "x",
                    _cell(summary["dr_increase_vs_auto_pct"].get(band), "+.2f") + " %",
                    _cell(summary["dr_increase_perception_only_pct"].get(band), "+.3f") + " %",
                    _cell(summary["oracle_gap"].get(band), ".3f"),
                ]
            )
    lines += _table(
        [
            "band",
            "Ene-P reduction vs Auto (paper 1.9-3.5x)",
            "DR increase vs Auto (paper 3.9-8.5 %)",
            "of which perception alone (Ene-D held at Auto's)",
            "EneAD Ene-P / Oracle's (target <= 1.15)",
        ],
        rows,
    )
    if summary["targets"]:
        lines += claims_table(summary["targets"])
        if plot_intervals(figures / "claims_intervals.png", summary["targets"]):
            _figure(
                lines,
                "claims_intervals.png",
                "Each claim's estimate (dot) and paired 95 % interval (green: met, red: not "
                "met, grey: not distinguishable) against the claim's bound (dashed)",
            )
        lines += _why(summary)
    _energy_breakdown(lines, jobs)
    _per_level_section(lines, summary, jobs)
    enead = jobs.get("enead")
    if enead:
        overall = enead["test"]["overall"]
        loop = enead.get("in_loop_classifier") or {}
        lines += [
            f"EneAD's classifier ran at {enead['classifier_rate_hz']} Hz in the loop: "
            f"Ene-Q {_cell(overall['ene_q'], '.2e')} kWh/100 km (inside its Ene-P), "
            f"{_cell(overall['switches_per_km'], '.2f')} configuration switches per km "
            f"(paper: 2.3), {_cell(loop.get('accuracy'), '.3f')} of "
            f"{loop.get('classifications', 0)} classifications equal to the route's true level.",
            "",
        ]
        if loop.get("per_true_level"):
            switches = loop.get("switches_per_km_per_true_level", {})
            safe = loop.get("safe_rate_per_true_level", {})
            lines += _table(
                ["true level", "in-loop accuracy", "safe (predicted >= true)", "switches / km"],
                [
                    [
                        lv,
                        _cell(acc, ".3f"),
                        _cell(safe.get(lv), ".3f"),
                        _cell(switches.get(lv), ".2f"),
                    ]
                    for lv, acc in loop["per_true_level"].items()
                ],
            )


def _per_level_section(lines, summary, jobs) -> None:
    """The NDS the dictionary promised per level against what perception delivered there in
    the loop: does the tuning clips' accuracy carry over to the driving routes?"""
    per_level = summary["perception_nds_per_true_level"]
    promised = summary["dictionary_at_requirement"]
    if not per_level:
        return
    names = list(per_level)
    levels = sorted({lv for values in per_level.values() for lv in values} | set(promised), key=int)
    episodes = {
        lv: sum(1 for e in jobs[names[0]]["episodes"] if str(e.get("level")) == lv) for lv in levels
    }
    rows = []
    for lv in levels:
        answer = promised.get(lv) or {}
        knobs = answer.get("configuration")
        rows.append(
            [
                lv,
                str(episodes[lv]),
                _knobs(knobs) if knobs else "-",
                _cell(answer.get("accuracy"), ".3f"),
            ]
            + [_cell(per_level[name].get(lv), ".3f") for name in names]
        )
    requirement = (jobs.get("enead") or {}).get("perception", {}).get("requirement")
    lines += ["### Perception in the loop, per true level", ""]
    lines += _table(
        [
            "true level",
            "episodes",
            f"dictionary's answer at {_cell(requirement, '.2f')}",
            "its NDS on the tuning scenarios",
        ]
        + [f"{name} NDS in the loop" for name in names],
        rows,
    )
    lines += [
        "In the loop: the vehicle NDS of every 20 Hz frame perception reported on the test "
        "routes of that true level against SUMO's truth, the episodes' frames pooled "
        "(emulated detectors). The Oracle runs each level's answer on its routes; EneAD's "
        "level comes from its classifier, so its configuration on a route is not always the "
        "level's; the other frameworks run one configuration on every level.",
        "",
    ]


def _why(summary: dict[str, Any]) -> list[str]:
    """A bullet per claim the run does not reproduce, from its own ``diagnostics``."""
    t, d = summary["targets"], summary.get("diagnostics") or {}
    if not d:
        return []
    bullets = []
    ene_p = d["ene_p"]
    if (
        set(t["ene_p_reduction_vs_auto"]["relation"]) != {"within"}
        and ene_p["levels_below_requirement"]
    ):
        share = ene_p["time_share_at_levels_below_requirement"]
        answers = summary["dictionary_at_requirement"]
        fallback = "; ".join(
            f"level {lv}: {_knobs(answers[lv]['configuration'])}, NDS "
            f"{_cell(answers[lv]['accuracy'], '.3f')}"
            for lv in ene_p["levels_below_requirement"]
        )
        bands = ", ".join(
            f"{b} {_cell(_pct(v), '.0f')} %" for b, v in share.items() if b != "overall"
        )
        gflops = ene_p["gflops_per_frame"]
        bullets.append(
            f"**Ene-P.** At the requirement {_cell(ene_p['requirement'], '.2f')} no "
            f"configuration the tuning evaluated meets it on level(s) "
            f"{', '.join(ene_p['levels_below_requirement'])}, so the dictionary answers its "
            f"fallback there ({fallback}). EneAD's classifier put it at those levels "
            f"{_cell(_pct(share.get('overall')), '.0f')} % of its driving time (per band: "
            f"{bands}); its perception averaged {_cell(gflops['enead'], '.1f')} GFLOPs per "
            f"frame against Auto's {_cell(gflops['auto'], '.1f')}."
        )
    dr = d["dr"]
    if set(t["dr_increase_vs_auto_pct"]["relation"]) != {"within"}:
        bullets.append(
            f"**DR.** Perception alone (Ene-D held at Auto's) changes DR by "
            f"{_cell(dr['perception_only_pct'], '+.2f')} %; the rest is driving energy, "
            f"which the policy sets: Ene-D {_cell(dr['ene_d']['enead'], '.2f')} against "
            f"Auto's {_cell(dr['ene_d']['auto'], '.2f')} kWh/100 km, "
            f"{_cell(dr['ene_d_steady']['enead'], '.2f')} against "
            f"{_cell(dr['ene_d_steady']['auto'], '.2f')} with the kinetic-energy change out, "
            f"at VEL {_cell(dr['vel']['enead'], '.2f')} against {_cell(dr['vel']['auto'], '.2f')} "
            "m/s."
        )
    policies = d["policies"]
    # the claims the interval does not confirm where EneAD's estimate is the worse one (an
    # undecided claim with EneAD ahead needs more routes, not a reason)
    unmet = [
        k
        for k in ("ttc_r", "ac", "dec")
        if t[f"{k}_vs_auto"]["met"] is not True
        and t[f"{k}_vs_auto"]["enead"] > t[f"{k}_vs_auto"]["auto"]
    ]
    if unmet and len(policies) == 2:
        e, a = policies["enead"], policies["auto"]
        label = {"ttc_r": "TTC-R", "ac": "AC", "dec": "DEC"}
        figures = ", ".join(
            f"{label[k]} {_cell(e[k], '.2f')} against {_cell(a[k], '.2f')}" for k in unmet
        )
        alone = [k for k in unmet if e[k] is not None and a[k] is not None and e[k] > a[k]]
        verdict = (
            "the same ordering as in the loop: it is the policies'"
            if len(alone) == len(unmet)
            else f"the policies alone order {', '.join(label[k] for k in unmet if k not in alone)} "
            "the other way: there the perception in the loop turns it"
        )
        bullets.append(
            f"**{', '.join(label[k] for k in unmet)}.** EneAD drives the {e['agent']} policy, "
            f"Auto the {a['agent']} one. On the decision stage's own test routes (the same "
            f"perturbed perception for both, one training seed each) they had {figures}, "
            f"{verdict} (three seeds: docs/decision.md)."
        )
    if not t["no_collisions"]["met"]:
        kinds = d["collisions"]
        text = "; ".join(f"{name} {_collision_text(k)}" for name, k in kinds.items())
        truth = ""
        if "enead" in policies:
            e = policies["enead"]
            truth = (
                f" The EneAD policy also collided on the decision stage's test routes: "
                f"{_cell(e['collisions'], 'd')} times with perception, "
                f"{_cell(e['collisions_ground_truth'], 'd')} on ground truth."
            )
        bullets.append(
            f"**Collisions**, SUMO's records: {text}. A collision counts once the follower's "
            "gap falls below its minGap (SUMO's rule; `world.collision_min_gap_factor=0` "
            f"counts contact only).{truth}"
        )
    if not bullets:
        return []
    return ["### Why, measured in this run", ""] + [f"- {b}" for b in bullets] + [""]


def _collision_text(kinds: dict[str, Any]) -> str:
    """ "3 (2 rear-end, 1 side; ...)" from :func:`_collision_kinds`."""
    if not kinds["recorded"]:
        return "0"
    names = {"collision": "rear-end"}  # SUMO's type for one driving into the other's back
    types = ", ".join(f"{n} {names.get(kind, kind)}" for kind, n in kinds["by_type"].items())
    return (
        f"{kinds['recorded']} ({types}; {kinds['rear_end_before_contact']} of them registered "
        f"before contact, {kinds['during_lane_change']} during the ego's lane change)"
    )


def _pct(share: float | None) -> float | None:
    return None if share is None else 100.0 * share


def _knobs(knobs: dict[str, Any]) -> str:
    return " ".join(str(v) for v in knobs.values())


def _timeline_seconds(episode: dict[str, Any], step_s: float, key) -> dict[str, float]:
    """Seconds of an episode per ``key(level, knobs)`` of its level timeline's segments
    ({} without a timeline)."""
    timeline = episode.get("level_timeline") or []
    if not timeline:
        return {}
    start = timeline[0][0]
    times = [t - start for t, *_ in timeline] + [episode["steps"] * step_s]
    out: dict[str, float] = {}
    for (_, level, knobs), begin, end in zip(timeline, times, times[1:], strict=False):
        out[key(level, knobs)] = out.get(key(level, knobs), 0.0) + max(0.0, end - begin)
    return out


def _configuration_time(episode: dict[str, Any], step_s: float) -> dict[str, float]:
    """Seconds of an episode spent in each configuration ("model/skip/interpolation")."""

    def label(knobs):
        return "none" if knobs is None else "{model} skip {skip} {interpolation}".format(**knobs)

    return _timeline_seconds(episode, step_s, lambda _, knobs: label(knobs)) or {
        label(episode["configuration"]): episode["steps"] * step_s
    }


def _level_time(episode: dict[str, Any], step_s: float) -> dict[str, float]:
    """Seconds of an episode at each level its timeline picked ({} without a timeline)."""
    return _timeline_seconds(episode, step_s, lambda level, _: str(level))


def _energy_breakdown(lines, jobs) -> None:
    """Where each framework's perception FLOPs go: FLOPs per 20 Hz frame, and for the
    adaptive ones the share of driving time in each configuration."""
    rows = []
    for name in sorted(jobs, key=_framework_rank):
        episodes = jobs[name]["episodes"]
        seconds: dict[str, float] = {}
        for episode in episodes:
            for label, value in _configuration_time(episode, DECISION_STEP_S).items():
                seconds[label] = seconds.get(label, 0.0) + value
        total = sum(seconds.values()) or 1.0
        shares = ", ".join(
            f"{label} {100 * value / total:.0f} %"
            for label, value in sorted(seconds.items(), key=lambda kv: -kv[1])
        )
        rows.append([name, _cell(_gflops_per_frame(episodes), ".1f"), shares])
    lines += [
        "Where the perception energy goes (FP32-equivalent GFLOPs per 20 Hz frame, "
        "classifier included, and the share of driving time per configuration):",
        "",
    ]
    lines += _table(["framework", "GFLOPs / frame", "time per configuration"], rows)


def _requirements_section(lines, summary, figures, tables) -> None:
    requirements = summary["requirements"]
    lines += ["## Accuracy requirements A1..A8 (EneAD end to end)", ""]
    if not requirements:
        lines += ["The requirements stage has no results in this run.", ""]
        return
    keys = ("threshold", "perception_nds", "ene_p", "ene_d", "dr", "ttc_r", "collisions")
    header = [
        "requirement",
        "vehicle NDS >=",
        "perception NDS scored in the loop",
        "Ene-P",
        "Ene-D",
        "DR",
        "TTC-R (%)",
        "collisions",
    ]
    forms = (".2f", ".3f", ".4f", ".2f", ".3f", ".2f", "d")
    rows = [
        [name] + [_cell(v[k], f) for k, f in zip(keys, forms, strict=True)]
        for name, v in requirements.items()
    ]
    lines += _table(header, rows)
    _csv(
        tables / "requirements.csv",
        header,
        [[n] + [v[k] for k in keys] for n, v in requirements.items()],
    )
    _requirement_plot(figures / "requirements.png", requirements)
    _figure(
        lines,
        "requirements.png",
        "Ene-P, Ene-D and TTC-R at A1..A8 (paper: Fig. 'Effect of Accuracy Requirements')",
    )


def _classifier_section(lines, root, figures) -> None:
    metrics = _load(root / "classifier" / "metrics.json")
    lines += ["## Scenario-difficulty classifier", ""]
    _levels_section(lines, root)
    if not metrics:
        lines += ["The classifier stage has no results in this run.", ""]
        return
    test = metrics["test"]
    lines += _table(
        [
            "encoder",
            "test accuracy (after override)",
            "argmax",
            "per scenario",
            "GFLOPs / image",
            "Ene-Q at 20 Hz (kWh/100 km)",
            "CPU latency (ms)",
        ],
        [
            [
                metrics["encoder"],
                _cell(test["accuracy"], ".3f"),
                _cell(test["accuracy_argmax"], ".3f"),
                _cell(test.get("scenario_accuracy"), ".3f"),
                _cell(metrics["flops_per_image"] / 1e9, ".3f"),
                _cell(metrics.get("ene_q_kwh_per_100km"), ".5f"),
                _cell(metrics["cpu_latency_ms"]["median"], ".1f"),
            ]
        ],
    )
    if not _embed_table(lines, root / "encoders" / "classifier_encoders.md"):
        lines += [
            "The paper's table compares Swin-T with ViT, MobileNet and ResNet-50: "
            "`python -m enead.sweep classifier_encoders`, or `make reproduce-full` (not part "
            "of this run: 24 min on 2 cores).",
            "",
        ]
    image = root / "classifier" / "classifier.png"
    if image.is_file():
        shutil.copyfile(image, figures / "classifier.png")
        _figure(
            lines,
            "classifier.png",
            "Confusion matrix of the test images, one image per level",
        )


def _levels_section(lines, root) -> None:
    """The one levels artefact of the run (scenarios stage): each level's kinds and NDS with
    its interval, how many requirements its tuning meets, and the retest agreement."""
    levels = (_load(root / "scenarios" / "metrics.json") or {}).get("levels")
    if not levels:
        return
    met = _requirements_met(root)
    lines += [
        f"Difficulty levels (`scenarios/levels.json`, emulated): {levels['labeller']}'s "
        f"expected vehicle NDS over {levels['draws']} draws, by kind "
        f"({'/'.join(levels['group_by'])}), cut `{levels['cut']}`; cut again from other "
        f"draws on the same scenes, {_cell(levels.get('retest_agreement'), '.3f')} of the "
        "scenarios keep their level.",
        "",
    ]
    rows = []
    for row in levels["per_level"]:
        ci = row.get("nds_ci95") or [None, None]
        tuned = met.get(str(row["level"]))
        rows.append([
            str(row["level"]), ", ".join(row["kinds"]), str(row["scenarios"]),
            f"{_cell(row['nds_mean'], '.3f')} [{_cell(ci[0], '.3f')}, {_cell(ci[1], '.3f')}]",
            f"{len(tuned['met'])} of {tuned['of']}" if tuned else "-",
        ])  # fmt: skip
    lines += _table(
        ["level", "kinds", "scenarios", "NDS [95 % interval]", "requirements met (tuning)"], rows
    )


def _tuning_section(lines, root, figures, tables) -> None:
    import yaml

    lines += ["## Knob tuning: the configuration dictionary", ""]
    path = root / "tuning" / "dictionary.yaml"
    if not path.is_file():
        lines += ["The tuning stage has no results in this run.", ""]
        return
    data = yaml.safe_load(path.read_text())
    thresholds = sorted({float(t) for i in data["instances"] for t in i["dictionary"]})
    header = ["instance"] + [f"NDS >= {t:.2f}" for t in thresholds]
    rows = []
    for instance in data["instances"]:
        answers = {float(t): p for t, p in instance["dictionary"].items()}
        row = [" ".join(instance["overrides"])]
        for t in thresholds:
            p = answers.get(t)
            row.append("-" if p is None else _knobs(p))
        rows.append(row)
    lines += _table(header, rows)
    _csv(tables / "configurations.csv", header, rows)
    lines += [
        "Each cell: model, frames skipped, interpolation. The paper's table at A6: "
        + "; ".join(f"level {k}: {v}" for k, v in PAPER["configurations"].items())
        + ".",
        "",
    ]
    study = root / "tuning_study"
    if _embed_table(lines, study / "summary.md"):
        for name, caption in (
            ("tuning_curves.png", "Normalised computation of the incumbent dictionary per method"),
            ("transfer.png", "Level 2 with the meta prior against from scratch"),
        ):
            if (study / name).is_file():
                shutil.copyfile(study / name, figures / f"study_{name}")
                _figure(lines, f"study_{name}", caption)
    else:
        lines += [
            "The tuning curves of the other methods and the transfer curve come from "
            "`python -m enead.tuning.study` (docs/tuning.md) or `make reproduce-full`, not "
            "part of this run.",
            "",
        ]
    results = _load(root / "tuning" / "optimization_results.json")
    if results:
        _tuning_curve(figures / "tuning_curves.png", results)
        _figure(
            lines,
            "tuning_curves.png",
            "Hypervolume of each level's evaluations so far, as the sweep ran them",
        )


def _decision_section(lines, root, summary, figures, tables) -> None:
    jobs = _jobs(root / "decision")
    lines += ["## Robust decision: the trained policies on the test routes", ""]
    if not jobs:
        lines += ["The decision stage has no results in this run.", ""]
        return
    header = [
        "agent",
        "TTC-R (%)",
        "VEL (m/s)",
        "AC (m/s^3)",
        "DEC (m/s^2)",
        "collisions",
        "collisions on ground truth",
        "training frames",
        "training (s)",
    ]
    rows = []
    for name, metrics in jobs.items():
        o = metrics["test"]["overall"]
        truth = (metrics.get("test_ground_truth") or {}).get("overall", {})
        rows.append(
            [
                name,
                _cell(o["ttc_r"], ".2f"),
                _cell(o["vel"], ".2f"),
                _cell(o["ac"], ".2f"),
                _cell(o["dec"], ".2f"),
                _cell(o["collisions"], "d"),
                _cell(truth.get("collisions"), "d"),
                _cell(metrics["training"]["frames"], "d"),
                _cell(metrics["training"]["seconds"], ".0f"),
            ]
        )
    lines += _table(header, rows)
    _csv(tables / "decision.csv", header, rows)
    lines += agent_claims_table(summary["decision_claims"])
    lines += [
        "Paper (CARLA): EneAD TTC-R 2.13 %, VEL 18.38, AC 0.92, DEC 0.44; RBP-DQN 3.45 %, "
        "18.31, 1.14, 0.52. Collisions on ground truth: the same network on the same routes "
        "and seeds with the true surroundings (what perception errors cost it).",
        "",
    ]
    if not _embed_table(lines, root / "agents" / "decision_agents.md"):
        lines += [
            "All five agents over three seeds: `python -m enead.sweep decision_agents` "
            "(docs/decision.md) or `make reproduce-full`, not part of this run.",
            "",
        ]
    for name in jobs:
        image = root / "decision" / name / "decision.png"
        if image.is_file():
            shutil.copyfile(image, figures / f"decision_{name}.png")
            _figure(
                lines,
                f"decision_{name}.png",
                f"{name}: training curves and test metrics per band",
            )
