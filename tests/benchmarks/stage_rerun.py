"""Rerun late stages of a recorded `make reproduce` with this code; time them, compare results.

    .venv/bin/python tests/benchmarks/stage_rerun.py RUN_DIR OUT_DIR
        [--stages end_to_end requirements]

Copies what the named stages read from RUN_DIR (the levels, the dictionary and its tuning
summary, both policies, the classifier's checkpoint) into OUT_DIR, runs each stage as `make
reproduce` does (enead.reproduce.run_stage: the same recipes, workers and drive sharing),
and prints its seconds beside the recorded run's, then whether each job's metrics equal the
recorded job's (timings, ``drives_of`` and the inputs' paths aside). For exact speed-ups of
those stages: the results must not move, only the seconds.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from enead.reproduce import STAGES, run_stage

INPUTS = (
    "scenarios/levels.json",
    "tuning/dictionary.yaml",
    "tuning/metrics.json",
    "decision/enead/policy.pt",
    "decision/rpdqn/policy.pt",
    "classifier/checkpoints/last.ckpt",
)
TIMINGS = {"seconds", "wall_time_s", "drives_of"}


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--stages", nargs="+", default=["end_to_end", "requirements"])
    args = parser.parse_args()
    for relative in INPUTS:
        target = args.out / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(args.run / relative, target)
    stages = {stage.name: stage for stage in STAGES}
    for name in args.stages:
        stage = stages[name]
        started = time.perf_counter()
        run_stage(stage, args.out / name, smoke=False)
        seconds = time.perf_counter() - started
        recorded = json.loads((args.run / name / "stage_seconds.json").read_text())["seconds"]
        print(f"{name}: {seconds:.0f} s (recorded run: {recorded:.0f} s)", flush=True)
        for job in stage.jobs:
            # the inputs' paths name the copies: read them as the recorded run's
            text = (args.out / name / job / "metrics.json").read_text()
            new = json.loads(text.replace(str(args.out.resolve()), str(args.run.resolve())))
            old = json.loads((args.run / name / job / "metrics.json").read_text())
            same = _without_timings(new) == _without_timings(old)
            shared = f" (drives of {new['drives_of']})" if new.get("drives_of") else ""
            print(f"  {job}: {'identical' if same else 'DIFFERENT'} results{shared}")


if __name__ == "__main__":
    main()
