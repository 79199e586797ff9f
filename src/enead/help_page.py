"""``python -m enead.train [+experiment=NAME] --help``: a short page built from the schemas.

Hydra's default help prints the whole composed config (about 1,250 lines) and none of the
schemas' help texts. This page lists the experiments (no experiment selected) or, for one
experiment, its config groups and every key of its settings with the current value, the unit,
the allowed range or choices and the help text, all read from the ``spec()`` metadata of the
experiment's ``Settings`` dataclass. ``train.py`` installs it as ``hydra.help.template``.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import importlib
import importlib.util
import re
import textwrap
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from enead.config import config_dir
from enead.config.validate import _dataclass_type, _describe_type, _limits_text

USAGE = """\
EneAD: energy-efficient autonomous driving (adaptive perception, robust decision).

Usage: python -m enead.train +experiment=NAME [+smoke=ci] [group=option ...] [key=value ...]
       python -m enead.train -m +experiment=NAME key=a,b        (a multirun sweep)
       python -m enead.train +experiment=NAME --help            (this page for NAME)
"""

FOOTER = """\
The whole composed config: add --cfg job (--cfg job --resolve for resolved values).
Hydra's own options: --hydra-help. Outputs: docs/metrics.md; exit codes: docs/cli.md."""

# config groups Hydra owns or that a user never picks
HIDDEN_GROUPS = ("hydra", "experiment")


def config_groups() -> dict[str, list[str]]:
    """``group -> options`` of the shipped conf/ folder (Hydra's own groups left out)."""
    root = config_dir()
    groups: dict[str, list[str]] = {}
    for path in sorted(root.rglob("*.yaml")):
        group = path.parent.relative_to(root).as_posix()
        if group != "." and group.split("/")[0] not in HIDDEN_GROUPS:
            groups.setdefault(group, []).append(path.stem)
    return groups


def _first_paragraph(text: str | None) -> str:
    """A docstring's first paragraph on one line, without its "Experiment ``x``:" and markup."""
    first = (text or "").strip().split("\n\n")[0].replace("\n", " ")
    return re.sub(r"^Experiment ``\w+``: ", "", first).replace("``", "")


def _docstring(task: str) -> str | None:
    """A module's docstring read from its source, not imported (the index page stays fast:
    importing every experiment loads torch, Lightning and torchrl, about 15 s here)."""
    spec = importlib.util.find_spec(task)
    if spec is None or spec.origin is None:
        return None
    return ast.get_docstring(ast.parse(Path(spec.origin).read_text()))


def _experiments() -> list[tuple[str, str]]:
    """(name, what it does) of each conf/experiment/NAME.yaml, from its module's docstring."""
    rows = []
    for path in sorted((config_dir() / "experiment").glob("*.yaml")):
        task = OmegaConf.load(path).get("task")
        rows.append((path.stem, _first_paragraph(_docstring(task)) if task else ""))
    return rows


_UNSET = object()


def _default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None if f.default is dataclasses.MISSING else f.default


def _value_text(node: Any, key: str, f: dataclasses.Field) -> str:
    """The composed config's value at ``key``, else the schema's default."""
    try:
        value = OmegaConf.select(node, key, default=_UNSET, throw_on_missing=False)
    except Exception:  # an interpolation that resolves only at run time (${hydra:...})
        value = "(set at run time)"
    if value is _UNSET:
        value = _default(f)
    if isinstance(value, DictConfig | dict) or OmegaConf.is_list(value):
        value = (
            OmegaConf.to_container(value, resolve=False) if OmegaConf.is_config(value) else value
        )
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 48 else text[:45] + "..."


def _field_line(key: str, f: dataclasses.Field, annotation: Any, value: str) -> str:
    meta = f.metadata
    unit = meta.get("unit", "")
    limits = (
        "one of " + ", ".join(str(c) for c in meta["choices"])
        if "choices" in meta
        else _limits_text(meta)
    )
    facts = ", ".join(part for part in (_describe_type(annotation), unit, limits) if part)
    return f"  {key} = {value}  [{facts}]" + _help_text(meta.get("help", ""))


def _help_text(text: str) -> str:
    wrapped = textwrap.wrap(text, width=96, initial_indent=" " * 6, subsequent_indent=" " * 6)
    return "".join("\n" + line for line in wrapped)


def settings_lines(schema: type, node: Any, prefix: str) -> Iterator[str]:
    """One entry per leaf field of ``schema`` (nested dataclasses walked), valued from ``node``."""
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        key = f"{prefix}.{f.name}"
        nested = _dataclass_type(hints[f.name])
        if nested is not None and not f.metadata.get("help"):
            yield from settings_lines(nested, node, key)
        elif nested is not None:
            yield f"  {key}.*  [{nested.__name__}]" + _help_text(f.metadata["help"])
            yield from settings_lines(nested, node, key)
        else:
            yield _field_line(key, f, hints[f.name], _value_text(node, key, f))


def _as_run(root: DictConfig, experiment) -> DictConfig:
    """``root`` with the CI sizes merged as a run merges them (+smoke=ci), else ``root``."""
    if not root.get("smoke"):
        return root
    from enead.train import apply_ci_sizes, ci_sizes_key

    run = copy.deepcopy(root)
    overrides = list(OmegaConf.select(root, "hydra.overrides.task") or ())
    apply_ci_sizes(run, experiment.CONFIG_KEY, overrides, ci_sizes_key(experiment))
    return run


def help_page(root: DictConfig) -> str:
    """The page for the composed ``root`` config (its ``task`` selects the experiment)."""
    lines = [USAGE]
    task = root.get("task")
    if not task:
        lines.append("Experiments (+experiment=NAME):")
        lines += [f"  {name:<14} {doc}" for name, doc in _experiments()]
        lines += ["", "Config groups (group=option):"]
        lines += [f"  {g}: {', '.join(o)}" for g, o in config_groups().items()]
    else:
        module = importlib.import_module(str(task))
        key = module.CONFIG_KEY
        lines += [
            f"Experiment {root.get('task_name')} ({task}):",
            f"  {_first_paragraph(module.__doc__)}",
        ]
        lines += ["", "Config groups (group=option):"]
        lines += [f"  {g}: {', '.join(o)}" for g, o in config_groups().items()]
        lines += ["", f"Settings ({key}.KEY=VALUE; current value  [type, unit, allowed]):"]
        lines += list(settings_lines(module.Settings, _as_run(root, module), key))
    lines += ["", FOOTER]
    # Hydra fills the page in with string.Template: a literal $ must be doubled
    return "\n".join(lines).replace("$", "$$")
