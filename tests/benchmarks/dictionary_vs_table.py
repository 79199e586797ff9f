"""A sweep's dictionary against the exhaustive dictionary of a tuning-study table.

    .venv/bin/python tests/benchmarks/dictionary_vs_table.py SWEEP_RESULTS TABLE_JSON

An analysis, not a test (docs/tuning.md, "Cost of averaging draws"). SWEEP_RESULTS is a
``+experiment=tune`` sweep's optimization_results.yaml; TABLE_JSON a table the tuning study
cached (``$ENEAD_CACHE_DIR/tuning_tables/<key>.json``, built with ``--draws R`` so that it
holds each configuration's standard error). Per level it prints how many of the sweep's
answers equal the table's exhaustive answers (the dictionary's rule, ``dictionary_answers``,
under the sweep's own fallback), and for each that differs the NDS difference between the
two configurations in the table, that difference in the table's standard errors (z), and
the cost ratio.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import yaml

from enead.tuning.engine import dictionary_answers
from enead.tuning.study_measures import OBJECTIVES, anchors
from enead.tuning.surrogate import DiscreteSpace

KNOBS = ("model", "skip", "interpolation")


def main(results_path: str, table_path: str) -> None:
    table = json.loads(open(table_path).read())
    if "sems" not in table:
        raise SystemExit(f"{table_path}: no standard errors (build it with --draws R > 1)")
    configurations = DiscreteSpace.of(table["knobs"]).configurations()
    index = {tuple(c[k] for k in KNOBS): i for i, c in enumerate(configurations)}
    results = yaml.safe_load(open(results_path).read())
    for instance in results["instances"]:
        level = instance["overrides"][0].split("=")[1]
        values, sems = np.array(table["levels"][level]), np.array(table["sems"][level])
        thresholds = [float(t) for t in instance["dictionary"]]
        answers = dictionary_answers(
            [(i, {"flops_per_s": c, "vehicle_nds": q}) for i, (c, q) in enumerate(values)],
            OBJECTIVES,
            thresholds,
            anchors(values)[1],
            results["fallback"],
        )
        differing = []
        for t in thresholds:
            knobs = instance["dictionary"][str(t) if str(t) in instance["dictionary"] else t]
            i = index[tuple(knobs[f"tune.{k}"] for k in KNOBS)]
            j = answers[t]
            if i != j:
                gap = values[i, 1] - values[j, 1]
                z = gap / np.hypot(sems[i], sems[j])
                differing.append(
                    f"{t}: {configurations[i]} vs {configurations[j]}, NDS {gap:+.4f} "
                    f"(z {z:+.2f}), cost x{values[i, 0] / values[j, 0]:.2f}"
                )
        sweep_sems = [s for s in instance.get("sems", {}).values() if s is not None] or [np.nan]
        print(
            f"level {level}: {len(thresholds) - len(differing)} of {len(thresholds)} answers "
            f"equal the table's ({results['fallback']}); the sweep's answer standard errors "
            f"{min(sweep_sems):.4f}-{max(sweep_sems):.4f}"
        )
        for line in differing:
            print(f"    {line}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    main(sys.argv[1], sys.argv[2])
