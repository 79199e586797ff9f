"""The in-process tuning study at CI size: table, curves, transfer, summary."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from enead.tuning.study import main, replay, table_key
from enead.tuning.study_measures import (
    curve_reach,
    draw_noise,
    evaluations_to_tolerance,
    exhaustive_cc,
    normalised_cc,
    tolerant_costs,
)
from enead.tuning.study_report import _noise_lines
from enead.tuning.surrogate import DiscreteSpace


def test_study_writes_curves_and_summary(tmp_path):
    assert main(["--smoke", "--seeds", "1", "--out", str(tmp_path)]) == 0
    for name in (
        "tuning_curves.csv",
        "tuning_curves.png",
        "transfer.csv",
        "transfer.png",
        "summary.md",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = list(csv.DictReader(open(tmp_path / "tuning_curves.csv")))
    assert rows[0]["iteration"] == "2"
    # after the two anchors every requirement is answered by the highest-computation anchor
    # or the lowest, so the curve starts at most at 1 and never rises
    for method in ("heuristic", "rl", "bo", "bo_requirements", "random"):
        means = [float(r[f"{method}_mean"]) for r in rows]
        assert means[0] <= 1.0 and all(
            b <= a + 1e-12 for a, b in zip(means, means[1:], strict=False)
        )
    summary = (tmp_path / "summary.md").read_text()
    # its provenance: the command that made it, and the date
    assert f"by `python -m enead.tuning.study --smoke --seeds 1 --out {tmp_path}`." in summary
    assert "median evaluations to the exhaustive dictionary | within the noise |" in summary
    # the draw-noise table: one row per level (CI: 2), each with a measured spread
    noise_rows = [line for line in summary.splitlines() if line.startswith("| 1 | 0.")]
    assert len(noise_rows) == 1 and "%" in noise_rows[0]
    assert "The transfer curve (transfer.png, level 2)" in summary
    # every level after the first, from scratch and with both meta priors (CI: 2 levels)
    for variant in ("from scratch", "the paper's mean", "rank-weighted"):
        rows = [line for line in summary.splitlines() if line.startswith("| bo, level 2, ")]
        assert any(variant in row for row in rows), variant
    transfer = list(csv.DictReader(open(tmp_path / "transfer.csv")))
    assert {"scratch_mean", "meta_mean", "rank_mean", "requirements_meta_mean"} <= set(transfer[0])
    # the paired comparisons: the requirement-aware bo against EHVI and random, the transfer
    assert "| from scratch, every level | bo, requirement-aware (w/o meta) | bo (w/o meta) |" in (
        summary
    )
    assert "| level 2 | meta prior (mean) | bo from scratch |" in summary


def test_paired_comparisons_pair_by_level_and_seed_and_count_misses_past_the_budget():
    """_comparison_lines: first minus second run by run; a run that never got there counts
    budget + 1; an interval that excludes 0 says fewer or more, else not distinguishable."""
    from enead.tuning.study_report import _comparison_lines

    reach = {
        "bo": [10, 12, 20, 9, 30, 14],
        "bo_requirements": [4, 5, 6, 4, 7, 5],
        "random": [11, None, 18, 10, 29, 15],  # None: not reached within the budget of 40
    }
    reach_meta = {(2, "meta"): [5, 6, 5], (2, "scratch"): [5, 7, 4]}
    lines = _comparison_lines(reach, reach_meta, budget=40)
    rows = {tuple(c.strip() for c in line.split("|")[2:4]): line for line in lines if "|" in line}
    requirements_vs_bo = rows[("bo, requirement-aware (w/o meta)", "bo (w/o meta)")]
    assert "| 6 | -10.7 |" in requirements_vs_bo and requirements_vs_bo.endswith("| fewer |")
    bo_vs_random = rows[("bo (w/o meta)", "random")]
    assert f"| {np.mean([-1, 12 - 41, 2, -1, 1, -1]):+.1f} |" in bo_vs_random
    meta = rows[("meta prior (mean)", "bo from scratch")]
    assert meta.startswith("| level 2 |") and "| 3 | +0.0 |" in meta
    assert meta.endswith("| not distinguishable |")


def test_exhaustive_replay_gives_the_cheapest_configuration_meeting_each_threshold():
    space = DiscreteSpace.of({"model": ["a", "b", "c"], "skip": [0, 1]})
    values = np.array([[1.0, 0.5], [0.5, 0.45], [3.0, 0.7], [1.5, 0.65], [9.0, 0.8], [4.5, 0.78]])
    tuner = replay("random", space, values, seed=0, budget=6)
    assert tuner.dictionary([0.6, 0.75, 0.9]) == {0.6: 3, 0.75: 5, 0.9: 4}
    # normalised by the anchors' costs 0.5 and 9.0
    want = np.mean([(1.5 - 0.5) / 8.5, (4.5 - 0.5) / 8.5, (9.0 - 0.5) / 8.5])
    assert normalised_cc(tuner, values, [0.6, 0.75, 0.9], 6) == want


def test_study_takes_its_own_requirements_and_refuses_bad_ones(tmp_path, capsys):
    assert main(["--smoke", "--seeds", "1", "--out", str(tmp_path), "--thresholds", "0.5,0.3"]) == 0
    summary = (tmp_path / "summary.md").read_text()
    assert "Requirements (vehicle NDS): 0.3, 0.5" in summary
    assert "per level at 0.5:" in summary  # the one nearest A6 = 0.74
    for bad, message in (
        ("0.5,1.2", "not [1.2]"),
        ("0.5,x", "separated by commas"),
        (",", "in (0, 1)"),
    ):
        with pytest.raises(SystemExit):
            main(["--smoke", "--out", str(tmp_path / "bad"), "--thresholds", bad])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()  # refused before anything is written


VALUES = np.array([[1.0, 0.5], [0.5, 0.45], [3.0, 0.7], [1.5, 0.65], [9.0, 0.8], [4.5, 0.78]])


def test_tolerant_costs_raise_each_requirement_by_the_tolerance():
    # 0.6 -> cheapest meeting 0.6 is 1.5 (0.65); raised by 0.06 to 0.66: 3.0 (0.7);
    # 0.75 + 0.06 = 0.81: nothing meets it -> the highest cost, 9.0
    assert tolerant_costs(VALUES, [0.6, 0.75], 0.0) == {0.6: 1.5, 0.75: 4.5}
    assert tolerant_costs(VALUES, [0.6, 0.75], 0.06) == {0.6: 3.0, 0.75: 9.0}


def test_evaluations_to_tolerance_counts_until_every_answer_is_cheap_enough():
    space = DiscreteSpace.of({"model": ["a", "b", "c"], "skip": [0, 1]})
    # evaluated in order: the anchors 1 (0.5) and 4 (9.0), then 2 (3.0, 0.7), 3 (1.5, 0.65)
    tuner = replay("random", space, VALUES, seed=0, budget=2)
    for index in (2, 3, 0, 5):
        tuner.tell(index, {"flops_per_s": VALUES[index, 0], "vehicle_nds": VALUES[index, 1]})
    # exact at 0.6 needs configuration 3 (the fourth evaluation); within 0.06 configuration 2
    # (3.0) is already as good as the exhaustive answer for 0.66
    assert evaluations_to_tolerance(tuner, VALUES, [0.6], 0.0) == 4
    assert evaluations_to_tolerance(tuner, VALUES, [0.6], 0.06) == 3
    # 0.75 needs configuration 5 (4.5), the sixth; nothing meets 0.81, so the anchor suffices
    assert evaluations_to_tolerance(tuner, VALUES, [0.75], 0.0) == 6
    assert evaluations_to_tolerance(tuner, VALUES, [0.75], 0.06) == 2


def test_draw_noise_measures_the_spread_and_the_answers_another_draw_keeps():
    def table(nds):
        return {"levels": {"1": [[c, q] for c, q in zip(VALUES[:, 0], nds, strict=True)]}}

    first = table(VALUES[:, 1])
    # the second draw moves configuration 3 below 0.6 (the answer for 0.6 becomes 2)
    second = table(VALUES[:, 1] + np.array([0.0, 0.0, 0.0, -0.06, 0.0, 0.0]))
    noise = draw_noise([first, second], [0.6, 0.75])[1]
    assert noise["max_std"] == pytest.approx(0.06 / np.sqrt(2))
    assert noise["median_std"] == 0.0
    assert noise["answers_kept"] == 0.5  # 0.75 keeps 5, 0.6 changes from 3 to 2
    assert "median_sem" not in noise  # one draw per evaluation: no standard error of its own
    first["sems"] = {"1": [0.001, 0.002, 0.003, 0.004, 0.005, 0.02]}  # a --draws table
    averaged = draw_noise([first, second], [0.6, 0.75])[1]
    assert averaged["median_sem"] == pytest.approx(0.0035) and averaged["max_sem"] == 0.02
    lines = _noise_lines({1: averaged})
    assert any(line.startswith("| 1 |") and line.endswith("| 0.0035 (0.0200) |") for line in lines)
    assert any("mean over several emulator draws" in line for line in lines)


def test_the_curve_reading_is_the_first_count_within_five_percent_of_the_floor():
    # VALUES' anchors cost 0.5 and 9.0; at 0.6 and 0.75 the answers cost 1.5 and 4.5
    floor = exhaustive_cc(VALUES, [0.6, 0.75])
    assert floor == pytest.approx(np.mean([1.0 / 8.5, 4.0 / 8.5]))
    seeds = [[1.0, 0.5, 0.2, 0.2], [1.0, 0.3, 0.2, 0.1]]  # means 1.0, 0.4, 0.2, 0.15
    assert curve_reach(seeds, 0.2) == 4  # the third point, at 4 evaluations
    assert curve_reach(seeds, 0.15) == 5
    assert curve_reach(seeds, 0.1) is None


def test_a_tables_key_follows_the_composed_draws_not_only_the_overrides():
    """The same overrides with another evaluation (a changed tune.draws default) must not
    hit the old table; one draw of the run's own seed keeps the key it always had."""
    import hashlib
    import json

    from enead.tuning.experiment import Settings

    identity = [["abc"], {"k": 1}, {"skip": [0, 1]}, 0, []]
    old = hashlib.sha256(json.dumps(identity).encode()).hexdigest()[:16]
    assert table_key(identity, 0, Settings()) == old  # the pre-draws key
    keys = {
        table_key(identity, 0, Settings(draws=16)),
        table_key(identity, 0, Settings(draws=4, target_sem=0.002)),
        table_key(identity, 0, Settings(draws=4, target_sem=0.002, max_draws=8)),
        table_key(identity, 1, Settings()),
        old,
    }
    assert len(keys) == 5
    assert identity == [["abc"], {"k": 1}, {"skip": [0, 1]}, 0, []]  # not changed in place
