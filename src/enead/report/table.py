"""A Hydra callback that tabulates a multirun: one row per job, from its metrics.json.

Configured under ``hydra.callbacks`` (see conf/hydra/callbacks/), it writes
``<sweep dir>/<name>.md`` and ``<name>.csv`` when the multirun ends. A job that failed or left
no metrics.json gets a row that says so. ``reference`` adds published figures beside the
measured ones, matched by the row's ``key`` column.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from enead.utils.run import atomic_target

log = logging.getLogger(__name__)


def value_at(metrics: dict[str, Any], key: str) -> Any:
    """The value at the dotted ``key`` of a metrics dict, None where it is missing."""
    node: Any = metrics
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _format(value: Any, column: dict[str, Any]) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    return format(value * column.get("scale", 1.0), column.get("format", ".4g"))


def _atomic_write(path: Path, text: str) -> None:
    with atomic_target(path) as tmp:
        tmp.write_text(text)


def tabulate(
    sweep_dir: Path,
    columns: list[dict[str, Any]],
    key: str | None = None,
    reference: dict[str, dict[str, Any]] | None = None,
    reference_columns: list[dict[str, Any]] | None = None,
) -> tuple[list[str], list[list[str]]]:
    """Header and rows: one per job folder (numbered, in order), then the reference columns."""
    header = [c["header"] for c in columns] + [c["header"] for c in reference_columns or []]
    rows = []
    jobs = sorted(
        (p for p in sweep_dir.iterdir() if p.is_dir() and p.name.isdigit()),
        key=lambda p: int(p.name),
    )
    for job in jobs:
        path = job / "metrics.json"
        if not path.is_file():
            rows.append([f"job {job.name}: failed (no metrics.json)"] + [""] * (len(header) - 1))
            continue
        metrics = json.loads(path.read_text())
        row = [_format(value_at(metrics, c["key"]), c) for c in columns]
        published = (reference or {}).get(str(value_at(metrics, key)) if key else "", {})
        row += [_format(published.get(c["key"]), c) for c in reference_columns or []]
        rows.append(row)
    return header, rows


class MetricsTable(Callback):
    def __init__(
        self,
        name: str,
        columns: list[dict[str, Any]],
        title: str = "",
        note: str = "",
        key: str | None = None,
        reference: dict[str, dict[str, Any]] | None = None,
        reference_columns: list[dict[str, Any]] | None = None,
    ) -> None:
        def plain(x):  # Hydra hands over DictConfig / ListConfig nodes
            return OmegaConf.to_container(x, resolve=True) if OmegaConf.is_config(x) else x

        self.name, self.title, self.note, self.key = name, title, note, key
        self.columns = plain(columns)
        self.reference = plain(reference) if reference is not None else None
        self.reference_columns = plain(reference_columns) if reference_columns is not None else None
        for column in self.columns + (self.reference_columns or []):
            if "header" not in column or "key" not in column:
                raise ValueError(f"table {name!r}: a column needs 'header' and 'key', got {column}")

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        if not sweep_dir.is_dir():
            return
        header, rows = tabulate(
            sweep_dir, self.columns, self.key, self.reference, self.reference_columns
        )
        self.write(sweep_dir, header, rows)

    def write(self, sweep_dir: Path, header: list[str], rows: list[list[str]]) -> None:
        """``<name>.md`` (title, table, note) and ``<name>.csv`` in the sweep dir."""
        lines = [f"# {self.title or self.name}", ""] if self.title or self.name else []
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in rows]
        if self.note:
            lines += ["", self.note]
        _atomic_write(sweep_dir / f"{self.name}.md", "\n".join(lines) + "\n")
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(header)
        writer.writerows(rows)
        _atomic_write(sweep_dir / f"{self.name}.csv", buffer.getvalue())
        log.info("table: %s (.md, .csv)", sweep_dir / self.name)


class GroupedMetricsTable(MetricsTable):
    """One row per value of ``group`` (for example the agent): each numeric column as the
    mean ± standard deviation over that group's jobs (for example training seeds), with the
    number of jobs; ``reference`` figures are matched by the group's value."""

    def __init__(self, group: str, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.group = group

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        if not sweep_dir.is_dir():
            return
        header, rows = grouped(
            sweep_dir, self.group, self.columns, self.reference, self.reference_columns
        )
        self.write(sweep_dir, header, rows)


def grouped(
    sweep_dir: Path,
    group: str,
    columns: list[dict[str, Any]],
    reference: dict[str, dict[str, Any]] | None = None,
    reference_columns: list[dict[str, Any]] | None = None,
) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the grouped table (see :class:`GroupedMetricsTable`)."""
    import statistics

    jobs = sorted(
        (p for p in sweep_dir.iterdir() if p.is_dir() and p.name.isdigit()),
        key=lambda p: int(p.name),
    )
    groups: dict[str, list[dict[str, Any]]] = {}
    failed = []
    for job in jobs:
        path = job / "metrics.json"
        if not path.is_file():
            failed.append(job.name)
            continue
        metrics = json.loads(path.read_text())
        groups.setdefault(str(value_at(metrics, group)), []).append(metrics)
    header = [group, "runs"] + [c["header"] for c in columns]
    header += [c["header"] for c in reference_columns or []]
    rows = []
    for name, members in groups.items():
        row = [name, str(len(members))]
        for column in columns:
            values = [value_at(m, column["key"]) for m in members]
            numbers = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
            if not numbers:
                row.append("-")
                continue
            mean = statistics.fmean(numbers)
            cell = _format(mean, column)
            if len(numbers) > 1:
                cell += " ± " + _format(statistics.stdev(numbers), column)
            row.append(cell)
        published = (reference or {}).get(name, {})
        row += [_format(published.get(c["key"]), c) for c in reference_columns or []]
        rows.append(row)
    if failed:
        rows.append(
            [f"jobs {', '.join(failed)}: failed (no metrics.json)"] + [""] * (len(header) - 1)
        )
    return header, rows
