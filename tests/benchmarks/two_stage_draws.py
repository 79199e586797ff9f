"""How many draws the two-stage rule (tune.target_sem) takes per level, from a 16-draw table.

    .venv/bin/python tests/benchmarks/two_stage_draws.py [draws] [target_sem] [pilot] [most]

An analysis, not a test (docs/tuning.md, "How much of the table is the draw"). It reads the
tuning study's table of every configuration on every level averaged over ``draws`` emulator
draws (default 16; ``python -m enead.tuning.study --draws 16`` builds and caches it, this
builds it when missing), takes each configuration's draw std s = its standard error x
sqrt(draws), and prints per level the draws Stein's two-stage rule would take for
``target_sem`` (default 0.002) from a pilot of ``pilot`` (default 4, at most ``most`` = 32):
clip(ceil((s / target)^2), pilot, most), median, mean and max over the configurations, and
the share of configurations whose standard error then meets the target. The pilot's own std
is noisy, so a run's counts scatter around these (they are the rule's expectation given s).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from enead.tuning.study import build_table


def main(draws: int, target: float, pilot: int, most: int) -> None:
    table = build_table([f"tune.draws={draws}"], workers=2)
    print(f"{draws}-draw table, target standard error {target}, pilot {pilot}, at most {most}")
    print(
        "| level | draw std s, median (max) | draws taken: median / mean / max | meets the target |"
    )
    print("|---|---|---|---|")
    total = 0.0
    for level, sems in sorted(table["sems"].items()):
        s = np.array(sems) * math.sqrt(draws)
        taken = np.clip(np.ceil((s / target) ** 2), pilot, most)
        meets = np.mean(s / np.sqrt(taken) <= target)
        total += taken.mean()
        print(
            f"| {level} | {np.median(s):.4f} ({s.max():.4f}) | {np.median(taken):.0f} / "
            f"{taken.mean():.1f} / {taken.max():.0f} | {meets:.0%} |"
        )
    print(f"mean draws per evaluation over the levels: {total / len(table['sems']):.1f}")


if __name__ == "__main__":
    values = sys.argv[1:]
    main(
        int(values[0]) if len(values) > 0 else 16,
        float(values[1]) if len(values) > 1 else 0.002,
        int(values[2]) if len(values) > 2 else 4,
        int(values[3]) if len(values) > 3 else 32,
    )
