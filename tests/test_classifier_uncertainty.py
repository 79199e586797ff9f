"""The MC-dropout rule against the paper's equations, computed by hand on made-up passes."""

from __future__ import annotations

import pytest
import torch

from enead.classifier.uncertainty import (
    McDecision,
    calibrated_threshold,
    mc_dropout_decision,
    uncertainty_analysis,
)


def _by_hand(passes: list[list[float]], threshold: float) -> tuple[int, float, int]:
    """The paper's y_hat, u and final level for one image, with plain Python loops."""
    t, k = len(passes), len(passes[0])
    mean = [sum(p[j] for p in passes) / t for j in range(k)]
    y_hat = max(range(k), key=lambda j: mean[j])
    mu = sum(p[y_hat] for p in passes) / t
    u = sum((p[y_hat] - mu) ** 2 for p in passes) / t
    return y_hat, u, (k - 1 if u > threshold else y_hat)


# Three images, T = 4 passes, k = 4 levels.
STABLE = [
    [0.7, 0.1, 0.1, 0.1],
    [0.72, 0.1, 0.08, 0.1],
    [0.68, 0.12, 0.1, 0.1],
    [0.7, 0.1, 0.1, 0.1],
]
SHAKY = [
    [0.9, 0.05, 0.03, 0.02],
    [0.2, 0.6, 0.1, 0.1],
    [0.8, 0.1, 0.05, 0.05],
    [0.3, 0.5, 0.1, 0.1],
]
LEVEL3 = [
    [0.1, 0.1, 0.6, 0.2],
    [0.1, 0.2, 0.5, 0.2],
    [0.05, 0.15, 0.55, 0.25],
    [0.1, 0.1, 0.6, 0.2],
]


def test_decision_matches_the_paper_equations():
    images = [STABLE, SHAKY, LEVEL3]
    probabilities = torch.tensor(images, dtype=torch.float64).permute(1, 0, 2)  # (T, B, k)
    decision = mc_dropout_decision(probabilities, threshold=0.02)
    for index, passes in enumerate(images):
        y_hat, u, final = _by_hand(passes, 0.02)
        assert int(decision.raw_level[index]) == y_hat
        assert float(decision.uncertainty[index]) == pytest.approx(u, rel=1e-12)
        assert int(decision.level[index]) == final
    # SHAKY: mean favours level 1 (index 0) but p_0 swings 0.2..0.9: u = 0.0925 > G
    assert decision.uncertain.tolist() == [False, True, False]
    assert decision.level.tolist() == [0, 3, 2]


def test_threshold_bounds():
    probabilities = torch.tensor([SHAKY, STABLE]).permute(1, 0, 2)
    assert mc_dropout_decision(probabilities, 0.0).level.tolist() == [3, 3]  # any spread
    assert mc_dropout_decision(probabilities, 1.0).level.tolist() == [0, 0]  # never
    with pytest.raises(ValueError, match="passes, batch, levels"):
        mc_dropout_decision(probabilities[0], 0.02)


def test_uncertainty_analysis_shares():
    # raw predictions 0, 1, 2, 3 (all uncertain at G = 0) against truths 1, 1, 0, 3
    eye = torch.eye(4)
    passes = torch.stack([eye, eye * 0.5 + 0.125])  # p_y_hat differs between passes
    decision = mc_dropout_decision(passes, 0.0)
    table = uncertainty_analysis(decision, torch.tensor([1, 1, 0, 3]))
    assert table["uncertain_count"] == 4
    assert table["overestimated_pct"] == pytest.approx(25.0)  # raw 2 > truth 0
    assert table["underestimated_pct"] == pytest.approx(25.0)  # raw 0 < truth 1
    assert table["correct_pct"] == pytest.approx(50.0)
    none = uncertainty_analysis(mc_dropout_decision(passes, 1.0), torch.tensor([1, 1, 0, 3]))
    assert none["uncertain_count"] == 0 and none["correct_pct"] != none["correct_pct"]  # NaN


def test_the_calibrated_threshold_moves_at_most_the_share_of_right_answers():
    """G from a held-out split: at most ``moved_share`` of the images the argmax gets right
    have u > G, and G is the smallest such value among them (by hand on 20 + 5 images)."""
    u_right = torch.arange(1, 21, dtype=torch.float64) / 1000.0  # 0.001 .. 0.020
    u_wrong = torch.full((5,), 0.5, dtype=torch.float64)
    raw = torch.cat([torch.zeros(20, dtype=torch.long), torch.ones(5, dtype=torch.long)])
    truth = torch.zeros(25, dtype=torch.long)
    uncertainty = torch.cat([u_right, u_wrong])
    decision = McDecision(raw, raw, uncertainty, uncertainty > 0, torch.zeros(25, 4))
    for share, expected in ((0.05, 0.019), (0.10, 0.018), (0.25, 0.015), (0.01, 0.020)):
        g = calibrated_threshold(decision, truth, share)
        assert g == pytest.approx(expected)
        moved = int((u_right > g).sum())
        assert moved <= share * 20 and moved == int(share * 20)
    assert (u_wrong > calibrated_threshold(decision, truth, 0.05)).all()  # the doubts move
    with pytest.raises(ValueError, match="moved_share"):
        calibrated_threshold(decision, truth, 0.0)
    with pytest.raises(ValueError, match="no image"):
        calibrated_threshold(decision, torch.full((25,), 3), 0.05)
