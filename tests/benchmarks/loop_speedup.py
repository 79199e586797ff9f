"""EneAD's end-to-end drive (the classifier in the loop) under two code trees, timed alternately.

    git worktree add /tmp/base <commit>
    .venv/bin/python tests/benchmarks/loop_speedup.py /tmp/base RUN_DIR [--rounds N] [--repeats R]

Drives the recorded run's EneAD job (RUN_DIR: a `make reproduce` report folder, whose
scenarios, tuning, decision and classifier stages give the inputs) with ``end_to_end.repeats
= R`` (1 by default: the 11 test routes once), once with the base tree's code and once with
this checkout's, ``--rounds`` times alternating, so this VM's drift reaches both. Prints each
run's driving seconds (the job's ``seconds``: the drives, not the job's start-up), their
medians and ratio, and whether the two trees' episodes are identical (they must be: the
speed-ups are exact).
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

HERE = Path(__file__).resolve().parents[2]


def drive(tree: Path, run: Path, out: Path, repeats: int) -> dict:
    overrides = [
        "+experiment=end_to_end",
        "framework=enead",
        f"levels.file={run}/scenarios/levels.json",
        f"end_to_end.env.perception.dictionary={run}/tuning/dictionary.yaml",
        f"end_to_end.policies.enead={run}/decision/enead/policy.pt",
        f"end_to_end.policies.rpdqn={run}/decision/rpdqn/policy.pt",
        f"end_to_end.classifier.checkpoint={run}/classifier/checkpoints/last.ckpt",
        f"end_to_end.repeats={repeats}",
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
    return json.loads((out / "metrics.json").read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", type=Path, help="the base tree (a git worktree)")
    parser.add_argument("run", type=Path, help="the recorded run's report folder")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    seconds: dict[str, list[float]] = {"base": [], "this": []}
    episodes = {}
    with tempfile.TemporaryDirectory() as scratch:
        for round_ in range(args.rounds):
            for name, tree in (("base", args.base.resolve()), ("this", HERE)):
                out = Path(scratch) / f"{name}-{round_}"
                metrics = drive(tree, args.run.resolve(), out, args.repeats)
                seconds[name].append(metrics["seconds"])
                episodes.setdefault(name, metrics["episodes"])
                print(f"round {round_ + 1}: {name} {metrics['seconds']:.1f} s", flush=True)
    base, this = (statistics.median(seconds[k]) for k in ("base", "this"))
    print(f"median: base {base:.1f} s, this {this:.1f} s, speed-up {base / this:.2f}x")
    print("episodes identical:", episodes["base"] == episodes["this"])


if __name__ == "__main__":
    main()
