"""Progress of long work: the total, the ETA, and a log line at a steady rate (train.log)."""

from __future__ import annotations

import logging

import pytest

from enead.utils.progress import Progress, duration_text


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_the_log_gets_the_total_and_the_eta_at_a_steady_rate_not_every_update(caplog):
    clock = Clock()
    caplog.set_level(logging.INFO, logger="enead.progress")
    with Progress(1000, "training", "frames", log_every_s=30, bar=False, clock=clock) as p:
        for _ in range(100):  # 100 updates of 10 frames, one each second
            clock.now += 1.0
            p.advance(10, loss=0.5)
    lines = [r.getMessage() for r in caplog.records]
    # at the first update, then every 30 s (31, 61, 91 s), then once at the end
    assert len(lines) == 5
    assert lines[0] == "training: 10 / 1,000 frames (1 %), 1 s elapsed, ETA 1.6 min; loss 0.5"
    assert lines[1].startswith("training: 310 / 1,000 frames (31 %), 31 s elapsed, ETA 69 s")
    assert lines[-1] == "training: 1,000 / 1,000 frames (100 %), 1.7 min elapsed, ETA 0 s"


def test_a_resumed_run_estimates_from_its_own_rate():
    clock = Clock()
    p = Progress(1000, "training", "frames", initial=600, bar=False, clock=clock)
    assert p.eta_s() is None  # nothing done by this run yet
    clock.now = 10.0
    p.advance_to(700)  # 100 frames in 10 s: 300 left take 30 s (not 300 * 10 / 700)
    assert p.eta_s() == pytest.approx(30.0)
    p.advance_to(5000)
    assert p.done == 1000  # never beyond the total


def test_durations_read_in_a_unit_that_fits():
    assert [duration_text(s) for s in (42, 210, 7560)] == ["42 s", "3.5 min", "2.1 h"]
    with pytest.raises(ValueError, match="total = -1"):
        Progress(-1, "x", "y", bar=False)
