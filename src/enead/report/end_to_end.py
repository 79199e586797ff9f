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

The work is split by kind: ``summary`` reads the run once and computes summary.json,
``claims`` and ``intervals`` judge each claim by its paired interval, ``figures`` draws,
``end_to_end_section`` and ``stage_sections`` write report.md's sections, ``markdown`` formats;
this module puts them together.

Every number comes from the stage outputs of this run (emulated perception on the embedded
SUMO world); the paper's figures are quoted beside them, never used to produce them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from enead.report.end_to_end_section import at_scale_section, end_to_end_section
from enead.report.markdown import cell as _cell
from enead.report.markdown import table as _table
from enead.report.stage_sections import (
    classifier_section,
    decision_section,
    requirements_section,
    tuning_section,
)
from enead.report.summary import (
    diagnose,
    summarise,
)
from enead.utils.run import write_json_atomic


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
    end_to_end_section(lines, root, summary, figures, tables)
    at_scale_section(lines, summary, figures, tables)
    requirements_section(lines, summary, figures, tables)
    classifier_section(lines, root, figures)
    tuning_section(lines, root, figures, tables)
    decision_section(lines, root, summary, figures, tables)
    text = "\n".join(lines) + "\n"
    write_json_atomic(root / "summary.json", summary)
    tmp = root / ".report.md.tmp"
    tmp.write_text(text)
    tmp.replace(root / "report.md")
    return summary
