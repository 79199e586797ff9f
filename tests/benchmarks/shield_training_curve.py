"""How a training run's collisions and the shield's overrides change along its budget.

    .venv/bin/python tests/benchmarks/shield_training_curve.py RUN_DIR [RUN_DIR ...] [--parts 10]

Each RUN_DIR is a decision run (``+experiment=decision``, with or without
``decision.training.shield``). From its CSV log (logs/version_*/metrics.csv) it prints, per
tenth of the logged batches: the training episodes that ended in a collision (the share of
``train/episode_terminated``, one value per batch with an ending episode, so a mean of
batch shares) and, for a run trained under the shield, the share of collected steps whose
action the shield changed (``train/shield_overrides``). Read beside the unshielded run of the
same seed: whether the network learns to stop proposing what the shield refuses, and
whether its training drives crash less.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd


def curve(run: Path, parts: int) -> dict[str, list[float | None]]:
    logs = sorted(run.glob("logs/version_*/metrics.csv"))
    if not logs:
        raise SystemExit(f"{run}: no logs/version_*/metrics.csv (a decision run's CSV log)")
    frame = pd.concat([pd.read_csv(path) for path in logs], ignore_index=True)
    out: dict[str, list[float | None]] = {}
    for column, name in (
        ("train/episode_terminated", "crashed episodes"),
        ("train/shield_overrides", "steps overridden"),
    ):
        if column not in frame:
            continue
        values = frame[column].dropna().to_numpy()
        chunks = np.array_split(values, parts) if len(values) else []
        out[name] = [float(c.mean()) if len(c) else None for c in chunks]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--parts", type=int, default=10)
    args = parser.parse_args()
    header = ["run", "measure", *(f"{i + 1}/{args.parts}" for i in range(args.parts))]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for run in args.runs:
        for name, values in curve(run, args.parts).items():
            cells = ["-" if v is None else f"{v:.3f}" for v in values]
            print(f"| {run} | {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
