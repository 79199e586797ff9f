"""Each accuracy requirement against the strictest, on the same routes: paired 95 % intervals.

    .venv/bin/python tests/benchmarks/requirements_pairs.py FOLDER

FOLDER is a requirements stage folder (``requirements`` or ``requirements_at_scale`` of a
`make reproduce` run: one job per requirement A1..A8, every job driving the same routes and
seeds). For each requirement: Ene-P over the strictest requirement's (ratio), DR on the
steady Ene-D (change in %) and the collided share (difference), each with its paired BCa
interval over the routes (enead.report.intervals, as the report's claims). Prints a table.
"""

from __future__ import annotations

import sys
from pathlib import Path

from enead.report import intervals
from enead.report.claims import usable
from enead.report.summary import load_jobs


def main(folder: Path) -> None:
    jobs = load_jobs(folder)
    thresholds = {name: job["perception"]["requirement"] for name, job in jobs.items()}
    strictest = max(thresholds, key=thresholds.get)
    theirs = usable(jobs[strictest]["episodes"])
    print(f"against {strictest} (vehicle NDS >= {thresholds[strictest]:.2f}), {folder}")
    header = ("requirement", "drives of", "routes", "Ene-P ratio", "DR change %", "collided share")
    print("| " + " | ".join(header) + " |")
    print("|---|---|---|---|---|---|")
    for name in sorted(jobs):
        mine = usable(jobs[name]["episodes"])
        compared = [
            intervals.compare(mine, theirs, metric, comparison)
            for metric, comparison in (
                ("ene_p", "ratio"),
                ("dr_steady", "pct_change"),
                ("collision_share", "difference"),
            )
        ]
        cells = []
        for c in compared:
            low, high = c["ci95"]
            bounds = "" if low is None else f" [{low:.3g}, {high:.3g}]"
            cells.append(f"{c['estimate']:.3g}{bounds}")
        drives = jobs[name].get("drives_of") or name
        print(f"| {name} | {drives} | {compared[0]['pairs']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
