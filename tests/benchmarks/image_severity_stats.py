"""What a classifier image shows of its scene's severity: brightness and contrast per kind.

    .venv/bin/python tests/benchmarks/image_severity_stats.py MANIFEST [images_per_scenario]

MANIFEST is a classifier image manifest (a classifier run's metrics.json
``dataset.manifest``). Prints, per scene kind (condition/severity), the images read (the
first ``images_per_scenario`` of each scenario, default 4), their mean pixel value (0-255)
with its range over the images, the share of black pixels (<= 2) and the mean per-image
standard deviation (contrast). Where two kinds of different levels have disjoint brightness
ranges, one number separates them; where their figures overlap, the image barely tells
them apart. An analysis, not a code path.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image


def main(manifest_path: str, per_scenario: int = 4) -> None:
    manifest = Path(manifest_path)
    scenarios = json.loads(manifest.read_text())["scenarios"]
    stats: dict[str, list[tuple[float, float, float]]] = {}
    for scenario in scenarios:
        kind = f"{scenario['condition']}/{scenario['severity']}"
        for image in scenario["images"][:per_scenario]:
            pixels = np.asarray(Image.open(manifest.parent / image["file"])).astype(float)
            stats.setdefault(kind, []).append((pixels.mean(), (pixels <= 2).mean(), pixels.std()))
    print("| kind | level | images | mean (range) | black share | std |")
    print("|---|---|---|---|---|---|")
    level = {f"{s['condition']}/{s['severity']}": s["level"] for s in scenarios}
    for kind in sorted(stats):
        values = np.array(stats[kind])
        mean, black, std = values.mean(axis=0)
        low, high = values[:, 0].min(), values[:, 0].max()
        print(
            f"| {kind} | {level[kind]} | {len(values)} | {mean:.1f} ({low:.1f}-{high:.1f}) | "
            f"{black:.2f} | {std:.1f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 4)
