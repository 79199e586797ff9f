"""The random-forest surrogate (SMAC's settings) over an enumerated discrete space.

SMAC 2.x's HPO facade: 10 trees, bootstrap, all features per split (ratio 1.0),
min_samples_split 2, min_samples_leaf 1, max_depth 2**20; the predictive variance is the
variance of the trees' predictions (no law of total variance), clamped at 1e-10.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np
from numpy.typing import NDArray

VARIANCE_FLOOR = 1e-10


@dataclass(frozen=True)
class DiscreteSpace:
    """Named knobs with ordered candidate values; every configuration enumerated."""

    names: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]

    @classmethod
    def of(cls, knobs: dict[str, list[Any]]) -> DiscreteSpace:
        if not knobs:
            raise ValueError("the search space is empty: give at least one knob")
        for name, options in knobs.items():
            if len(options) == 0:
                raise ValueError(f"knob {name!r} has no candidate values")
        return cls(tuple(knobs), tuple(tuple(v) for v in knobs.values()))

    def configurations(self) -> list[dict[str, Any]]:
        return [dict(zip(self.names, combo, strict=True)) for combo in product(*self.values)]

    def index(self, configuration: dict[str, Any]) -> int:
        """Position of ``configuration`` in the enumeration; a clear error when outside."""
        position = 0
        for name, options in zip(self.names, self.values, strict=True):
            if name not in configuration:
                raise ValueError(f"configuration {configuration} lacks knob {name!r}")
            value = configuration[name]
            matches = [i for i, option in enumerate(options) if option == value]
            if not matches:
                raise ValueError(f"{name} = {value!r} is outside the space {list(options)}")
            position = position * len(options) + matches[0]
        return position

    def features(self) -> NDArray:
        """One row per configuration: numeric knobs as their value, others one-hot."""
        columns = []
        for options in self.values:
            numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in options)
            columns.append(("numeric", options) if numeric else ("onehot", options))
        rows = []
        for combo in product(*self.values):
            row: list[float] = []
            for (kind, options), value in zip(columns, combo, strict=True):
                if kind == "numeric":
                    row.append(float(value))
                else:
                    row += [1.0 if value == option else 0.0 for option in options]
            rows.append(row)
        return np.array(rows)


class Forest:
    """scikit-learn's random forest with SMAC's settings; mean and variance across trees."""

    def __init__(self, seed: int) -> None:
        self.seed = seed
        self.model = None
        self.constant: float | None = None

    def fit(self, features: NDArray, targets: NDArray) -> Forest:
        from sklearn.ensemble import RandomForestRegressor

        targets = np.asarray(targets, dtype=float)
        if len(targets) == 0:
            raise ValueError("the forest needs at least one observation")
        self.model = RandomForestRegressor(
            n_estimators=10,
            bootstrap=True,
            max_features=1.0,
            min_samples_split=2,
            min_samples_leaf=1,
            max_depth=2**20,
            random_state=self.seed,
        ).fit(features, targets)
        return self

    def predict(self, features: NDArray) -> tuple[NDArray, NDArray]:
        assert self.model is not None, "fit the forest first"
        per_tree = np.stack([tree.predict(features) for tree in self.model.estimators_])
        return per_tree.mean(axis=0), np.maximum(per_tree.var(axis=0), VARIANCE_FLOOR)
