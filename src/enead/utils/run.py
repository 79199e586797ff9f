"""What every experiment gets: its typed settings, seeded generators, and a guarded run."""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import tempfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger("enead")


def stream_seed(seed: int, *stream: str | int) -> np.random.SeedSequence:
    """A SeedSequence for a named random stream under the run's one ``seed``.

    Streams are independent of each other and of the order in which they are created, so
    adding a new random component never shifts the numbers an existing one draws.
    """
    keys = [zlib.crc32(str(part).encode()) for part in stream]
    return np.random.SeedSequence(entropy=seed, spawn_key=tuple(keys))


@dataclass
class RunContext:
    """Handed to an experiment's ``run(context, settings)``."""

    cfg: DictConfig
    output_dir: Path
    seed: int
    smoke: bool
    shared: dict[str, Any] = field(default_factory=dict)  # typed shared groups: energy, device...
    _closers: list[Callable[[], None]] = field(default_factory=list)

    def rng(self, *stream: str | int) -> np.random.Generator:
        """A numpy Generator for the named stream (pass it explicitly; no global state)."""
        return np.random.default_rng(stream_seed(self.seed, *stream))

    def on_close(self, close: Callable[[], None]) -> None:
        """Register a logger or resource to close when the run ends, however it ends."""
        self._closers.append(close)

    def close(self) -> None:
        while self._closers:
            close = self._closers.pop()
            try:
                close()
            except Exception:  # closing must not hide the run's own error
                log.exception("closing %r failed", close)


def run_loggers(context: RunContext) -> list:
    """Lightning's CSV and TensorBoard loggers in the run directory (logs/, tensorboard/),
    finalised when the run closes."""
    from pytorch_lightning.loggers import CSVLogger, TensorBoardLogger

    loggers = [
        CSVLogger(context.output_dir, name="logs"),
        TensorBoardLogger(context.output_dir, name="tensorboard"),
    ]
    for logger in loggers:
        context.on_close(lambda logger=logger: logger.finalize("finished"))
    return loggers


def standard_start_method() -> None:
    """Give a job's own child processes a standard start method inside a joblib worker.

    joblib's loky workers set multiprocessing's default start method to "loky": a plain
    ``Process`` (torchrl's collector process) then pickles with cloudpickle, which cannot pass
    torch's shared memory, and a spawn pool's children fail at start-up because they inherit
    a start method they do not know. Outside loky workers nothing changes.
    """
    import multiprocessing

    if multiprocessing.get_start_method(allow_none=True) == "loky":
        multiprocessing.set_start_method("spawn", force=True)


@contextlib.contextmanager
def guarded(context: RunContext) -> Iterator[None]:
    """Log a crash with the run's config, re-raise it, and always close the run's loggers.

    Re-raising lets Hydra record the job as failed; in a multirun the other jobs go on.
    """
    try:
        yield
    except Exception:
        log.exception(
            "run failed in %s; its config:\n%s", context.output_dir, OmegaConf.to_yaml(context.cfg)
        )
        raise
    finally:
        context.close()


def _json_ready(value: Any) -> Any:
    """NaN and infinities become null: metrics.json stays strict JSON."""
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@contextlib.contextmanager
def atomic_target(path: Path, suffix: str | None = None) -> Iterator[Path]:
    """A temporary file beside ``path`` to write; on success it replaces ``path``, so ``path``
    is either absent, the old file or complete, never partial; on failure it is removed.

    The file gets the mode ``open()`` would give it under the umask (tempfile makes 0600).
    ``suffix`` (default: ``path``'s own) keeps writers that go by the extension happy.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix if suffix is None else suffix
    )
    os.close(handle)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as JSON so that ``path`` is either absent or complete, never partial."""
    with atomic_target(path) as tmp, tmp.open("w") as handle:
        json.dump(_json_ready(data), handle, indent=2, sort_keys=False, allow_nan=False)
        handle.write("\n")
        handle.flush()
        os.fsync(handle.fileno())


def lookup_metric(metrics: dict[str, Any], dotted: str) -> float | None:
    """The value at ``dotted`` (for example ``loads.bevfusion_20hz.dr_km_per_kwh``); a null
    there is returned as None (a figure the run did not measure, such as the standard error
    of a single draw), for the sweeper to judge."""
    node: Any = metrics
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            available = sorted(node) if isinstance(node, dict) else []
            raise KeyError(
                f"sweep metric {dotted!r} is not in metrics.json (at {part!r}; available "
                f"there: {available})"
            )
        node = node[part]
    if node is None:
        return None
    if isinstance(node, bool) or not isinstance(node, int | float):
        raise TypeError(f"sweep metric {dotted!r} is {node!r}, not a number")
    return float(node)
