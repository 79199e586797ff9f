"""Progress of long work: a bar with its total and an ETA, and the same in the run's log.

A tqdm bar is for the person at the terminal; the log (train.log under Hydra) is for whoever
reads the run afterwards or follows it with ``tail -f``. :class:`Progress` feeds both: the bar
on every update, the log at most every ``log_every_s`` seconds and once at the end, each line
``<what>: <done> / <total> <unit> (<share> %), <elapsed> elapsed, ETA <left>``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

log = logging.getLogger("enead.progress")


def duration_text(seconds: float) -> str:
    """``42 s``, ``3.5 min`` or ``2.1 h``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class Progress:
    """``with Progress(total, "decision training", "frames") as p: ... p.advance_to(done)``."""

    def __init__(
        self,
        total: int,
        what: str,
        unit: str,
        *,
        initial: int = 0,
        log_every_s: float = 30.0,
        logger: logging.Logger = log,
        bar: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if total < 0:
            raise ValueError(f"total = {total}: expected a non-negative count")
        self.total, self.what, self.unit = int(total), what, unit
        self.log_every_s, self.logger, self.clock = log_every_s, logger, clock
        self.done = self.initial = min(int(initial), self.total)  # a resumed run's head start
        self.start = clock()
        self._logged_at: float | None = None
        self._bar = None
        if bar:
            from tqdm.auto import tqdm

            self._bar = tqdm(
                total=self.total, initial=self.done, desc=what, unit=unit, dynamic_ncols=True
            )

    def eta_s(self) -> float | None:
        """Seconds left at this run's rate so far (None before its first unit is done)."""
        elapsed, gained = self.clock() - self.start, self.done - self.initial
        if gained <= 0 or elapsed <= 0:
            return None
        return (self.total - self.done) * elapsed / gained

    def line(self) -> str:
        share = 100.0 * self.done / self.total if self.total else 100.0
        eta = self.eta_s()
        return (
            f"{self.what}: {self.done:,} / {self.total:,} {self.unit} ({share:.0f} %), "
            f"{duration_text(self.clock() - self.start)} elapsed, ETA "
            + ("unknown" if eta is None else duration_text(eta))
        )

    def advance_to(self, done: int, **postfix: Any) -> None:
        """The work is ``done`` units far (never beyond the total)."""
        done = min(int(done), self.total)
        if self._bar is not None:
            self._bar.update(done - self.done)
            if postfix:
                self._bar.set_postfix(postfix, refresh=False)
        self.done = done
        now = self.clock()
        due = self._logged_at is None or now - self._logged_at >= self.log_every_s
        if due and done < self.total:
            self._logged_at = now
            self.logger.info(self.line() + _postfix_text(postfix))

    def advance(self, count: int = 1, **postfix: Any) -> None:
        self.advance_to(self.done + count, **postfix)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self.logger.info(self.line())

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def lightning_progress(
    what: str,
    unit: str,
    total: Callable[[Any, Any], int],
    done: Callable[[Any, Any], int],
    *,
    bar: bool,
    shown: Callable[[Any], dict[str, float]] = lambda trainer: {},
):
    """A Lightning callback feeding a :class:`Progress` from ``total(trainer, module)`` and,
    after each batch, ``done(trainer, module)``; ``bar=False`` keeps Lightning's own bar and
    only logs (the classifier: epochs are known), ``bar=True`` replaces it (decision
    training: Lightning cannot know a collector's length)."""
    import pytorch_lightning as pl

    class ProgressCallback(pl.Callback):
        progress: Progress | None = None

        def on_train_start(self, trainer, module) -> None:
            self.progress = Progress(
                total(trainer, module), what, unit, initial=done(trainer, module), bar=bar
            )

        def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
            self.progress.advance_to(done(trainer, module), **shown(trainer))

        def on_train_end(self, trainer, module) -> None:
            if self.progress is not None:
                self.progress.close()
                self.progress = None

        def on_exception(self, trainer, module, exception) -> None:
            self.on_train_end(trainer, module)  # the bar closes before the traceback

    return ProgressCallback()


def _postfix_text(postfix: dict[str, Any]) -> str:
    if not postfix:
        return ""
    return "; " + ", ".join(
        f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in postfix.items()
    )
