"""The end-to-end claims against Auto and the Oracle, each with its paired interval.

:func:`interval_claims` reads the frameworks' episode records (end_to_end/<framework>/
metrics.json ``episodes``) and returns, per claim of the report's table, the comparison on
the routes both frameworks drove, its 95 % bootstrap interval and its verdict
(enead.report.intervals). DR is compared on the steady Ene-D (the change of kinetic energy
over a route taken out, ``ene_d_steady``): on short routes that change is larger than the
difference between policies. The raw-Ene-D DR stays in the report's tables beside it.
"""

from __future__ import annotations

from typing import Any

from enead.report import intervals
from enead.report.markdown import cell, table

BANDS = ("low", "medium", "high")
# fields an episode record needs for the pooled metrics (enead.decision.metrics)
NEEDED = (
    "band",
    "route",
    "steps",
    "unsafe_steps",
    "abs_jerk_sum",
    "dec_sum",
    "dec_steps",
    "distance_km",
    "ene_p",
    "ene_d_steady",
    "speed_sum",
    "collided",
)


def usable(episodes: list[dict[str, Any]] | None) -> list[dict[str, Any]]:
    """The episodes that carry every field the intervals need (older runs may not)."""
    return [e for e in episodes or [] if all(e.get(k) is not None for k in NEEDED)]


def interval_claims(
    episodes: dict[str, list[dict[str, Any]]], paper: dict[str, Any]
) -> dict[str, Any]:
    """{claim: comparison, interval, verdict} for the claims of the report's table; {}
    without EneAD's and Auto's episodes."""
    enead, auto, oracle = (usable(episodes.get(k)) for k in ("enead", "auto", "oracle"))
    if not enead or not auto:
        return {}
    low, _ = paper["ene_p_reduction_vs_auto"]
    dr_low, _ = paper["dr_increase_vs_auto_pct"]

    def per_band(a, b, metric, comparison, bound):
        bands = {}
        for band in BANDS:
            a_band, b_band = ([e for e in x if e["band"] == band] for x in (a, b))
            if a_band and b_band:
                bands[band] = intervals.claim(a_band, b_band, metric, comparison, bound, ">=")
        verdict = intervals.combined([c["verdict"] for c in bands.values()])
        return {"bands": bands, "verdict": verdict}

    enead_whole, auto_whole, pairs = whole_drive_pairs(enead, auto)
    claims = {
        # Auto's Ene-P over EneAD's: the reduction factor
        "ene_p_reduction_vs_auto": per_band(auto, enead, "ene_p", "ratio", low),
        "dr_increase_vs_auto_pct": per_band(enead, auto, "dr_steady", "pct_change", dr_low),
        # the same on the route pairs that no collision cut short (the DR claim's premise)
        "dr_increase_vs_auto_pct_whole_drives": {
            **per_band(enead_whole, auto_whole, "dr_steady", "pct_change", dr_low),
            "pairs": pairs,
            "whole_pairs": len(enead_whole),
        },
        "ttc_r_vs_auto": intervals.claim(enead, auto, "ttc_r", "difference", 0.0, "<="),
        "ac_vs_auto": intervals.claim(enead, auto, "ac", "difference", 0.0, "<="),
        "dec_vs_auto": intervals.claim(enead, auto, "dec", "difference", 0.0, "<="),
        "no_collisions": _collisions(enead),
    }
    if oracle:
        claims["oracle_gap"] = intervals.claim(
            enead, oracle, "ene_p", "ratio", paper["oracle_gap_max"], "<="
        )
    return claims


def whole_drive_pairs(
    a: list[dict[str, Any]], b: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], int]:
    """The paired drives of ``a`` and ``b`` (same band, route, seed) that neither ended in
    a collision, as two aligned lists, and the number of pairs before the cut."""
    left, right = intervals.pair_routes(a, b)
    whole = [
        (x, y) for x, y in zip(left, right, strict=True) if not (x["collided"] or y["collided"])
    ]
    return [x for x, _ in whole], [y for _, y in whole], len(left)


def agent_claims(jobs: dict[str, dict[str, Any]], ours: str = "enead") -> dict[str, Any]:
    """The paper's decision claims for ``ours`` against every other agent of the decision
    stage, on the test routes both drove (paired by band, route and seed): TTC-R, AC and DEC
    no higher (difference <= 0), VEL within 5 % of the other's (change >= -5 %). The
    intervals cover the routes, not the training seeds unless the jobs hold several."""
    mine = usable((jobs.get(ours) or {}).get("episodes"))
    if not mine:
        return {}
    out = {}
    for name, job in jobs.items():
        theirs = usable(job.get("episodes"))
        if name == ours or not theirs:
            continue
        out[name] = {
            "ttc_r": intervals.claim(mine, theirs, "ttc_r", "difference", 0.0, "<="),
            "vel": intervals.claim(mine, theirs, "vel", "pct_change", -5.0, ">="),
            "ac": intervals.claim(mine, theirs, "ac", "difference", 0.0, "<="),
            "dec": intervals.claim(mine, theirs, "dec", "difference", 0.0, "<="),
            "collision_share": intervals.claim(
                mine, theirs, "collision_share", "difference", 0.0, "<="
            ),
        }
    return out


def shield_claims(jobs: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Each agent under the safety shield against itself without it, on the same test routes
    and seeds (``test_shielded.episodes`` against ``episodes``): fewer collided routes
    (difference <= 0), TTC-R no higher, VEL within 5 %; agents the decision stage did not
    drive under the shield are left out."""
    out = {}
    for name, job in jobs.items():
        plain = usable(job.get("episodes"))
        shielded = usable((job.get("test_shielded") or {}).get("episodes"))
        if not plain or not shielded:
            continue
        out[name] = {
            "collision_share": intervals.claim(
                shielded, plain, "collision_share", "difference", 0.0, "<="
            ),
            "ttc_r": intervals.claim(shielded, plain, "ttc_r", "difference", 0.0, "<="),
            "vel": intervals.claim(shielded, plain, "vel", "pct_change", -5.0, ">="),
        }
    return out


def _collisions(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """A count, not an estimate: met only with none; the share's exact interval beside it."""
    count = sum(int(e["collided"]) for e in episodes)
    return {
        "collisions": count,
        "routes": len(episodes),
        "share": count / len(episodes),
        "ci95": intervals.share_interval(count, len(episodes)),
        "verdict": intervals.MET if count == 0 else intervals.NOT_MET,
    }


def judged(targets: dict[str, Any], claims: dict[str, Any]) -> dict[str, Any]:
    """The point-estimate targets with the intervals' verdicts: ``met`` is True / False only
    where the interval decides (met / not met), None where it does not (not distinguishable,
    or no interval: fewer than two paired routes)."""
    out = {}
    for key, target in targets.items():
        claim = claims.get(key)
        verdict = None if claim is None else claim["verdict"]
        if claim is None and key == "no_collisions":  # a count: it needs no interval
            verdict = intervals.MET if target["met"] else intervals.NOT_MET
        met = {intervals.MET: True, intervals.NOT_MET: False}.get(verdict)
        out[key] = {**target, "met": met, "verdict": verdict, "interval": claim}
    return out


# A verdict rests on more than its paired routes: EneAD differs from its Oracle only by the
# level its classifier predicts, and its energy claims assume its perception meets its
# requirement. Issue 21's target for the classifier in the loop: 80 % at every true level.
IN_LOOP_AGREEMENT_MIN = 0.8


def premises(
    in_loop: dict[str, Any] | None,
    perception_nds: float | None,
    requirement: float | None,
    claims: dict[str, Any] | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """{claim: [{premise, measured, holds, if_not}]}: what each claim's verdict assumes,
    measured in this run; ``holds`` is None where the run did not measure it. ``claims``:
    interval_claims' result, for the DR claim's premise on the whole drives."""
    per_level = (in_loop or {}).get("per_true_level") or {}
    agreement = {
        "premise": "EneAD's in-loop classifier picks the route's true level in at least "
        f"{IN_LOOP_AGREEMENT_MIN * 100:.0f} % of its classifications at every true level",
        "measured": None if in_loop is None else {"overall": in_loop["accuracy"], **per_level},
        "holds": None if not per_level else min(per_level.values()) >= IN_LOOP_AGREEMENT_MIN,
        "if_not": "the gap to the Oracle measures the classifier's errors as much as the "
        "adaptation, and a small gap does not show that EneAD adapts",
    }
    meets = {
        "premise": "EneAD's perception meets its accuracy requirement on the routes "
        "(vehicle NDS scored in the loop >= the requirement)",
        "measured": None
        if perception_nds is None
        else {"nds": perception_nds, "requirement": requirement},
        "holds": None
        if perception_nds is None or requirement is None
        else perception_nds >= requirement,
        "if_not": "part of the energy saved is accuracy given up, not the adaptation's gain",
    }
    return {
        "oracle_gap": [agreement],
        "ene_p_reduction_vs_auto": [meets],
        "dr_increase_vs_auto_pct": [meets, whole_drives_premise(claims or {})],
    }


def whole_drives_premise(claims: dict[str, Any]) -> dict[str, Any]:
    """The DR verdict does not rest on the drives a collision cut short: judged on the
    route pairs where neither drive ended in a collision, it is the same verdict."""
    whole = claims.get("dr_increase_vs_auto_pct_whole_drives")
    full = claims.get("dr_increase_vs_auto_pct") or {}
    # judged on the same bands, or not at all (a band whose every pair crashed)
    verdict = None
    if whole is not None and set(whole["bands"]) == set(full.get("bands", {})):
        verdict = whole["verdict"]
    measured = None
    if whole is not None:
        measured = {
            "pairs": whole["pairs"],
            "pairs without a collision": whole["whole_pairs"],
            "verdict on them": verdict or "none (a band with too few such pairs)",
            **{
                f"{band} change on them (%)": c["estimate"]
                for band, c in whole["bands"].items()
                if c.get("estimate") is not None
            },
        }
    return {
        "premise": "the DR verdict does not rest on the drives a collision cut short: "
        "judged on the route pairs where neither EneAD's nor Auto's drive ended in a "
        "collision, it is the same",
        "measured": measured,
        "holds": None if verdict is None else verdict == full.get("verdict"),
        "if_not": "the DR verdict depends on which framework's drives crashed (a crashed "
        "drive ends early, over a part of its route, at the speed it had), not on the "
        "energy per km of driving the routes alone",
    }


def _figure(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, int | float) else str(value)


def attach_premises(targets: dict[str, Any], rests_on: dict[str, list]) -> None:
    """``targets.<claim>.rests_on``: the claim's premises (an empty list: its routes alone)."""
    for key, target in targets.items():
        target["rests_on"] = rests_on.get(key, [])


def premise_notes(targets: dict[str, Any]) -> list[str]:
    """A bullet per claim whose premise this run measured not to hold."""
    notes = []
    for key, target in targets.items():
        for premise in target.get("rests_on", []):
            if premise["holds"] is False:
                measured = ", ".join(
                    f"{name} {_figure(value)}" for name, value in premise["measured"].items()
                )
                notes.append(
                    f"- **{LABELS.get(key, key)}** rests on: {premise['premise']}. Measured: "
                    f"{measured}: it does not hold, so {premise['if_not']}."
                )
    return notes + [""] if notes else []


LABELS = {
    "ene_p_reduction_vs_auto": "Ene-P reduction vs Auto (x)",
    "dr_increase_vs_auto_pct": "DR increase vs Auto, steady Ene-D (%)",
    "ttc_r_vs_auto": "TTC-R, EneAD - Auto (%)",
    "ac_vs_auto": "AC, EneAD - Auto (m/s^3)",
    "dec_vs_auto": "DEC, EneAD - Auto (m/s^2)",
    "oracle_gap": "Ene-P, EneAD / Oracle (x)",
}


def plot_intervals(path, targets: dict[str, Any]) -> bool:
    """One panel per claim: each band's (or the overall) estimate with its 95 % interval
    and the claim's bound; False (nothing drawn) without intervals."""
    panels = []
    for key, label in LABELS.items():
        interval = (targets.get(key) or {}).get("interval")
        if not interval:
            continue
        rows = interval["bands"] if "bands" in interval else {"overall": interval}
        rows = {k: v for k, v in rows.items() if v["ci95"][0] is not None}
        if rows:
            title = f"{label}\n{targets[key].get('verdict') or '-'}"
            panels.append((title, rows, next(iter(rows.values()))["bound"]))
    if not panels:
        return False
    interval_panels(path, panels, (3.6, 2.4))
    return True


def interval_panels(path, panels: list[tuple], panel_size_in: tuple[float, float]) -> None:
    """A grid of panels, three a row, each ``(title, {row name: interval record}, bound)``:
    per row the estimate (dot) and its 95 % interval (green met, red not met, grey not
    distinguishable), the bound dashed (none when it is None)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(3, len(panels))
    lines = -(-len(panels) // columns)
    width, height = panel_size_in
    figure, axes = plt.subplots(
        lines, columns, figsize=(width * columns, height * lines), squeeze=False
    )
    for axis in axes.flat[len(panels) :]:
        axis.set_visible(False)
    for axis, (title, rows, bound) in zip(axes.flat, panels, strict=False):
        names = list(rows)
        for y, name in enumerate(names):
            claim = rows[name]
            colour = {"met": "tab:green", "not met": "tab:red"}.get(claim["verdict"], "tab:gray")
            axis.plot(claim["ci95"], [y, y], color=colour, linewidth=3)
            axis.plot(claim["estimate"], y, "o", color="black", markersize=4)
        if bound is not None:
            axis.axvline(bound, color="black", linestyle="--", linewidth=1)
        axis.set_yticks(range(len(names)), names)
        axis.set_ylim(-0.7, len(names) - 0.3)
        axis.set_title(title, fontsize=8)
        axis.tick_params(labelsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def claims_table(t: dict[str, Any], why_below: bool = True) -> list[str]:
    """The paper's claims, measured, as a table: the point estimate, its paired 95 %
    interval and the interval's verdict (met / not met / not distinguishable);
    ``why_below``: the report's "why" bullets follow (its note says so)."""

    def pair(key: str, unit: str = "") -> str:
        return f"{t[key]['enead']:.2f} vs {t[key]['auto']:.2f}{unit}"

    reduction = ", ".join(cell(v, ".2f") + "x" for v in t["ene_p_reduction_vs_auto"]["measured"])
    dr = ", ".join(cell(v, "+.2f") + " %" for v in t["dr_increase_vs_auto_pct"]["measured"])
    rows = [
        ["Ene-P reduction vs Auto per band", reduction, "1.9x-3.5x", "ene_p_reduction_vs_auto"],
        ["DR increase vs Auto per band", dr, "3.9-8.5 %", "dr_increase_vs_auto_pct"],
        [
            "TTC-R: EneAD <= Auto",
            pair("ttc_r_vs_auto", " %"),
            "as small as Auto's",
            "ttc_r_vs_auto",
        ],
        ["AC: EneAD <= Auto", pair("ac_vs_auto"), "the smallest", "ac_vs_auto"],
        ["DEC: EneAD <= Auto", pair("dec_vs_auto"), "the smallest", "dec_vs_auto"],
        [
            "collisions (EneAD, Auto)",
            f"{t['no_collisions']['enead']}, {t['no_collisions']['auto']}",
            "none",
            "no_collisions",
        ],
        [
            "EneAD's Ene-P / the Oracle's",
            cell(t["oracle_gap"]["measured"], ".3f"),
            "<= 1.15",
            "oracle_gap",
        ],
    ]
    cells = []
    for row in rows:
        claim = t[row[3]]
        text = claim.get("verdict") or "- (no interval)"
        if text != "met":
            text = f"**{text}**"
        if claim.get("relation"):  # a range: per band below / within / above it
            text += " (point: " + ", ".join(str(r) for r in claim["relation"]) + ")"
        if any(p["holds"] is False for p in claim.get("rests_on", [])):
            text += "; its premise fails (below)"
        cells.append(row[:3] + [interval_text(claim.get("interval")), text])
    rows_md = table(["claim", "measured", "paper / target", "95 % interval", "verdict"], cells)
    return (
        rows_md
        + premise_notes(t)
        + [
            "Each verdict is its interval's: 95 % BCa bootstrap over the routes both frameworks "
            "drove (paired by band, route and seed); *not distinguishable* where the interval "
            "straddles the claim's bound. DR is compared on the steady Ene-D (the kinetic-energy "
            "change over each route out); the collision row gives the exact (Clopper-Pearson) "
            "interval of EneAD's collision share. Nothing was tuned to match the paper."
            + (
                " Below, this run's own measurements behind the claims; docs/end_to_end.md "
                "has the longer analysis."
                if why_below
                else ""
            ),
            "",
        ]
    )


AGENT_LABELS = {
    "ttc_r": ("TTC-R: EneAD - other (%)", "+.2f"),
    "vel": ("VEL: EneAD vs other (%, claim >= -5)", "+.2f"),
    "ac": ("AC: EneAD - other (m/s^3)", "+.3f"),
    "dec": ("DEC: EneAD - other (m/s^2)", "+.3f"),
    "collision_share": ("collided routes: EneAD - other (share)", "+.3f"),
}
SHIELD_LABELS = {
    "collision_share": ("collided routes: shielded - unshielded (share)", "+.3f"),
    "ttc_r": ("TTC-R: shielded - unshielded (%)", "+.2f"),
    "vel": ("VEL: shielded vs unshielded (%, claim >= -5)", "+.2f"),
}


def shield_claims_table(claims: dict[str, Any]) -> list[str]:
    """Each agent under the shield against itself without it, with paired intervals."""
    return _claims_table(
        claims,
        SHIELD_LABELS,
        "agent",
        "The same network on the same test routes and seeds, every action through the "
        "safety shield (enead.decision.agents.shield) or not; beyond the paper, whose table "
        "is the unshielded one.",
    )


def _claims_table(claims, labels, first: str, note: str) -> list[str]:
    if not claims:
        return []
    rows = _claim_rows(claims, labels)
    return table([first, "comparison", "estimate", "95 % interval", "verdict"], rows) + [
        note,
        "",
    ]


def _claim_rows(claims: dict[str, Any], labels: dict[str, tuple[str, str]]) -> list[list[str]]:
    rows = []
    for agent, metrics in claims.items():
        for key, claim in metrics.items():
            name, form = labels[key]
            rows.append(
                [
                    agent,
                    name,
                    cell(claim["estimate"], form),
                    interval_text(claim),
                    claim["verdict"] or "- (no interval)",
                ]
            )
    return rows


def agent_claims_table(claims: dict[str, Any]) -> list[str]:
    """EneAD's policy against each other agent, metric by metric, with paired intervals."""
    return _claims_table(
        claims,
        AGENT_LABELS,
        "other agent",
        "Paired by test route (band, route, seed): the intervals cover the routes drawn, not "
        "the training seed (one per agent in this run; the three-seed table below covers "
        "both).",
    )


def interval_text(interval: dict[str, Any] | None) -> str:
    """ "[low, high] (n pairs)", per band for a per-band claim."""
    if not interval:
        return "-"
    if "bands" in interval:
        return "; ".join(
            f"{band} {interval_text(claim)}" for band, claim in interval["bands"].items()
        )
    low, high = interval["ci95"]
    if low is None:
        return f"- ({interval.get('pairs', 0)} pairs)"
    count = interval.get("pairs", interval.get("routes"))
    return f"[{low:.3g}, {high:.3g}] ({count} routes)"
