"""Markdown and CSV cells of the report: one formatting rule for every table."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any


def cell(value: Any, form: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if form == "d":
        return str(int(value))
    return format(value, form)


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    return [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *["| " + " | ".join(row) + " |" for row in rows],
        "",
    ]


def write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(header)
    writer.writerows(rows)
    path.write_text(buffer.getvalue())


def embed_table(lines: list[str], path: Path) -> bool:
    """Append a stage's markdown table (``make reproduce-full``), its title as a sub-heading;
    False when the stage did not run."""
    if not path.is_file():
        return False
    text = path.read_text().strip().splitlines()
    title = text[0].lstrip("# ").strip() if text and text[0].startswith("#") else path.stem
    body = text[1:] if text and text[0].startswith("#") else text
    while body and not body[0].strip():
        body = body[1:]
    lines += [f"### {title}", "", *body, ""]
    return True


def figure(lines: list[str], name: str, caption: str) -> None:
    lines += [f"![{caption}](figures/{name})", "", f"*{caption}*", ""]
