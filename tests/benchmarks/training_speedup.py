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
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parents[2]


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
    environment = {**os.environ, "PYTHONPATH": str(tree / "src")}
    subprocess.run(
        [sys.executable, "-m", "enead.train", *overrides],
        check=True,
        env=environment,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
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
    seconds: dict[str, list[float]] = {"base": [], "this": []}
    policies = {}
    with tempfile.TemporaryDirectory() as scratch:
        for round_ in range(args.rounds):
            for name, tree in (("base", args.base.resolve()), ("this", HERE)):
                out = Path(scratch) / f"{name}-{round_}"
                took, acting = train(tree, args.run.resolve(), out, args.frames, args.agent)
                seconds[name].append(took)
                policies.setdefault(name, acting)
                print(f"round {round_ + 1}: {name} {took:.1f} s of training", flush=True)
    base, this = (statistics.median(seconds[k]) for k in ("base", "this"))
    print(f"median: base {base:.1f} s, this {this:.1f} s, speed-up {base / this:.2f}x")
    same = policies["base"].keys() == policies["this"].keys() and all(
        torch.equal(policies["base"][k], policies["this"][k]) for k in policies["base"]
    )
    print("policies identical:", same)


if __name__ == "__main__":
    main()
