"""A short decision training under two code trees, timed alternately, its policies compared.

    git worktree add /tmp/base <commit>
    .venv/bin/python tests/benchmarks/training_speedup.py /tmp/base RUN_DIR [--rounds N]
        [--frames F] [--agent enead]

Trains ``agent`` for F frames (8,000 by default: 7,000 of them learning, 3,500 updates) on the
recorded run's levels and dictionary (RUN_DIR: a `make reproduce` report folder) in one
process, as the decision stage's jobs do (no collector process), once with the base tree's
code and once with this checkout's, ``--rounds`` times alternating so this VM's drift
reaches both. Prints each run's training seconds (metrics.json ``training.seconds``), their
medians and ratio, and whether both trees' trained policies are equal bit for bit (they
must be for an exact speed-up).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from tree_runs import alternate, train_in_tree  # this folder (a script)


def train(tree: Path, run: Path, out: Path, frames: int, agent: str) -> tuple[float, dict]:
    overrides = [
        "+experiment=decision",
        f"agent={agent}",
        f"levels.file={run}/scenarios/levels.json",
        f"decision.env.perception.dictionary={run}/tuning/dictionary.yaml",
        "decision.training.collector_process=false",
        f"decision.training.total_frames={frames}",
        "decision.training.warmup_frames=1000",
        "decision.eval_workers=1",
        "decision.eval_ground_truth=false",
        "decision.eval_shielded=false",
        f"hydra.run.dir={out}",
    ]
    train_in_tree(tree, overrides)
    metrics = json.loads((out / "metrics.json").read_text())
    policy = torch.load(out / "policy.pt", map_location="cpu", weights_only=False)
    return metrics["training"]["seconds"], policy["acting"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", type=Path, help="the base tree (a git worktree)")
    parser.add_argument("run", type=Path, help="the recorded run's report folder")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--frames", type=int, default=8000)
    parser.add_argument("--agent", default="enead")
    args = parser.parse_args()
    run = args.run.resolve()
    policies = alternate(
        args.base, args.rounds, lambda tree, out: train(tree, run, out, args.frames, args.agent)
    )
    same = policies["base"].keys() == policies["this"].keys() and all(
        torch.equal(policies["base"][k], policies["this"][k]) for k in policies["base"]
    )
    print("policies identical:", same)


if __name__ == "__main__":
    main()
