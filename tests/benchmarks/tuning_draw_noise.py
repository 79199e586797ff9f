"""Where a tuning evaluation's draw noise comes from, and how many draws average it away.

    .venv/bin/python tests/benchmarks/tuning_draw_noise.py [draws] [level ...]

An analysis, not a test (docs/tuning.md, "How much of the table is the draw"). On the
tuning experiment's scenarios (``+experiment=tune``'s dataset and levels, built or reused
under ``$ENEAD_CACHE_DIR``) it evaluates a few configurations per level with the detector
emulators drawn ``draws`` times (seeds 0..draws-1 of the evaluator's draw stream) and prints,
per configuration, the standard deviation over the draws of the vehicle NDS and of each of
its parts (per class AP, the TP errors' scores), each part's share of the NDS variance, and
the draws needed for the mean's std to fall below 0.002. Every figure is emulated.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from enead.perception.configuration import Configuration, ConfigurationEvaluator
from enead.perception.nds import MEAN_AP_WEIGHT, TP_METRICS, concat_frames, vehicle_metrics
from enead.tuning.experiment import TuningInputs

TARGET_STD = 0.002
CONFIGURATIONS = (
    {"model": "bevfusion_e", "skip": 0, "interpolation": "linear"},
    {"model": "bevfusion_e", "skip": 4, "interpolation": "prediction"},
    {"model": "sparsefusion", "skip": 2, "interpolation": "prediction"},
    {"model": "sparsebev", "skip": 4, "interpolation": "linear"},
)


def parts(
    evaluator: ConfigurationEvaluator, configuration: Configuration, draw: int
) -> dict[str, float]:
    """The NDS's parts, each as its weighted share of the NDS (they sum to the NDS)."""
    gts, dets, frames, _ = evaluator.filled(configuration, draw)
    gt, n = concat_frames(gts, frames)
    det, _ = concat_frames(dets, frames)
    metrics = vehicle_metrics(gt, det, n)
    weight = MEAN_AP_WEIGHT + len(TP_METRICS)
    classes = len(metrics.per_class)
    out = {
        f"AP {c}": MEAN_AP_WEIGHT * m.mean_ap / classes / weight
        for c, m in metrics.per_class.items()
    }
    for name, error in metrics.tp_errors.items():
        out[name] = max(1.0 - error, 0.0) / weight
    out["NDS"] = metrics.nds
    return out


def main(draws: int, chosen_levels: list[int]) -> None:
    inputs = TuningInputs.compose([], workers=2, purpose="the draw-noise script")
    start = time.perf_counter()
    for level in chosen_levels or range(1, inputs.levels.count + 1):
        evaluator = inputs.evaluator(level)  # one draw: this script draws them one by one
        print(f"\nlevel {level}: {len(evaluator.records)} scenarios")
        for knobs in CONFIGURATIONS:
            configuration = Configuration.from_knobs(knobs, inputs.groups["perception"])
            rows = [parts(evaluator, configuration, draw) for draw in range(draws)]
            names = list(rows[0])
            table = np.array([[r.get(k, np.nan) for k in names] for r in rows])
            std = np.nanstd(table, axis=0, ddof=1)
            nds_var = std[-1] ** 2
            needed = int(np.ceil((std[-1] / TARGET_STD) ** 2))
            print(
                f"  {configuration}: NDS {table[:, -1].mean():.4f}, std over {draws} draws "
                f"{std[-1]:.4f} (draws for a mean's std < {TARGET_STD}: {needed})"
            )
            for name, s in zip(names[:-1], std[:-1], strict=True):
                print(f"      {name:12s} std {s:.4f}  variance share {s * s / nds_var:5.2f}")
    print(f"\n{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    main(count, [int(a) for a in sys.argv[2:]])
