"""The paper's tuning baselines, as proposal rules over one engine.Instance.

Both are stateless functions of the instance's history (and a generator seeded by the history
length), so a resumed sweep proposes exactly what an uninterrupted one would.

- ``heuristic`` (VideoStorm-style greedy local search): evaluate the unevaluated neighbours
  (one knob one step away) of the configurations on the current Pareto front, the front
  member with the lowest normalised cost first; when every such neighbour is evaluated, restart
  from a random unevaluated configuration.
- ``rl`` (QTune-style): a neural network (scikit-learn's MLP) learns configuration ->
  normalised objectives from the evaluations so far and picks the configuration whose
  predicted point adds the most hypervolume; with probability ``EXPLORATION`` a random one.
"""

from __future__ import annotations

import numpy as np

from enead.tuning.ehvi import hypervolume, pareto_front
from enead.tuning.engine import REFERENCE, Instance

EXPLORATION = 0.1


def _generator(instance: Instance) -> np.random.Generator:
    return np.random.default_rng([instance.seed, len(instance.history) + len(instance.failed)])


def _neighbours(instance: Instance, index: int) -> list[int]:
    sizes = [len(v) for v in instance.space.values]
    digits, rest = [], index
    for size in reversed(sizes):  # the enumeration's mixed-radix digits
        digits.append(rest % size)
        rest //= size
    digits.reverse()
    result = []
    for knob, size in enumerate(sizes):
        for step in (-1, 1):
            value = digits[knob] + step
            if 0 <= value < size:
                moved = digits.copy()
                moved[knob] = value
                position = 0
                for digit, s in zip(moved, sizes, strict=True):
                    position = position * s + digit
                result.append(position)
    return result


def heuristic(instance: Instance) -> int | None:
    free = [i for i in range(len(instance.features)) if i not in instance.done]
    if not free:
        return None
    indices, points = instance.observed()
    front = {tuple(p) for p in pareto_front(points)}
    incumbents = sorted(
        (point[0], int(index))
        for index, point in zip(indices, points, strict=True)
        if tuple(point) in front
    )
    for _, index in incumbents:  # the cheapest front member first
        for neighbour in _neighbours(instance, index):
            if neighbour not in instance.done:
                return neighbour
    return int(_generator(instance).choice(free))  # every neighbour seen: restart


def rl(instance: Instance) -> int | None:
    from sklearn.neural_network import MLPRegressor

    free = [i for i in range(len(instance.features)) if i not in instance.done]
    if not free:
        return None
    rng = _generator(instance)
    if rng.random() < EXPLORATION:
        return int(rng.choice(free))
    indices, points = instance.observed()
    network = MLPRegressor(
        hidden_layer_sizes=(64, 64), max_iter=2000, random_state=instance.seed
    ).fit(instance.features[indices], points)
    predicted = network.predict(instance.features[free])
    base = hypervolume(points, REFERENCE)
    gains = [hypervolume(np.vstack([points, p]), REFERENCE) - base for p in predicted]
    return int(free[int(np.argmax(gains))])


PROPOSERS = {"heuristic": heuristic, "rl": rl}
