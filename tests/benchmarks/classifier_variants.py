"""Classifier variants against the default, per true level, with intervals over test scenarios.

    .venv/bin/python tests/benchmarks/classifier_variants.py LABEL=RUN_DIR:SEED ...

Every run is a trained classifier (``python -m enead.train +experiment=classifier ...
hydra.run.dir=RUN_DIR seed=SEED``: RUN_DIR/checkpoints/last.ckpt, and the image manifest
its metrics.json names); runs with the same LABEL are one variant's seeds, and the first
LABEL is the reference. Runs of the same seed share their images and test scenarios, so
they are compared on the same images: per run, the test accuracy by argmax (the MC passes' mean
probability, seeded) overall and per true level, and after the paper's override (u > G ->
hardest, G the run's own); per variant, the mean over its seeds; per variant against the
reference, the mean over seeds of the paired difference (same seed, same scenarios). 95 %
intervals by percentile bootstrap over test scenarios (a scenario's images move together);
a mean over seeds draws seeds, then scenarios within each drawn seed (two levels), so its
interval covers the spread between trained networks. An analysis, not a code path.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from override_threshold import load  # this folder (a script)

from enead.classifier.experiment import _mc_test

RESAMPLES = 2000
FIGURES = ("argmax", "argmax L1", "argmax L2", "argmax L3", "argmax L4", "override", "override L3")


def per_scenario_counts(run_dir: str, seed: int):
    """(test scenario keys, {figure: (hits, totals) per scenario}) of one run."""
    manifest_path = json.loads(Path(run_dir, "metrics.json").read_text())["dataset"]["manifest"]
    module, manifest, data = load(f"{run_dir}/checkpoints/last.ckpt", manifest_path, seed)
    decision, truth = _mc_test(module, data.test_dataloader())
    truth = truth.numpy()
    argmax, overridden = decision.raw_level.numpy(), decision.level.numpy()
    scenarios = sorted(set(data.test_scenarios))
    index = np.array([scenarios.index(key) for key in data.test_scenarios])
    masks = {"argmax": np.ones_like(truth, bool), "override": np.ones_like(truth, bool)}
    masks |= {f"argmax L{k + 1}": truth == k for k in range(manifest.levels)}
    masks["override L3"] = truth == 2
    counts = {}
    for figure, mask in masks.items():
        right = (overridden if figure.startswith("override") else argmax) == truth
        hits = np.bincount(index[mask], weights=right[mask], minlength=len(scenarios))
        totals = np.bincount(index[mask], minlength=len(scenarios)).astype(float)
        counts[figure] = (hits, totals)
    return scenarios, counts


def share(hits: np.ndarray, totals: np.ndarray, rows: np.ndarray) -> float:
    total = totals[rows].sum()
    return float(hits[rows].sum() / total) if total else float("nan")


def interval(statistic, scenarios: list[int], rng) -> list[float]:
    """Percentile 95 % interval of statistic(drawn runs, scenario rows per drawn run), where
    run r has ``scenarios[r]`` test scenarios."""
    runs, values = len(scenarios), []
    for _ in range(RESAMPLES):
        drawn = rng.integers(runs, size=runs) if runs > 1 else np.zeros(1, int)
        values.append(
            statistic(drawn, [rng.integers(scenarios[d], size=scenarios[d]) for d in drawn])
        )
    return [float(v) for v in np.nanpercentile(values, [2.5, 97.5])]


def main(specs: list[str]) -> None:
    runs = defaultdict(dict)  # label -> seed -> counts
    scenarios = {}  # seed -> test scenario keys
    for spec in specs:
        label, where = spec.split("=", 1)
        run_dir, seed = where.rsplit(":", 1)
        keys, counts = per_scenario_counts(run_dir, int(seed))
        if scenarios.setdefault(int(seed), keys) != keys:
            raise ValueError(f"{run_dir}: other test scenarios than the other seed-{seed} runs")
        runs[label][int(seed)] = counts
    rng = np.random.default_rng(0)
    sizes = {seed: len(keys) for seed, keys in scenarios.items()}
    print(f"test scenarios per seed {sizes}; 95 % intervals over scenarios (and seeds)\n")
    print("| variant | seed | " + " | ".join(FIGURES) + " |")
    print("|---|---|" + "---|" * len(FIGURES))
    for label, seeds in runs.items():
        for seed, counts in seeds.items():
            cells = []
            for figure in FIGURES:
                hits, totals = counts[figure]
                ci = interval(
                    lambda _, rows, h=hits, t=totals: share(h, t, rows[0]), [sizes[seed]], rng
                )
                every = np.arange(sizes[seed])
                cells.append(f"{share(hits, totals, every):.3f} [{ci[0]:.2f}, {ci[1]:.2f}]")
            print(f"| {label} | {seed} | " + " | ".join(cells) + " |")
    reference = next(iter(runs))
    print("\nMeans over seeds, and the paired difference to the reference "
          f"({reference!r}; same seeds and scenarios):\n")  # fmt: skip
    print("| variant | seeds | " + " | ".join(FIGURES) + " |")
    print("|---|---|" + "---|" * len(FIGURES))
    for label, seeds in runs.items():
        common = sorted(set(seeds) & set(runs[reference]))
        rows = []
        for figure in FIGURES:
            own = [seeds[s][figure] for s in sorted(seeds)]
            own_sizes = [sizes[s] for s in sorted(seeds)]

            def mean(drawn, picks, own=own):
                return np.nanmean([share(*own[d], p) for d, p in zip(drawn, picks, strict=True)])

            ci = interval(mean, own_sizes, rng)
            whole = [np.arange(n) for n in own_sizes]
            cell = f"{mean(range(len(own)), whole):.3f} [{ci[0]:.2f}, {ci[1]:.2f}]"
            if label != reference and common:
                pairs = [(seeds[s][figure], runs[reference][s][figure]) for s in common]
                pair_sizes = [sizes[s] for s in common]

                def gain(drawn, picks, pairs=pairs):
                    return np.nanmean(
                        [
                            share(*pairs[d][0], p) - share(*pairs[d][1], p)
                            for d, p in zip(drawn, picks, strict=True)
                        ]  # fmt: skip
                    )

                ci = interval(gain, pair_sizes, rng)
                estimate = gain(range(len(pairs)), [np.arange(n) for n in pair_sizes])
                cell += f"; {estimate:+.3f} [{ci[0]:+.2f}, {ci[1]:+.2f}]"
            rows.append(cell)
        print(f"| {label} | {len(seeds)} | " + " | ".join(rows) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
