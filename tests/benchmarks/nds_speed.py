"""Vehicle NDS's run time on the tuning's own inputs, for comparing two versions of the code.

    PYTHONPATH=<tree>/src .venv/bin/python tests/benchmarks/nds_speed.py [repeats]
    .venv/bin/python tests/benchmarks/nds_speed.py --profile

Times ``vehicle_metrics`` on the detections the tuning evaluates (the tuning dataset's level-1
training scenarios, BEVFusion-e every frame and every 4th frame linearly filled; draw 0 from
the detection cache, built when missing) and on the NDS benchmark's synthetic case
(tests/benchmarks/test_bench_nds.py: 4,000 frames x 15 boxes). Prints the median of
``repeats`` runs (default 5) and a digest of the metrics, so that two trees run one after the
other in the same minutes give a ratio and show the same numbers (docs/performance.md).
``--profile``: cProfile of three calls on the first tuning case, by internal time.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from enead.perception.configuration import Configuration
from enead.perception.nds import concat_frames, vehicle_metrics
from enead.tuning.experiment import TuningInputs

sys.path.insert(0, str(Path(__file__).parent))
from test_bench_nds import case  # noqa: E402


def tuning_cases() -> list[tuple]:
    inputs = TuningInputs.compose([], workers=2, purpose="the NDS speed script")
    evaluator = inputs.evaluator(1)
    cases = []
    for skip in (0, 3):
        configuration = Configuration("bevfusion_e", skip, "linear")
        gts, dets, frames, _ = evaluator.filled(configuration)
        gt, n = concat_frames(gts, frames)
        det, _ = concat_frames(dets, frames)
        cases.append((f"tuning level 1, {configuration}", gt, det, n))
    return cases


def main(repeats: int) -> None:
    gt, det, frames = case()
    cases = [*tuning_cases(), ("synthetic 4,000 frames x 15 boxes", gt, det, frames)]
    for name, gt, det, frames in cases:
        vehicle_metrics(gt, det, frames)  # compiled loops and caches warm
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            metrics = vehicle_metrics(gt, det, frames)
            times.append(time.perf_counter() - start)
        digest = hashlib.sha256(json.dumps(metrics.summary()).encode()).hexdigest()[:12]
        print(
            f"{name}: {len(gt)} GT / {len(det)} detections, median {np.median(times):.3f} s "
            f"over {repeats} (metrics {digest})"
        )


def profile() -> None:
    import cProfile
    import pstats

    _, gt, det, frames = tuning_cases()[0]
    vehicle_metrics(gt, det, frames)
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(3):
        vehicle_metrics(gt, det, frames)
    profiler.disable()
    pstats.Stats(profiler).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    if sys.argv[1:] == ["--profile"]:
        profile()
    else:
        main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
