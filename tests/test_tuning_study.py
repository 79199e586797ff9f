"""The in-process tuning study at CI size: table, curves, transfer, summary."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from enead.tuning.study import main, normalised_cc, replay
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
    for method in ("heuristic", "rl", "bo", "random"):
        means = [float(r[f"{method}_mean"]) for r in rows]
        assert means[0] <= 1.0 and all(
            b <= a + 1e-12 for a, b in zip(means, means[1:], strict=False)
        )
    summary = (tmp_path / "summary.md").read_text()
    assert "median evaluations to the exhaustive dictionary" in summary
    # every level after the first, from scratch and with both meta priors (CI: 2 levels)
    for variant in ("from scratch", "the paper's mean", "rank-weighted"):
        rows = [line for line in summary.splitlines() if line.startswith("| bo, level 2, ")]
        assert any(variant in row for row in rows), variant
    transfer = list(csv.DictReader(open(tmp_path / "transfer.csv")))
    assert {"scratch_mean", "meta_mean", "rank_mean"} <= set(transfer[0])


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
