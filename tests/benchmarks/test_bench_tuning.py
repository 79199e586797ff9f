"""Proposal overhead of the enead_bo engine: one ask() over the paper's 80 configurations.

Target (issue: knob tuning): at most 100 ms per iteration on these CPUs.
"""

from __future__ import annotations

import numpy as np
import pytest

from enead.tuning.engine import Instance, meta_prior
from enead.tuning.surrogate import DiscreteSpace

pytestmark = pytest.mark.benchmark

SPACE = DiscreteSpace.of(
    {
        "model": ["sparsebev", "sparsefusion", "bevfusion", "bevfusion_e"],
        "skip": list(range(10)),
        "interpolation": ["linear", "prediction"],
    }
)
GFLOPS = {"sparsebev": 60.0, "sparsefusion": 250.0, "bevfusion": 500.0, "bevfusion_e": 1000.0}
NDS = {"sparsebev": 0.55, "sparsefusion": 0.71, "bevfusion": 0.72, "bevfusion_e": 0.76}


def values(c):
    return {
        "flops": GFLOPS[c["model"]] / (c["skip"] + 1),
        "nds": NDS[c["model"]]
        - 0.004 * c["skip"] * (1.5 if c["interpolation"] == "linear" else 1.0),
    }


@pytest.mark.parametrize(
    "observed, meta, uncertainty, acquisition",
    [
        (10, False, "residual", "ehvi"),
        (40, False, "residual", "ehvi"),
        (40, True, "residual", "ehvi"),
        (40, True, "own_data", "ehvi"),
        (10, False, "residual", "requirements"),  # #26: the requirement-aware acquisition
        (40, True, "residual", "requirements"),
    ],
)
def test_ask_with_80_configurations(benchmark, observed, meta, uncertainty, acquisition):
    configurations = SPACE.configurations()
    low = SPACE.index({"model": "sparsebev", "skip": 9, "interpolation": "linear"})
    high = SPACE.index({"model": "bevfusion_e", "skip": 0, "interpolation": "linear"})
    prior = meta_prior([np.random.default_rng(0).uniform(0, 1, (80, 2))]) if meta else None
    tuner = Instance(
        SPACE,
        {"flops": "minimize", "nds": "maximize"},
        (low, high),
        prior=prior,
        meta_uncertainty=uncertainty,
        acquisition_kind=acquisition,
        requirements=[0.69, 0.70, 0.71, 0.72, 0.73, 0.74, 0.75, 0.76],
    )
    order = [low, high] + [
        i for i in np.random.default_rng(1).permutation(80) if i not in (low, high)
    ]
    for index in order[:observed]:
        tuner.tell(int(index), values(configurations[int(index)]))
    picks = benchmark(tuner.ask)
    assert picks and picks[0] not in tuner.evaluated
