"""Which routes an env drives and what perception each runs: its true level and configuration.

Built once per env (by the experiment, or by the env from its settings when none is given):
the split's routes drawn from ``routes`` and ``route_seed``; each route's true difficulty
level, looked up in the levels artefact (levels.json, the one place levels are cut,
enead.perception.levels); the configurations of levels 1..k (``perception.by_level``, or a
tuning sweep's dictionary at ``perception.requirement``) and the `draw` assignment's list.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from enead.decision.env_settings import EnvSettings
from enead.perception.configuration import Configuration
from enead.world.scenario import ScenarioSpec, draw_scenarios


@dataclass
class RoutePlan:
    routes: list[ScenarioSpec]  # the split's, in order (test routes are driven in this order)
    configurations: list[Configuration]  # assignment `draw`
    # route index -> true level: picks the configuration under assignment `level` (and is
    # what `predicted` is scored against); with score_nds also known under `draw`, so every
    # framework's in-loop NDS splits by true level
    route_level: dict[int, int] = field(default_factory=dict)
    level_configurations: list[Configuration] = field(default_factory=list)  # levels 1..k
    levels: object | None = None  # the enead.perception.levels.Levels the levels came from

    @classmethod
    def build(
        cls,
        settings: EnvSettings,
        split: str,
        *,
        world,
        energy,
        zoo,
        cache_dir: str | Path,
        levels=None,
        source_levels: int | None = None,
    ) -> RoutePlan:
        """The plan of ``split``; ``source_levels``: how many levels a level source predicts
        (checked against the dictionary's)."""
        perception = settings.perception
        configurations = [Configuration.from_knobs(dict(c), zoo) for c in perception.configurations]
        all_routes = draw_scenarios(world, settings.routes, settings.route_seed)
        plan = cls([r for r in all_routes if r.split == split], configurations)
        if not plan.routes:
            raise ValueError(
                f"no {split} routes: routes.count = {settings.routes.count} with "
                f"test_fraction {settings.routes.test_fraction}"
            )
        if perception.mode != "emulated" or not (
            perception.assignment in ("level", "predicted") or perception.score_nds
        ):
            return plan
        by_level = perception.by_level
        if perception.dictionary:
            from enead.tuning.dictionary import configurations_by_level

            by_level = configurations_by_level(perception.dictionary, perception.requirement)
        plan.level_configurations = [Configuration.from_knobs(dict(c), zoo) for c in by_level]
        plan.levels = route_levels(settings, levels, world, energy, zoo, Path(cache_dir))
        if plan.levels.count != len(by_level):
            raise ValueError(
                f"the levels ({plan.levels.path}) have {plan.levels.count} difficulty levels "
                f"but the configuration dictionary has {len(by_level)}: tune with the same "
                "levels the env reads"
            )
        plan.route_level = {r.index: plan.levels.level_of(r) for r in all_routes}
        if source_levels not in (None, len(by_level)):
            raise ValueError(
                f"the level source predicts {source_levels} difficulty levels but the "
                f"configuration dictionary has {len(by_level)}: train the classifier and "
                "tune with the same number of levels"
            )
        return plan


def route_levels(settings: EnvSettings, levels, world, energy, zoo, cache_dir: Path):
    """The route levels' source: an injected Levels artefact, else the level settings'
    (given, or the composed `levels` group): their file, else the packaged default
    artefact when the settings are the defaults', else the levels cut from the
    perception's scenario dataset (built or reused, cached)."""
    from enead.perception.levels import Levels, default_levels, levels_for
    from enead.world.dataset import build_dataset

    if isinstance(levels, Levels):
        return levels
    if levels is None:
        from enead.config import compose_groups

        levels = compose_groups("levels")[1]["levels"]
    packaged = default_levels(levels, zoo)
    if packaged is not None:
        return packaged
    perception, records = settings.perception, []
    if not levels.file:
        records = list(
            build_dataset(world, perception.dataset, perception.dataset_seed, energy, cache_dir)[0]
        )
    seed = perception.dataset_seed
    return levels_for(records, zoo, levels, seed, world.step_s, cache_dir, "the env")
