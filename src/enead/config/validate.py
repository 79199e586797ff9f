"""Start-up validation of composed configs against their dataclass schemas.

Hydra already rejects an override of a key that does not exist (``energy.mas=1``); everything
else - a typo in a YAML file, an appended key (``+energy.mas=1``), a wrong type or a value out of
range - is caught here, before any work starts, with a message that names the full key and what
is allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

T = TypeVar("T")


class ConfigError(ValueError):
    """A config value is missing, unknown, of the wrong type or out of range."""


def _hints(schema: type) -> dict[str, Any]:
    return typing.get_type_hints(schema)


def _dataclass_type(annotation: Any) -> type | None:
    """The dataclass ``X`` of an annotation ``X``, ``X | None`` or ``Optional[X]``, if any."""
    if dataclasses.is_dataclass(annotation):
        return annotation  # type: ignore[return-value]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            if dataclasses.is_dataclass(arg):
                return arg  # type: ignore[return-value]
    return None


def _describe_type(annotation: Any) -> str:
    name = getattr(annotation, "__name__", None)
    return (
        name if name and not typing.get_args(annotation) else str(annotation).replace("typing.", "")
    )


def _check_keys(node: Any, schema: type, path: str) -> None:
    """Unknown keys, recursively through nested dataclass fields."""
    if node is None:
        return
    if not isinstance(node, DictConfig | Mapping):
        raise ConfigError(
            f"{path}: expected a mapping with the fields of {schema.__name__}, got {node!r}"
        )
    hints = _hints(schema)
    allowed = [f.name for f in dataclasses.fields(schema)]
    for key in node:
        if key not in allowed:
            raise ConfigError(
                f"{path}.{key}: unknown key. Allowed keys of {path} ({schema.__name__}): "
                + ", ".join(allowed)
            )
        nested = _dataclass_type(hints[key])
        if nested is not None:
            _check_keys(node[key], nested, f"{path}.{key}")
        else:
            # dict[str, Dataclass] and list[Dataclass] fields
            args = typing.get_args(hints[key])
            element = _dataclass_type(args[-1]) if args else None
            if element is None:
                continue
            value = node[key]
            if isinstance(value, DictConfig | Mapping):
                for name in value:
                    _check_keys(value[name], element, f"{path}.{key}.{name}")
            elif isinstance(value, ListConfig | list):
                for index, item in enumerate(value):
                    _check_keys(item, element, f"{path}.{key}[{index}]")


def _limits_text(meta: Mapping[str, Any]) -> str:
    parts = []
    if "min" in meta:
        parts.append(f">= {meta['min']}")
    if "exclusive_min" in meta:
        parts.append(f"> {meta['exclusive_min']}")
    if "max" in meta:
        parts.append(f"<= {meta['max']}")
    if "exclusive_max" in meta:
        parts.append(f"< {meta['exclusive_max']}")
    return " and ".join(parts)


def _scalars(value: Any) -> list[tuple[str, Any]]:
    """(suffix, scalar) pairs of a scalar, a list or a dict of scalars."""
    if isinstance(value, Mapping):
        return [(f".{k}", v) for k, v in value.items()]
    if isinstance(value, list | tuple):
        return [(f"[{i}]", v) for i, v in enumerate(value)]
    return [("", value)]


def _check_limits(obj: Any, path: str) -> None:
    """Ranges and choices from field metadata, recursively through nested dataclasses."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{path}.{f.name}"
        if dataclasses.is_dataclass(value):
            _check_limits(value, key)
            continue
        for suffix, item in _scalars(value):
            if dataclasses.is_dataclass(item):
                _check_limits(item, key + suffix)
                continue
            meta = f.metadata
            unit = f" {meta['unit']}" if meta.get("unit") else ""
            if "choices" in meta and item not in meta["choices"]:
                choices = list(meta["choices"])
                raise ConfigError(f"{key}{suffix} = {item!r} is not allowed; choose from {choices}")
            if not isinstance(item, int | float) or isinstance(item, bool):
                continue
            bad = (
                not math.isfinite(item)
                or ("min" in meta and item < meta["min"])
                or ("exclusive_min" in meta and item <= meta["exclusive_min"])
                or ("max" in meta and item > meta["max"])
                or ("exclusive_max" in meta and item >= meta["exclusive_max"])
            )
            if bad:
                limits = _limits_text(meta) or "a finite number"
                raise ConfigError(
                    f"{key}{suffix} = {item}{unit} is out of range: allowed {limits}{unit}"
                    + (f" ({meta['help']})" if meta.get("help") else "")
                )


# Validated nodes by content, per process: a launcher's worker validates the same shared
# groups (world, perception zoo, device) in every job, and OmegaConf's merge is the slow part
# (docs/performance.md, "Knob tuning"). Each caller gets its own copy.
_VALIDATED: dict[tuple[type, str, str], Any] = {}
_VALIDATED_MAX = 64


def _content_key(node: Any) -> str | None:
    """The node's content as canonical JSON, or None when it cannot be written so."""
    try:
        plain = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
        return json.dumps(plain, sort_keys=True, allow_nan=True)
    except (OmegaConfBaseException, TypeError, ValueError):  # validation reports it
        return None


def validate_node(node: Any, schema: type[T], path: str) -> T:
    """Check ``node`` against ``schema`` and return the typed dataclass instance (a node
    with the same content, schema and path validated before in this process: a copy of
    that result)."""
    content = _content_key(node)
    key = (schema, path, content) if content is not None else None
    if key is not None and key in _VALIDATED:
        return copy.deepcopy(_VALIDATED[key])
    obj = _validate(node, schema, path)
    if key is not None:
        if len(_VALIDATED) >= _VALIDATED_MAX:
            _VALIDATED.pop(next(iter(_VALIDATED)))
        _VALIDATED[key] = copy.deepcopy(obj)
    return obj


def _validate(node: Any, schema: type[T], path: str) -> T:
    _check_keys(node, schema, path)
    try:
        merged = OmegaConf.merge(OmegaConf.structured(schema), node)
        obj = OmegaConf.to_object(merged)
    except OmegaConfBaseException as error:
        full_key = getattr(error, "full_key", None) or ""
        key = f"{path}.{full_key}" if full_key else path
        field_type = _field_type(schema, full_key)
        expected = f"; expected {field_type}" if field_type else ""
        message = str(error).splitlines()[0]
        raise ConfigError(f"{key}: {message}{expected}") from None
    except (ValueError, TypeError) as error:  # cross-field checks in __post_init__
        raise ConfigError(f"{path}: {error}") from None
    _check_limits(obj, path)
    return obj  # type: ignore[return-value]


def _field_type(schema: type, dotted: str) -> str:
    """Human-readable type of ``schema``'s field at ``dotted`` (best effort)."""
    current: Any = schema
    annotation: Any = None
    for part in [p for p in dotted.replace("]", "").replace("[", ".").split(".") if p]:
        if not dataclasses.is_dataclass(current):
            return _describe_type(annotation) if annotation is not None else ""
        hints = _hints(current)
        if part not in hints:
            return ""
        annotation = hints[part]
        current = _dataclass_type(annotation) or annotation
    return _describe_type(annotation) if annotation is not None else ""
