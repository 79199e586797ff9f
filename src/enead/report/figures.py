"""The reproduction report's figures (matplotlib, PNG under figures/)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from enead.report.summary import (
    BANDS,
    COLUMNS,
)


def bar_charts(path: Path, frameworks: dict[str, dict[str, Any]]) -> list[str]:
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


def requirement_plot(path: Path, requirements: dict[str, dict[str, Any]]) -> None:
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


def tuning_curve(path: Path, results: dict[str, Any]) -> None:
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
