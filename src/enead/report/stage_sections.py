"""The report's stage sections: the accuracy requirements, the classifier, the levels, the
tuning and the decision stage."""

from __future__ import annotations

import shutil

from enead.report.claims import (
    agent_claims_table,
    shield_claims_table,
)
from enead.report.end_to_end_section import knobs_text
from enead.report.figures import requirement_plot, tuning_curve
from enead.report.markdown import cell as _cell
from enead.report.markdown import embed_table, figure
from enead.report.markdown import table as _table
from enead.report.markdown import write_csv as _csv
from enead.report.summary import (
    PAPER,
    load_jobs,
    load_json,
    tuned_requirements_met,
)


def requirements_section(lines, summary, figures, tables) -> None:
    lines += ["## Accuracy requirements A1..A8 (EneAD end to end)", ""]
    if not summary["requirements"]:
        lines += ["The requirements stage has no results in this run.", ""]
        return
    _requirements_table(lines, summary["requirements"], figures, tables, "requirements")
    at_scale = summary.get("requirements_at_scale")
    if at_scale:
        routes = next(iter(at_scale.values())).get("episodes")
        lines += [
            "### At scale (`reproduce --full`'s requirements_at_scale stage)",
            "",
            f"The same requirements on {routes} test routes of 2 minutes each, one drive per "
            "route, drawn apart from every training set (conf/env/requirements_at_scale.yaml).",
            "",
        ]
        _requirements_table(lines, at_scale, figures, tables, "requirements_at_scale")


def _requirements_table(lines, requirements, figures, tables, stem: str) -> None:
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
    shared = {n: v["drives_of"] for n, v in requirements.items() if v.get("drives_of")}
    if shared:
        lines += [
            "Driven once per configuration map: "
            + ", ".join(
                f"{n} has {d}'s configuration at every level (its drives)"
                for n, d in shared.items()
            )
            + ".",
            "",
        ]
    _csv(
        tables / f"{stem}.csv",
        header,
        [[n] + [v[k] for k in keys] for n, v in requirements.items()],
    )
    requirement_plot(figures / f"{stem}.png", requirements)
    figure(
        lines,
        f"{stem}.png",
        "Ene-P, Ene-D and TTC-R at A1..A8 (paper: Fig. 'Effect of Accuracy Requirements')",
    )


def classifier_section(lines, root, figures) -> None:
    metrics = load_json(root / "classifier" / "metrics.json")
    lines += ["## Scenario-difficulty classifier", ""]
    levels_section(lines, root)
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
    if not embed_table(lines, root / "encoders" / "classifier_encoders.md"):
        lines += [
            "The paper's table compares Swin-T with ViT, MobileNet and ResNet-50: "
            "`python -m enead.sweep classifier_encoders`, or `make reproduce-full` (not part "
            "of this run: 24 min on 2 cores).",
            "",
        ]
    image = root / "classifier" / "classifier.png"
    if image.is_file():
        shutil.copyfile(image, figures / "classifier.png")
        figure(
            lines,
            "classifier.png",
            "Confusion matrix of the test images, one image per level",
        )


def levels_section(lines, root) -> None:
    """The one levels artefact of the run (scenarios stage): each level's kinds and NDS with
    its interval, how many requirements its tuning meets, and the retest agreement."""
    levels = (load_json(root / "scenarios" / "metrics.json") or {}).get("levels")
    if not levels:
        return
    met = tuned_requirements_met(root)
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


def tuning_section(lines, root, figures, tables) -> None:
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
            row.append("-" if p is None else knobs_text(p))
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
    if embed_table(lines, study / "summary.md"):
        for name, caption in (
            ("tuning_curves.png", "Normalised computation of the incumbent dictionary per method"),
            ("transfer.png", "Level 2 with the meta prior against from scratch"),
        ):
            if (study / name).is_file():
                shutil.copyfile(study / name, figures / f"study_{name}")
                figure(lines, f"study_{name}", caption)
    else:
        lines += [
            "The tuning curves of the other methods and the transfer curve come from "
            "`python -m enead.tuning.study` (docs/tuning.md) or `make reproduce-full`, not "
            "part of this run.",
            "",
        ]
    results = load_json(root / "tuning" / "optimization_results.json")
    if results:
        tuning_curve(figures / "tuning_curves.png", results)
        figure(
            lines,
            "tuning_curves.png",
            "Hypervolume of each level's evaluations so far, as the sweep ran them",
        )


def decision_section(lines, root, summary, figures, tables) -> None:
    jobs = load_jobs(root / "decision")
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
        "near-misses",
        "collisions on ground truth",
        "collisions under the shield",
        "TTC-R under the shield (%)",
        "training frames",
        "training (s)",
    ]
    rows = []
    for name, metrics in jobs.items():
        o = metrics["test"]["overall"]
        truth = (metrics.get("test_ground_truth") or {}).get("overall", {})
        shielded = (metrics.get("test_shielded") or {}).get("overall", {})
        rows.append(
            [
                name,
                _cell(o["ttc_r"], ".2f"),
                _cell(o["vel"], ".2f"),
                _cell(o["ac"], ".2f"),
                _cell(o["dec"], ".2f"),
                _cell(o["collisions"], "d"),
                _cell(o.get("near_misses"), "d"),
                _cell(truth.get("collisions"), "d"),
                _cell(shielded.get("collisions"), "d"),
                _cell(shielded.get("ttc_r"), ".2f"),
                _cell(metrics["training"]["frames"], "d"),
                _cell(metrics["training"]["seconds"], ".0f"),
            ]
        )
    lines += _table(header, rows)
    _csv(tables / "decision.csv", header, rows)
    lines += agent_claims_table(summary["decision_claims"])
    lines += shield_claims_table(summary.get("shield_claims") or {})
    lines += [
        "Paper (CARLA): EneAD TTC-R 2.13 %, VEL 18.38, AC 0.92, DEC 0.44; RBP-DQN 3.45 %, "
        "18.31, 1.14, 0.52. Collisions on ground truth: the same network on the same routes "
        "and seeds with the true surroundings (what perception errors cost it); under the "
        "shield: the same network, routes, seeds and perception with every action through "
        "the safety shield (enead.decision.agents.shield; beyond the paper).",
        "",
    ]
    if not embed_table(lines, root / "agents" / "decision_agents.md"):
        lines += [
            "All five agents over three seeds: `python -m enead.sweep decision_agents` "
            "(docs/decision.md) or `make reproduce-full`, not part of this run.",
            "",
        ]
    for name in jobs:
        image = root / "decision" / name / "decision.png"
        if image.is_file():
            shutil.copyfile(image, figures / f"decision_{name}.png")
            figure(
                lines,
                f"decision_{name}.png",
                f"{name}: training curves and test metrics per band",
            )
