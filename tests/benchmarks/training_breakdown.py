"""Where a short decision training's time goes: wall-clock timers around its pieces.

    ENEAD_CACHE_DIR=... .venv/bin/python tests/benchmarks/training_breakdown.py RUN_DIR
        [--frames F] [--agent enead]

Trains ``agent`` as training_speedup.py does (F frames, 8,000 by default, one process, no
collector process, the recorded run's levels and dictionary from RUN_DIR, a `make
reproduce` report folder), then its 11 test episodes, under the code on PYTHONPATH
(another tree's: PYTHONPATH=<tree>/src; run it twice there, the first run compiles its
numba loops), with timers (no profiler) around the collector's rollouts, the env's steps
and resets, the perception's filled frames, the learner's batches and their parts. Nested
pieces are inside their parents. Prints seconds, calls and milliseconds per call.
"""

from __future__ import annotations

import argparse
import runpy
import sys
import tempfile
import time
from pathlib import Path

from env_breakdown import calls, spent, timed  # this folder (a script)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="the recorded run's report folder")
    parser.add_argument("--frames", type=int, default=8000)
    parser.add_argument("--agent", default="enead")
    parser.add_argument(
        "--out", type=Path, default=None, help="the run folder (default: a fresh temporary one)"
    )
    args = parser.parse_args()
    from torchrl.collectors._single import Collector
    from torchrl.data import ReplayBuffer

    import enead.decision.env as env_module
    import enead.decision.experiment as experiment
    import enead.decision.module as module
    import enead.decision.onboard as onboard
    import enead.perception.prediction as prediction

    for owner, name, label in (
        (Collector, "rollout", "collector rollouts (training)"),
        (env_module.DrivingEnv, "step", "env.step (training and test)"),
        (env_module.DrivingEnv, "reset", "env.reset (training and test)"),
        (onboard.OnboardPerception, "_detections", "  perception: a frame's boxes"),
        # the predictor: once per key frame since 22e8e27, once per skipped frame before
        (prediction.Predictor, _predictor_call(prediction.Predictor), "    the predictor"),
        (module.DecisionModule, "_train_on", "learner: _train_on"),
        (ReplayBuffer, "sample", "  buffer.sample"),
        (module.DecisionModule, "manual_backward", "  manual_backward"),
        (module.DecisionModule, "clip_gradients", "  clip_gradients"),
        (experiment, "evaluate", "test episodes"),
    ):
        timed(owner, name, label)
    run = args.run.resolve()
    # a fresh folder: a finished run's checkpoint there would be evaluated, not trained again
    out = args.out or Path(tempfile.mkdtemp(prefix="enead-training-breakdown-"))
    sys.argv = [
        "enead.train",
        "+experiment=decision",
        f"agent={args.agent}",
        f"levels.file={run}/scenarios/levels.json",
        f"decision.env.perception.dictionary={run}/tuning/dictionary.yaml",
        "decision.training.collector_process=false",
        f"decision.training.total_frames={args.frames}",
        "decision.training.warmup_frames=1000",
        "decision.eval_workers=1",
        "decision.eval_ground_truth=false",
        "decision.eval_shielded=false",
        f"hydra.run.dir={out}",
    ]
    started = time.perf_counter()
    try:
        runpy.run_module("enead.train", run_name="__main__")
    except SystemExit:
        pass
    print(f"total {time.perf_counter() - started:.1f} s")
    for label, seconds in sorted(spent.items(), key=lambda item: -item[1]):
        per_call = 1000.0 * seconds / max(calls[label], 1)
        print(f"{label:40s} {seconds:7.2f} s {calls[label]:7d} calls {per_call:9.3f} ms a call")


def _predictor_call(predictor: type) -> str:
    return "predict_keys" if hasattr(predictor, "predict_keys") else "fill"


if __name__ == "__main__":
    main()
