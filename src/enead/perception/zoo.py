"""The perception-model zoo (config group ``perception``): published facts and emulators.

Each model has a file of published figures with their sources (conf/perception/models/) and
a file of emulator parameters fitted to them (conf/perception/emulator/, written by
``python -m enead.perception.fit``). Costs in FLOPs per run; the gated EcoFusion-style model
picks one of its branches per condition.
"""

from __future__ import annotations

from dataclasses import dataclass

from enead.config.schemas import spec
from enead.perception.emulator import EmulatorParams
from enead.world.config import CONDITIONS

MODALITIES = ("camera", "lidar", "fusion")


@dataclass
class Cost:
    gflops_per_run: float = spec(0.0, help="FLOPs of one run", unit="GFLOPs", exclusive_min=0.0)
    precision: str = spec("fp32", help="numeric precision", choices=["fp32", "fp16"])
    source: str = spec("", help="the published figure this comes from")
    derivation: str = spec("", help="how the number follows from the source (if derived)")


@dataclass
class Published:
    """Published accuracy (vehicle NDS is calibrated to the overall figure, docs/perception)."""

    nds: float = spec(0.5, help="NDS", min=0.0, max=1.0)
    map: float = spec(0.4, help="mAP", min=0.0, max=1.0)
    mate: float | None = spec(None, help="mean translation error (m)", min=0.0)
    mase: float | None = spec(None, help="mean scale error", min=0.0, max=1.0)
    maoe: float | None = spec(None, help="mean orientation error (rad)", min=0.0)
    mave: float | None = spec(None, help="mean velocity error (m/s)", min=0.0)
    maae: float | None = spec(None, help="mean attribute error", min=0.0, max=1.0)
    split: str = spec(
        "val",
        help="nuScenes split of the figures: every emulator is calibrated on validation "
        "figures; where only a test figure is published, derive its validation equivalent "
        "and say how in `derivation`",
        choices=["val"],
    )
    source: str = spec("", help="where the figures are published")
    derivation: str = spec("", help="how missing figures were derived, if any")


@dataclass
class Robustness:
    """NDS under a condition relative to clean, at severity 1, 2, 3 (the calibration targets)."""

    ratios: dict[str, list[float]] = spec({}, help="condition -> 3 NDS ratios", min=0.0, max=1.5)
    source: str = spec("", help="the benchmark and rows the ratios come from")

    def __post_init__(self) -> None:
        for condition, ratios in self.ratios.items():
            if condition not in CONDITIONS or condition == "clear":
                raise ValueError(
                    f"robustness.ratios: {condition!r} is not a condition with "
                    f"a severity; allowed: {list(CONDITIONS[1:])}"
                )
            if len(ratios) != 3:
                raise ValueError(f"robustness.ratios.{condition}: expected 3 values")


@dataclass
class PerceptionModel:
    name: str = spec("", help="identifier, as used in knob spaces")
    label: str = spec("", help="what the model is")
    modality: str = spec("fusion", help="sensors it uses", choices=list(MODALITIES))
    cost: Cost = spec(Cost(gflops_per_run=1.0), help="computation per run")
    published: Published = spec(Published(), help="published accuracy (calibration targets)")
    robustness: Robustness = spec(Robustness(), help="published degradations")
    emulator: EmulatorParams = spec(EmulatorParams(), help="fitted emulator parameters")
    branches: dict[str, str] = spec({}, help="gated models: condition -> branch model name")


@dataclass
class PerceptionConfig:
    models: dict[str, PerceptionModel] = spec({}, help="the zoo, by name")
    val_mix: dict[str, float] = spec(
        {"clear": 0.75, "rain": 0.17, "night": 0.08},
        help="condition mix that stands in for nuScenes val",
        min=0.0,
        max=1.0,
    )
    val_mix_severity: int = spec(
        2, help="severity of the non-clear conditions of that mix", min=1, max=3
    )

    def __post_init__(self) -> None:
        for name, model in self.models.items():
            if model.name != name:
                raise ValueError(f"models.{name}.name is {model.name!r}; it must be {name!r}")
            for condition, branch in model.branches.items():
                if condition not in CONDITIONS:
                    raise ValueError(f"models.{name}.branches: unknown condition {condition!r}")
                if branch not in self.models or self.models[branch].branches:
                    raise ValueError(
                        f"models.{name}.branches.{condition} = {branch!r} is not "
                        "a plain model of the zoo"
                    )
            if model.branches and set(model.branches) != set(CONDITIONS):
                raise ValueError(
                    f"models.{name}.branches must name a branch for every "
                    f"condition: {list(CONDITIONS)}"
                )
        unknown = sorted(set(self.val_mix) - set(CONDITIONS))
        if unknown:
            raise ValueError(f"val_mix: unknown condition {unknown[0]!r}")
        if abs(sum(self.val_mix.values()) - 1.0) > 1e-6:
            raise ValueError("val_mix must sum to 1")

    def model(self, name: str) -> PerceptionModel:
        if name not in self.models:
            raise ValueError(
                f"unknown perception model {name!r}; the zoo has {sorted(self.models)}"
            )
        return self.models[name]
