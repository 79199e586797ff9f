"""MC-dropout decision of the paper (section "Network Architecture", its last equations).

Given the head's probability vectors P^1..P^T of T stochastic passes over one encoding:

    y_hat = argmax( (1/T) sum_i P^i )
    u     = (1/T) sum_i ( p^i_{y_hat} - (1/T) sum_j p^j_{y_hat} )^2      (population variance)
    if u > G: y_hat = k                                                  (the hardest level)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class McDecision:
    level: torch.Tensor  # (B,) 0-based, after the override
    raw_level: torch.Tensor  # (B,) 0-based argmax of the mean probability
    uncertainty: torch.Tensor  # (B,) u
    uncertain: torch.Tensor  # (B,) bool, u > G
    mean_probability: torch.Tensor  # (B, k)


def mc_dropout_decision(probabilities: torch.Tensor, threshold: float) -> McDecision:
    """``probabilities``: (T, B, k) softmax outputs of T passes; ``threshold``: G."""
    if probabilities.ndim != 3:
        raise ValueError(
            f"expected (passes, batch, levels) probabilities, got {probabilities.shape}"
        )
    mean = probabilities.mean(dim=0)
    raw = mean.argmax(dim=1)
    chosen = probabilities.gather(2, raw.view(1, -1, 1).expand(probabilities.shape[0], -1, 1))
    uncertainty = chosen.squeeze(2).var(dim=0, unbiased=False)
    uncertain = uncertainty > threshold
    hardest = probabilities.shape[2] - 1
    level = torch.where(uncertain, torch.full_like(raw, hardest), raw)
    return McDecision(level, raw, uncertainty, uncertain, mean)


def calibrated_threshold(decision: McDecision, truth: torch.Tensor, moved_share: float) -> float:
    """A G on the model's own scale of u: the smallest value that moves at most
    ``moved_share`` of the images the argmax gets right to the hardest level (u > G), read
    on a held-out split (the validation images). The paper's G = 0.02 is a number on its
    model's scale; this rule keeps the override's cost in accuracy bounded whatever the
    scale, and what it moves is still the uncertain results."""
    if not 0.0 < moved_share < 1.0:
        raise ValueError(f"moved_share = {moved_share}: a share in (0, 1)")
    right = decision.uncertainty[decision.raw_level == truth].double()
    if right.numel() == 0:
        raise ValueError("no image on this split is classified right: G cannot be calibrated")
    values = torch.sort(right).values
    allowed = int(moved_share * values.numel())  # images allowed above G
    return float(values[values.numel() - 1 - allowed])


def uncertainty_analysis(decision: McDecision, truth: torch.Tensor) -> dict[str, float | int]:
    """The paper's table: among the uncertain results, the share whose raw prediction over-,
    under-estimated or matched the true level (in percent; levels grow with difficulty)."""
    mask = decision.uncertain
    count = int(mask.sum())
    raw, true = decision.raw_level[mask], truth[mask]
    share = (lambda m: 100.0 * float(m.sum()) / count) if count else (lambda m: float("nan"))
    return {
        "uncertain_count": count,
        "uncertain_share_pct": 100.0 * count / max(1, len(truth)),
        "overestimated_pct": share(raw > true),
        "underestimated_pct": share(raw < true),
        "correct_pct": share(raw == true),
    }
