"""Structured-config schemas: the typed contract of EneAD's shared config groups.

Each dataclass documents its fields; ``metadata`` carries the allowed range (``min``/``max``,
inclusive unless ``exclusive_min``/``exclusive_max``) or the allowed ``choices`` and the unit,
which :func:`enead.config.validate.validate_config` checks at start-up. The schemas are also
stored in Hydra's ConfigStore (group ``schema/<name>``) so that other apps can build on them.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any


def spec(default: Any = None, *, help: str, unit: str = "", **limits: Any) -> Any:
    """A dataclass field with its documentation and allowed range kept beside it."""
    meta = {"help": help, "unit": unit, **limits}
    if isinstance(default, dict | list) or dataclasses.is_dataclass(default):
        return field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class VehicleEnergyParams:
    """Parameters of SUMO's electric-vehicle energy model (docs: Models/Electric).

    Defaults are SUMO 1.28's (a Kia Soul EV 2020); the names follow SUMO's vType parameters.
    """

    mass_kg: float = spec(
        1830.0, help="vehicle mass (SUMO vType 'mass')", unit="kg", exclusive_min=0.0, max=60000.0
    )
    front_surface_area_m2: float = spec(
        2.6, help="frontSurfaceArea", unit="m^2", exclusive_min=0.0, max=20.0
    )
    air_drag_coefficient: float = spec(0.35, help="airDragCoefficient c_w", min=0.0, max=2.0)
    rotating_mass_kg: float = spec(
        40.0,
        help="rotatingMass (equivalent mass of rotating parts)",
        unit="kg",
        min=0.0,
        max=5000.0,
    )
    radial_drag_coefficient: float = spec(
        0.1, help="radialDragCoefficient c_rad", min=0.0, max=10.0
    )
    roll_drag_coefficient: float = spec(0.01, help="rollDragCoefficient c_roll", min=0.0, max=1.0)
    constant_power_intake_w: float = spec(
        100.0, help="constantPowerIntake (auxiliaries)", unit="W", min=0.0, max=100000.0
    )
    propulsion_efficiency: float = spec(
        0.98, help="propulsionEfficiency eta_prop", exclusive_min=0.0, max=1.0
    )
    recuperation_efficiency: float = spec(
        0.96, help="recuperationEfficiency eta_recup", min=0.0, max=1.0
    )
    battery_capacity_wh: float = spec(
        35000.0, help="device.battery.capacity", unit="Wh", exclusive_min=0.0
    )
    source: str = spec(
        "SUMO 1.28 defaults (Kia Soul EV 2020), docs Models/Electric",
        help="where the numbers come from",
    )


@dataclass
class DeviceProfile:
    """A compute device for perception energy: joules = FP32-equivalent FLOPs / eta."""

    name: str = spec("rtx3090", help="short identifier")
    eta_gflops_per_joule: float = spec(
        101.71, help="energy efficiency eta", unit="GFLOPs/J", exclusive_min=0.0, max=100000.0
    )
    precision_weights: dict[str, float] = spec(
        {"fp32": 1.0, "fp16": 0.5},
        help="FP32-equivalent operations per operation at each numeric precision "
        "(the paper counts one FP16 operation as 0.5 FP32)",
    )
    source: str = spec("", help="where eta comes from")
    derivation: str = spec("", help="how eta was derived from the source figures")


@dataclass
class KnobSpace:
    """A discrete perception-configuration space: knob name -> candidate values (ordered)."""

    name: str = spec("paper", help="short identifier")
    knobs: dict[str, list[Any]] = spec({}, help="knob name -> list of candidate values")
    description: str = spec("", help="what the space is and where it comes from")

    def __post_init__(self) -> None:
        for knob, values in self.knobs.items():
            if len(values) == 0:
                raise ValueError(f"knobs.{knob} has no candidate values")
            if len({repr(v) for v in values}) != len(values):
                raise ValueError(f"knobs.{knob} lists a value twice: {list(values)}")

    @property
    def size(self) -> int:
        """Number of configurations (the product of the knobs' value counts)."""
        return math.prod(len(values) for values in self.knobs.values())


@dataclass
class AccuracyRequirements:
    """Accuracy requirements A_i: thresholds on a perception metric (the paper: vehicle NDS)."""

    metric: str = spec(
        "vehicle_nds", help="metric the thresholds apply to", choices=["vehicle_nds", "map"]
    )
    thresholds: dict[str, float] = spec(
        {}, help="requirement name -> minimum metric value", min=0.0, max=1.0
    )
    default: str = spec("A6", help="the requirement used unless an experiment says otherwise")

    def __post_init__(self) -> None:
        if self.thresholds and self.default not in self.thresholds:
            raise ValueError(
                f"default {self.default!r} is not one of the thresholds {list(self.thresholds)}"
            )


# config path in the composed config -> schema (a class, or "module:Class" for schemas that
# live with the stage that owns them). Validated at the start of every run.
SHARED_SCHEMAS: dict[str, type | str] = {
    "energy": VehicleEnergyParams,
    "device": DeviceProfile,
    "knobs": KnobSpace,
    "accuracy": AccuracyRequirements,
    "world": "enead.world.config:WorldConfig",
    "perception": "enead.perception.zoo:PerceptionConfig",
    "levels": "enead.perception.levels:LevelSettings",
}


def shared_schema(name: str) -> type:
    """The schema class of the shared config group ``name``."""
    schema = SHARED_SCHEMAS[name]
    if isinstance(schema, str):
        import importlib

        module, _, attribute = schema.partition(":")
        schema = getattr(importlib.import_module(module), attribute)
    return schema


def register_schemas() -> None:
    """Store the schemas in Hydra's ConfigStore (idempotent)."""
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for group in SHARED_SCHEMAS:
        store.store(group="schema", name=group, node=shared_schema(group), provider="enead")
