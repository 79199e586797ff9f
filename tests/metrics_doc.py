"""The keys docs/metrics.md documents, and which keys of a metrics.json it does not.

A row's first cell holds one or more backticked keys: ``a.b`` / ``.c`` (c beside b: a.c),
``x.*`` (everything under x), ``...y`` (y under each ``*`` prefix of the last such row), and
``<name>`` for a name from the config (any one segment).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

DOC = Path(__file__).resolve().parents[1] / "docs" / "metrics.md"


def _sections() -> dict[str, str]:
    parts = re.split(r"^## ", DOC.read_text(), flags=re.M)[1:]
    return {part.splitlines()[0].strip(): part for part in parts}


def documented_patterns(section: str) -> list[list[str]]:
    """Segment lists of every key documented under ``section`` (and "Every experiment", except
    for summary.json, which a reproduction writes, not an experiment)."""
    patterns: list[list[str]] = []
    titles = (section,) if section == "summary.json" else ("Every experiment", section)
    for title in titles:
        starred: list[str] = []
        for row in re.findall(r"^\| (`[^|]+)\|", _sections().get(title, ""), flags=re.M):
            previous = ""
            tokens = re.findall(r"`([^`]+)`", row)
            if any(t.endswith(".*") for t in tokens):
                starred = [t[:-1] for t in tokens if t.endswith(".*")]
            for token in tokens:
                if token.startswith("...") and not starred:
                    raise ValueError(f"docs/metrics.md ({title}): {token} follows no `x.*` row")
                if token.startswith("..."):
                    keys = [prefix + token[3:] for prefix in starred]
                elif token.startswith(".") and previous:
                    keys = [previous.rsplit(".", 1)[0] + token]
                else:
                    keys = [token]
                previous = keys[0]
                patterns += [key.removesuffix(".*").split(".") for key in keys]
    return patterns


def _matches(pattern: list[str], path: list[str]) -> bool:
    return len(pattern) <= len(path) and all(
        p == s or (p.startswith("<") and p.endswith(">"))
        for p, s in zip(pattern, path[: len(pattern)], strict=False)
    )


def leaf_paths(metrics: Any, prefix: tuple[str, ...] = ()) -> list[list[str]]:
    """Dotted paths of every leaf (a list or a scalar) of a metrics dict."""
    if not isinstance(metrics, dict) or not metrics:
        return [list(prefix)]
    return [p for k, v in metrics.items() for p in leaf_paths(v, (*prefix, str(k)))]


def undocumented(metrics: dict[str, Any], section: str) -> list[str]:
    """Keys written into ``metrics`` that docs/metrics.md's ``section`` does not document."""
    patterns = documented_patterns(section)
    return sorted(
        ".".join(path)
        for path in leaf_paths(metrics)
        if not any(_matches(pattern, path) for pattern in patterns)
    )


def unwritten(metrics: dict[str, Any], section: str) -> list[str]:
    """Keys docs/metrics.md's ``section`` documents that ``metrics`` does not hold."""
    paths = leaf_paths(metrics)
    return sorted(
        ".".join(pattern)
        for pattern in documented_patterns(section)
        if not any(_matches(pattern, path[: len(pattern)]) for path in paths)
    )
