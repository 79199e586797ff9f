"""Two end-to-end runs on the same routes, compared pair by pair with 95 % intervals.

    .venv/bin/python tests/benchmarks/end_to_end_pair.py VARIANT_METRICS BASELINE_METRICS

Both are `+experiment=end_to_end` metrics.json files driven on the same test routes (same
band, route and seed, repeats in order: enead.report.intervals.pair_routes). Prints, per
metric, both pooled figures, the variant's difference (or change in percent) against the
baseline with its paired BCa bootstrap interval over the route pairs
(enead.report.intervals.compare, as the report's claims), and what the interval says:
lower / higher where it excludes 0, else not distinguishable. Collided drives are counted
with their share's exact interval. For a variant of one framework (a shield, a threshold)
against the framework as recorded.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from enead.report.ablation import COMPARED, reading
from enead.report.intervals import compare, pair_routes, pooled, share_interval

# the ablation report's comparisons, and the two energies the end-to-end stage adds
ROWS = (
    *COMPARED,
    ("ene_p", "pct_change", "Ene-P kWh/100 km (change, %)"),
    ("ene_d_steady", "pct_change", "Ene-D steady kWh/100 km (change, %)"),
)


def main(variant_path: str, baseline_path: str) -> None:
    variant = json.loads(Path(variant_path).read_text())["episodes"]
    baseline = json.loads(Path(baseline_path).read_text())["episodes"]
    a, b = pair_routes(variant, baseline)
    print(f"{len(a)} paired drives ({len(variant)} variant, {len(baseline)} baseline)")
    for name, episodes in (("variant", a), ("baseline", b)):
        crashed = sum(bool(e["collided"]) for e in episodes)
        low, high = share_interval(crashed, len(episodes))
        print(f"{name}: {crashed} collided of {len(episodes)} [{low:.3f}, {high:.3f}]")
    print("| metric | variant | baseline | variant vs baseline [95 % CI] | reading |")
    print("|---|---|---|---|---|")
    for metric, comparison, label in ROWS:
        result = compare(a, b, metric, comparison)
        low, high = result["ci95"]
        interval = "-" if low is None else f"[{low:+.3f}, {high:+.3f}]"
        print(
            f"| {label} | {pooled(a, metric):.3f} | {pooled(b, metric):.3f} | "
            f"{result['estimate']:+.3f} {interval} | {reading(result['ci95']) or 'no interval'} |"
        )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
