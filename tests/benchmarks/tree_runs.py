"""Shared by the two-tree speed-up scripts (loop_speedup.py, training_speedup.py): an
`enead.train` job under a tree's code, and rounds that alternate the trees."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

THIS_TREE = Path(__file__).resolve().parents[2]


def train_in_tree(tree: Path, overrides: list[str]) -> None:
    """``python -m enead.train OVERRIDES`` with ``tree``'s code first on the path."""
    subprocess.run(
        [sys.executable, "-m", "enead.train", *overrides],
        check=True,
        env={**os.environ, "PYTHONPATH": str(tree / "src")},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def alternate(base: Path, rounds: int, run: Callable[[Path, Path], tuple[float, object]]):
    """``rounds`` of ``run(tree, out) -> (seconds, result)`` for the base tree then this one;
    prints each, the medians and their ratio; returns the first round's results by tree."""
    seconds: dict[str, list[float]] = {"base": [], "this": []}
    results = {}
    with tempfile.TemporaryDirectory() as scratch:
        for round_ in range(rounds):
            for name, tree in (("base", base.resolve()), ("this", THIS_TREE)):
                took, result = run(tree, Path(scratch) / f"{name}-{round_}")
                seconds[name].append(took)
                results.setdefault(name, result)
                print(f"round {round_ + 1}: {name} {took:.1f} s", flush=True)
    old, new = (statistics.median(seconds[k]) for k in ("base", "this"))
    print(f"median: base {old:.1f} s, this {new:.1f} s, speed-up {old / new:.2f}x")
    return results
