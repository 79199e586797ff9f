"""How predictable the classifier's difficulty levels are from privileged scene facts.

    .venv/bin/python tests/benchmarks/label_predictability.py [reruns]

An analysis, not a test: it asks whether the 90% accuracy target of issue #5 is within reach
of *any* classifier on the default dataset's labels (SparseBEV's NDS quartiles over 160
scenarios of 20 s), by handing scikit-learn what an image model could at best infer: the
scenario's condition and severity, its density and lanes, and its traffic as the clip
records it (vehicles per class, boxes per frame, mean occlusion and distance). Prints

- how reproducible the labels are: the agreement of two single-draw labellings (the
  labeller with other emulator seeds) and of two labellings by the mean NDS of ``reruns``
  draws each;
- a random forest's 5-fold accuracy on those facts, for the single-draw labels the
  classifier is trained on and for expected-NDS labels (the mean over the reruns);
- how well the same facts predict the expected NDS itself (5-fold R^2), and the level
  accuracy that prediction gives, with the true quartile edges.

Builds (or reuses) the default image dataset under ``$ENEAD_CACHE_DIR`` (default
``.cache``); about 2 minutes on 2 cores once the dataset exists.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from sklearn.ensemble import RandomForestClassifier, RandomForestRegressor
from sklearn.model_selection import KFold, StratifiedKFold, cross_val_predict

from enead.classifier.dataset import ImageSetSettings, build_image_dataset
from enead.config import compose_groups
from enead.config.validate import validate_node
from enead.perception.difficulty import assign_levels, scenario_nds
from enead.utils.run import stream_seed
from enead.world.dataset import build_dataset

FOLDS = 5


def scene_facts(record) -> list[float]:
    """What the scene holds, from the clip: the most an image model could infer."""
    clip = record.load()
    visible = clip.box_occlusion < 0.999
    classes = clip.box_class
    return [
        record.density_mean,
        float(record.spec.lanes),
        *[len(np.unique(clip.box_track[visible & (classes == c)])) for c in range(3)],
        *[(visible & (classes == c)).sum() / clip.frames for c in range(3)],
        clip.box_occlusion[visible].mean() if visible.any() else 0.0,
        clip.box_distance_m[visible].mean() if visible.any() else 0.0,
    ]


def main(reruns: int = 8) -> None:
    cache = os.environ.get("ENEAD_CACHE_DIR", ".cache")
    cfg, shared = compose_groups(
        "world", "energy", "perception", overrides=["+experiment=classifier"]
    )
    settings = validate_node(cfg.classifier.data, ImageSetSettings, "classifier.data")
    world, energy, zoo = shared["world"], shared["energy"], shared["perception"]
    manifest, _ = build_image_dataset(world, energy, zoo, settings, cfg.seed, cache)
    records = list(build_dataset(world, settings.scenarios, cfg.seed, energy, cache, workers=0)[0])
    labels = np.zeros(len(records), dtype=int)
    for scenario in manifest.scenarios:
        labels[scenario["index"]] = scenario["level"]

    # 2 x reruns independent draws of the labeller on the same scenes (a stream of their own)
    draws = np.array(
        [
            [
                s["vehicle_nds"]
                for s in scenario_nds(
                    records,
                    zoo,
                    settings.labeller,
                    None,
                    int(stream_seed(cfg.seed, "label-predictability", r).generate_state(1)[0]),
                    world.step_s,
                )
            ]
            for r in range(2 * reruns)
        ],
        dtype=float,
    )
    k = settings.levels
    single = [np.array(assign_levels(list(d), k)) for d in draws]
    pairs = [(i, j) for i in range(len(single)) for j in range(i + 1, len(single))]
    first, second = (np.array(assign_levels(list(h.mean(0)), k)) for h in np.split(draws, 2))
    expected_nds = draws.mean(axis=0)
    expected = np.array(assign_levels(list(expected_nds), k))
    print(f"{len(records)} scenarios, {k} levels, {reruns} draws per mean")
    print(
        "label agreement, two single draws:        "
        f"{np.mean([np.mean(single[i] == single[j]) for i, j in pairs]):.3f}"
    )
    print(f"label agreement, two means of {reruns} draws:   {np.mean(first == second):.3f}")
    print(
        f"NDS std of one scenario across draws {draws.std(axis=0).mean():.3f}, "
        f"spread of the scenarios' expected NDS {expected_nds.std():.3f}"
    )

    conditions = sorted({r.spec.condition for r in records})
    condition_facts = np.array(
        [[float(r.spec.condition == c) * r.spec.severity for c in conditions] for r in records]
    )
    facts = np.column_stack([condition_facts, [scene_facts(r) for r in records]])
    columns = {
        "condition x severity, density, lanes": list(range(len(conditions) + 2)),
        "... and the traffic in the clip": list(range(facts.shape[1])),
    }
    folds = StratifiedKFold(FOLDS, shuffle=True, random_state=0)
    for name, cols in columns.items():
        for label_name, y in (("single-draw labels", labels), ("expected-NDS labels", expected)):
            forest = RandomForestClassifier(500, min_samples_leaf=2, random_state=0)
            predicted = cross_val_predict(forest, facts[:, cols], y, cv=folds)
            print(f"forest on {name}, {label_name}: {np.mean(predicted == y):.3f}")
        regressor = RandomForestRegressor(500, min_samples_leaf=2, random_state=0)
        predicted_nds = cross_val_predict(
            regressor, facts[:, cols], expected_nds, cv=KFold(FOLDS, shuffle=True, random_state=0)
        )
        residual = ((predicted_nds - expected_nds) ** 2).sum()
        r2 = 1.0 - residual / ((expected_nds - expected_nds.mean()) ** 2).sum()
        edges = np.quantile(expected_nds, np.linspace(0, 1, k + 1)[1:-1])
        level = k - np.searchsorted(edges, predicted_nds)  # best NDS = level 1
        true_level = k - np.searchsorted(edges, expected_nds)
        print(
            f"forest regression on {name}: R^2 of the expected NDS {r2:.3f}, "
            f"level accuracy from it {np.mean(level == true_level):.3f}"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 8)
