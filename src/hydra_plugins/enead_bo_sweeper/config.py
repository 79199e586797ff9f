"""The sweeper's config (``hydra.sweeper.*``), registered as ``hydra/sweeper=enead_bo``.

docs/tuning.md documents every field; enead.tuning.sweep checks them at set-up. (No
``from __future__ import annotations`` here: OmegaConf reads these annotations as types.)
"""

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore


@dataclass
class EneadBOSweeperConf:
    _target_: str = "hydra_plugins.enead_bo_sweeper.sweeper.EneadBOSweeper"
    # The search space in Hydra's override grammar: name -> "choice(a, b)" / "range(0, 10)".
    params: dict[str, str] = field(default_factory=dict)
    # Ordered: the cost (computation) first, then the quality; name -> minimize | maximize.
    objectives: dict[str, str] = field(default_factory=dict)
    # Tuning instances, one after another: a list of override lists ([[]] = one instance).
    instances: list[list[str]] = field(default_factory=lambda: [[]])
    meta: bool = True  # the meta-surrogate: instance i > 1 starts from the earlier ones
    meta_weighting: str = "mean"  # mean (the paper's average) | rank (ranking-weighted)
    # the meta surrogate's spread: residual (its residual forest's) | own_data (at least that
    # of a forest on the instance's own observations, SMAC's default)
    meta_uncertainty: str = "residual"
    requirements: dict[str, list[float]] = field(default_factory=dict)  # quality thresholds
    # [[lowest-computation overrides], [highest-computation overrides]], or cost_estimate:
    anchors: Any = None
    cost_estimate: Any = None  # dotted path of function(params, app config) -> estimated cost
    # dotted path of function(params, app config) -> the cost objective's exact value: bo then
    # uses it instead of modelling the cost (null: modelled, the paper's form)
    known_cost: Any = None
    method: str = "bo"  # bo | heuristic | rl | random | exhaustive
    # bo's acquisition: ehvi (the paper's) | requirements (the expected reduction of the
    # dictionary's loss over `requirements`; enead.tuning.requirement_gain)
    acquisition: str = "ehvi"
    max_evals: int = 80  # per instance, anchors included
    batch_size: int = 1  # configurations proposed (and launched) together
    seed: int = 0
    max_failure_rate: float = 0.25
    # Stop an instance when the best EHVI is below this share of the current hypervolume for
    # `convergence_patience` proposals in a row (0 = never: run to max_evals).
    convergence_tolerance: float = 0.0
    convergence_patience: int = 5
    # A requirement no evaluated configuration meets: most_accurate (default, the owner's
    # decision: the best quality evaluated, the paper's intent) | highest_cost (the paper's
    # literal rule: the highest-computation configuration).
    fallback: str = "most_accurate"
    # Settings that replace the ones above when the app's config has `smoke: true` (EneAD's
    # +smoke=ci): a CI-sized sweep of the same experiment.
    ci: Any = None


ConfigStore.instance().store(
    group="hydra/sweeper", name="enead_bo", node=EneadBOSweeperConf, provider="enead"
)
