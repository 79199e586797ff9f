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
from pathlib import Path

from tree_runs import alternate, train_in_tree  # this folder (a script)


def drive(tree: Path, run: Path, out: Path, repeats: int) -> tuple[float, list]:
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
    train_in_tree(tree, overrides)
    metrics = json.loads((out / "metrics.json").read_text())
    return metrics["seconds"], metrics["episodes"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", type=Path, help="the base tree (a git worktree)")
    parser.add_argument("run", type=Path, help="the recorded run's report folder")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    run = args.run.resolve()
    episodes = alternate(
        args.base, args.rounds, lambda tree, out: drive(tree, run, out, args.repeats)
    )
    print("episodes identical:", episodes["base"] == episodes["this"])


if __name__ == "__main__":
    main()
