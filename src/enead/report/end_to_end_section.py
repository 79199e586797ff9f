"""The report's end-to-end section: every framework per band, per true level, why each
claim came out as it did, and where the energy goes."""

from __future__ import annotations

from typing import Any

from enead.report.claims import (
    claims_table,
    plot_intervals,
)
from enead.report.figures import bar_charts
from enead.report.markdown import cell as _cell
from enead.report.markdown import figure
from enead.report.markdown import table as _table
from enead.report.markdown import write_csv as _csv
from enead.report.summary import (
    BANDS,
    COLUMNS,
    configuration_time,
    framework_rank,
    gflops_per_frame,
    load_jobs,
)


def end_to_end_section(lines, root, summary, figures, tables) -> None:
    frameworks = summary["frameworks"]
    lines += ["## End to end: EneAD against the paper's baselines", ""]
    if not frameworks:
        lines += ["The end_to_end stage has no results in this run.", ""]
        return
    jobs = load_jobs(root / "end_to_end")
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
    _bands_table(lines, frameworks, figures, tables)
    _against_the_paper(lines, summary, figures)
    _energy_breakdown(lines, jobs)
    _per_level_section(lines, summary, jobs)
    if jobs.get("enead"):
        _in_loop_classifier(lines, jobs["enead"])


def at_scale_section(lines, summary, figures, tables) -> None:
    """reproduce --full's end-to-end comparison on 300 test routes of 2 min: every
    framework per band, the claims with their intervals, and whether the default run's
    verdicts hold there (enead.report.stability)."""
    from enead.report.stability import compare, markdown

    at_scale = summary.get("at_scale")
    if not at_scale or not at_scale["frameworks"]:
        return
    routes = at_scale["frameworks"].get("enead", {}).get("overall", {}).get("episodes")
    lines += [
        "## End to end at scale (reproduce --full)",
        "",
        f"The same frameworks and inputs on {routes} test routes of 2 minutes, one drive each, "
        "drawn apart from every training set (conf/env/test_at_scale.yaml).",
        "",
    ]
    _bands_table(lines, at_scale["frameworks"], figures, tables, "end_to_end_at_scale")
    if not at_scale["targets"]:
        return
    lines += claims_table(at_scale["targets"], why_below=False)
    if plot_intervals(figures / "claims_intervals_at_scale.png", at_scale["targets"]):
        figure(lines, "claims_intervals_at_scale.png", "Each claim's paired 95 % interval at scale")
    if summary["targets"]:
        sizes = {
            "this run's end_to_end": summary["frameworks"]["enead"]["overall"]["episodes"],
            "at scale": routes,
        }
        lines += ["### Do the end_to_end stage's verdicts hold at scale?", ""]
        lines += markdown(
            compare({"this run's end_to_end": summary["targets"], "at scale": at_scale["targets"]}),
            sizes,
        )


def _bands_table(lines, frameworks, figures, tables, stem: str = "end_to_end") -> None:
    """Every metric per framework and density band (markdown, CSV and the bar charts)."""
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
    _csv(tables / f"{stem}.csv", header, csv_rows)
    bar_charts(figures / f"{stem}_bands.png", frameworks)
    figure(lines, f"{stem}_bands.png", "Each metric per density band and framework")


def _against_the_paper(lines, summary, figures) -> None:
    """The paper's ratios per band, the claims with their intervals, and why."""
    lines += ["### Against the paper", ""]
    rows = []
    for band in BANDS:
        if band in summary["ene_p_reduction_vs_auto"]:
            rows.append(
                [
                    band,
                    _cell(summary["ene_p_reduction_vs_auto"][band], ".2f") + "x",
                    _cell(summary["dr_increase_vs_auto_pct"].get(band), "+.2f") + " %",
                    _cell(summary.get("dr_increase_raw_vs_auto_pct", {}).get(band), "+.2f") + " %",
                    _cell(summary["dr_increase_perception_only_pct"].get(band), "+.3f") + " %",
                    _cell(summary["oracle_gap"].get(band), ".3f"),
                ]
            )
    lines += _table(
        [
            "band",
            "Ene-P reduction vs Auto (paper 1.9-3.5x)",
            "DR increase vs Auto, steady Ene-D (paper 3.9-8.5 %)",
            "the same on the raw Ene-D",
            "of which perception alone (steady Ene-D held at Auto's)",
            "EneAD Ene-P / Oracle's (target <= 1.15)",
        ],
        rows,
    )
    if not summary["targets"]:
        return
    lines += claims_table(summary["targets"])
    if plot_intervals(figures / "claims_intervals.png", summary["targets"]):
        figure(
            lines,
            "claims_intervals.png",
            "Each claim's estimate (dot) and paired 95 % interval (green: met, red: not "
            "met, grey: not distinguishable) against the claim's bound (dashed)",
        )
    lines += _why(summary)


def _in_loop_classifier(lines, enead) -> None:
    """EneAD's classifier in the loop: its rate, Ene-Q, switches and accuracy per level."""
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
                [lv, _cell(acc, ".3f"), _cell(safe.get(lv), ".3f"), _cell(switches.get(lv), ".2f")]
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
                knobs_text(knobs) if knobs else "-",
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
    bullets = [
        bullet
        for bullet in (
            _why_ene_p(t, d, summary),
            _why_dr(t, d),
            _why_policies(t, d),
            _why_collisions(t, d),
        )
        if bullet
    ]
    if not bullets:
        return []
    return ["### Why, measured in this run", ""] + [f"- {b}" for b in bullets] + [""]


def _why_ene_p(t, d, summary) -> str | None:
    """Ene-P off the paper's range where levels meet the requirement with no configuration."""
    ene_p = d["ene_p"]
    if (
        set(t["ene_p_reduction_vs_auto"]["relation"]) == {"within"}
        or not (ene_p["levels_below_requirement"])
    ):
        return None
    share = ene_p["time_share_at_levels_below_requirement"]
    answers = summary["dictionary_at_requirement"]
    fallback = "; ".join(
        f"level {lv}: {knobs_text(answers[lv]['configuration'])}, NDS "
        f"{_cell(answers[lv]['accuracy'], '.3f')}"
        for lv in ene_p["levels_below_requirement"]
    )
    bands = ", ".join(f"{b} {_cell(_pct(v), '.0f')} %" for b, v in share.items() if b != "overall")
    gflops = ene_p["gflops_per_frame"]
    return (
        f"**Ene-P.** At the requirement {_cell(ene_p['requirement'], '.2f')} no "
        f"configuration the tuning evaluated meets it on level(s) "
        f"{', '.join(ene_p['levels_below_requirement'])}, so the dictionary answers its "
        f"fallback there ({fallback}). EneAD's classifier put it at those levels "
        f"{_cell(_pct(share.get('overall')), '.0f')} % of its driving time (per band: "
        f"{bands}); its perception averaged {_cell(gflops['enead'], '.1f')} GFLOPs per "
        f"frame against Auto's {_cell(gflops['auto'], '.1f')}."
    )


def _why_dr(t, d) -> str | None:
    """DR off the paper's range: how much of it perception explains, how much driving."""
    dr = d["dr"]
    if set(t["dr_increase_vs_auto_pct"]["relation"]) == {"within"}:
        return None
    return (
        f"**DR.** Perception alone (the steady Ene-D held at Auto's) changes DR by "
        f"{_cell(dr['perception_only_pct'], '+.2f')} %; the rest is driving energy, "
        f"which the policy sets: Ene-D {_cell(dr['ene_d']['enead'], '.2f')} against "
        f"Auto's {_cell(dr['ene_d']['auto'], '.2f')} kWh/100 km, "
        f"{_cell(dr['ene_d_steady']['enead'], '.2f')} against "
        f"{_cell(dr['ene_d_steady']['auto'], '.2f')} with the kinetic-energy change out, "
        f"at VEL {_cell(dr['vel']['enead'], '.2f')} against {_cell(dr['vel']['auto'], '.2f')} "
        "m/s."
    )


def _why_policies(t, d) -> str | None:
    """TTC-R / AC / DEC claims not confirmed with EneAD the worse: the policies alone."""
    policies = d["policies"]
    # the claims the interval does not confirm where EneAD's estimate is the worse one (an
    # undecided claim with EneAD ahead needs more routes, not a reason)
    unmet = [
        k
        for k in ("ttc_r", "ac", "dec")
        if t[f"{k}_vs_auto"]["met"] is not True
        and t[f"{k}_vs_auto"]["enead"] > t[f"{k}_vs_auto"]["auto"]
    ]
    if not unmet or len(policies) != 2:
        return None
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
    return (
        f"**{', '.join(label[k] for k in unmet)}.** EneAD drives the {e['agent']} policy, "
        f"Auto the {a['agent']} one. On the decision stage's own test routes (the same "
        f"perturbed perception for both, one training seed each) they had {figures}, "
        f"{verdict} (three seeds: docs/decision.md)."
    )


def _why_collisions(t, d) -> str | None:
    """SUMO's collision records, and the EneAD policy's collisions on the decision stage."""
    if t["no_collisions"]["met"]:
        return None
    text = "; ".join(f"{name} {_collision_text(k)}" for name, k in d["collisions"].items())
    truth = ""
    if "enead" in d["policies"]:
        e = d["policies"]["enead"]
        truth = (
            f" The EneAD policy also collided on the decision stage's test routes: "
            f"{_cell(e['collisions'], 'd')} times with perception, "
            f"{_cell(e['collisions_ground_truth'], 'd')} on ground truth"
            + (
                f", {_cell(e['collisions_shielded'], 'd')} under the safety shield."
                if e.get("collisions_shielded") is not None
                else "."
            )
        )
    return (
        f"**Collisions**, SUMO's records: {text}. A collision is contact by default "
        "(`world.collision_min_gap_factor: 0`); under SUMO's default rule (null) a gap "
        "below the follower's minGap counts too, which records with a rear-end before "
        f"contact show.{truth}"
    )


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


def knobs_text(knobs: dict[str, Any]) -> str:
    return " ".join(str(v) for v in knobs.values())


def _energy_breakdown(lines, jobs) -> None:
    """Where each framework's perception FLOPs go: FLOPs per 20 Hz frame, and for the
    adaptive ones the share of driving time in each configuration."""
    rows = []
    for name in sorted(jobs, key=framework_rank):
        episodes = jobs[name]["episodes"]
        seconds: dict[str, float] = {}
        for episode in episodes:
            for label, value in configuration_time(episode).items():
                seconds[label] = seconds.get(label, 0.0) + value
        total = sum(seconds.values()) or 1.0
        shares = ", ".join(
            f"{label} {100 * value / total:.0f} %"
            for label, value in sorted(seconds.items(), key=lambda kv: -kv[1])
        )
        rows.append([name, _cell(gflops_per_frame(episodes), ".1f"), shares])
    lines += [
        "Where the perception energy goes (FP32-equivalent GFLOPs per 20 Hz frame, "
        "classifier included, and the share of driving time per configuration):",
        "",
    ]
    lines += _table(["framework", "GFLOPs / frame", "time per configuration"], rows)
