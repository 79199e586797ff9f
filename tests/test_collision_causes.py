"""The collision-cause script's classification (tests/benchmarks/collision_causes.py), on
synthetic traces whose cause is known by construction."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from enead.decision.env import EnvSettings

_PATH = Path(__file__).parent / "benchmarks" / "collision_causes.py"
_SPEC = importlib.util.spec_from_file_location("collision_causes", _PATH)
causes = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(causes)


def _trace(*, gap0=40.0, closing=8.0, command=0.0, perceived_offset=0.0, change_at=None):
    """30 steps of 0.1 s closing in on a leader at a constant closing speed; TTC < 4 s
    from where the gap falls below 4 s x closing."""
    steps = []
    for i in range(30):
        gap = max(gap0 - closing * 0.1 * i, 0.0)
        steps.append(
            {
                "time_s": 0.1 * (i + 1),
                "speed_mps": 25.0,
                "lane": 1 if change_at is None or i < change_at else 2,
                "target_lane": 1 if change_at is None or i < change_at else 2,
                "changing": change_at is not None and i == change_at,
                "command_mps2": command,
                "executed_mps2": command,
                "greedy_gap2": 0.0,
                "ttc_s": gap / closing,
                "true_gap_m": gap,
                "closing_mps": closing,
                "perceived_gap_m": gap + perceived_offset,
                "reward": 1.0,
            }
        )
    return steps


REAR_END = {"collision": {"type": "collision", "ego": "collider"}}


@pytest.mark.parametrize(
    ("trace", "episode", "cause"),
    [
        (_trace(), REAR_END, "did not brake"),  # 8 m/s closing over 32 m needs 1 m/s^2
        (_trace(command=-3.0), REAR_END, "braked, leader slowed more"),  # (not simulated)
        (_trace(gap0=8.0, closing=8.0), REAR_END, "braking limit"),  # needs 4 m/s^2 > 3
        (_trace(perceived_offset=20.0), REAR_END, "perception"),
        (_trace(change_at=25), REAR_END, "lane change"),
        (_trace(), {"collision": {"type": "side", "ego": "collider"}}, "lane change"),
        (_trace(), {"collision": {"type": "collision", "ego": "victim"}}, "hit from behind"),
    ],
)
def test_the_cause_of_a_known_trace(trace, episode, cause):
    result = causes.explain(trace, episode, EnvSettings(), gamma=0.9)
    assert result["cause"] == cause


def test_the_warning_and_its_discount():
    """TTC < 4 s from the step where the gap is below 32 m: steps 1..29 of 30 (gap 39.2 at
    step 1 is TTC 4.9 s, so the run starts where TTC first drops below 4)."""
    trace = _trace()
    result = causes.explain(trace, REAR_END, EnvSettings(), gamma=0.9)
    below = sum(0 <= s["ttc_s"] < 4.0 for s in trace)
    assert result["warning_steps"] == below
    assert result["penalty_discount"] == pytest.approx(0.9**below)
    first = next(s for s in trace if s["ttc_s"] < 4.0)
    assert result["braking_needed_mps2"] == pytest.approx(8.0**2 / (2 * first["true_gap_m"]))
