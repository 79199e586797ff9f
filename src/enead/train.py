"""EneAD's one entry point: ``python -m enead.train +experiment=NAME [overrides]``.

An experiment is a YAML file in conf/experiment/ that sets ``task`` to a Python module with

- ``CONFIG_KEY``: the config node holding the experiment's settings,
- ``Settings``: the dataclass schema of that node (validated at start-up),
- ``run(context, settings) -> dict``: the work; its dict is written to metrics.json.
  ``None`` instead says this process is a helper rank of a multi-device run (Lightning's
  DDP re-runs the command once per extra device): rank 0 writes the run's outputs alone.

``train(cfg)`` validates the whole config, seeds every generator from ``seed``, runs the
experiment guarded (a crash is logged with its config and re-raised; loggers always close),
writes ``metrics.json`` into the run directory and returns the ``sweep_metrics``.
"""

from __future__ import annotations

import importlib
import logging
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf, open_dict

from enead import __version__
from enead.config import SHARED_SCHEMAS, ConfigError, config_dir, validate_node
from enead.config.schemas import register_schemas, shared_schema
from enead.utils.run import (
    RunContext,
    guarded,
    lookup_metric,
    standard_start_method,
    write_json_atomic,
)

log = logging.getLogger("enead.train")

BASE_KEYS = {"paths", "task_name", "task", "seed", "smoke", "sweep_metrics", *SHARED_SCHEMAS}


def available_experiments() -> list[str]:
    return sorted(p.stem for p in (config_dir() / "experiment").glob("*.yaml"))


def load_experiment(task: Any) -> ModuleType:
    """The experiment module named by ``task``, checked for the experiment contract."""
    if task is None:
        raise ConfigError(
            "no experiment selected: add +experiment=NAME; available: "
            + ", ".join(available_experiments())
        )
    try:
        module = importlib.import_module(str(task))
    except ModuleNotFoundError as error:
        raise ConfigError(f"task = {task!r}: cannot import it ({error})") from None
    missing = [name for name in ("CONFIG_KEY", "Settings", "run") if not hasattr(module, name)]
    if missing:
        raise ConfigError(f"task = {task!r} is not an experiment module: it lacks {missing}")
    return module


def ci_sizes_key(experiment: ModuleType) -> str:
    """The experiment's entry of ``ci_sizes`` (conf/smoke/ci.yaml)."""
    return getattr(experiment, "CI_SIZES_KEY", experiment.CONFIG_KEY)


def explicit_keys(overrides: Sequence[str], config_key: str) -> list[str]:
    """The keys under ``config_key`` the command line sets (``decision.x=1``, ``+decision.x=1``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(list(overrides))
    return [
        o.key_or_group
        for o in parsed
        if not o.is_delete() and o.key_or_group.startswith(f"{config_key}.")
    ]


def apply_ci_sizes(
    cfg: DictConfig, config_key: str, overrides: Sequence[str] = (), sizes_key: str | None = None
) -> None:
    """With ``+smoke=ci``, merge ``ci_sizes.<sizes_key>`` (by default the config key) over the
    experiment's settings. An experiment that shares another's config key (decision_gym
    reads ``decision``, as the decision experiment does) names its own entry in
    ``CI_SIZES_KEY``.

    The CI sizes are defaults: a key the command line sets (``overrides``) keeps the user's value,
    which is then validated like any other.
    """
    sizes = cfg.get("ci_sizes")
    with open_dict(cfg):
        cfg.pop("ci_sizes", None)
        if not cfg.smoke:
            return
        sizes_key = sizes_key or config_key
        if sizes is None or sizes_key not in sizes:
            raise ConfigError(
                f"+smoke=ci has no CI sizes for experiment {sizes_key!r}: add them under "
                f"ci_sizes.{sizes_key} in conf/smoke/ci.yaml"
            )
        users = {key: OmegaConf.select(cfg, key) for key in explicit_keys(overrides, config_key)}
        cfg[config_key] = OmegaConf.merge(cfg.get(config_key) or {}, sizes[sizes_key])
        for key, value in users.items():
            OmegaConf.update(cfg, key, value, merge=False, force_add=True)


def validate(cfg: DictConfig, experiment: ModuleType) -> tuple[dict[str, Any], Any]:
    """Typed shared groups and experiment settings; a clear ConfigError on the first problem."""
    from omegaconf.errors import OmegaConfBaseException

    try:  # interpolations across groups (decision's requirement reads accuracy) first
        OmegaConf.resolve(cfg)
    except OmegaConfBaseException as error:
        raise ConfigError(str(error).splitlines()[0]) from None
    allowed = BASE_KEYS | {experiment.CONFIG_KEY}
    for key in cfg:
        if key not in allowed:
            raise ConfigError(
                f"{key}: unknown top-level key for experiment {experiment.CONFIG_KEY!r}; "
                f"allowed: {', '.join(sorted(allowed))}"
            )
    if not isinstance(cfg.seed, int) or isinstance(cfg.seed, bool) or cfg.seed < 0:
        raise ConfigError(f"seed = {cfg.seed!r}: expected a non-negative integer")
    if not isinstance(cfg.smoke, bool):
        raise ConfigError(f"smoke = {cfg.smoke!r}: expected true or false")
    shared = {
        key: validate_node(cfg[key], shared_schema(key), key)
        for key in SHARED_SCHEMAS
        if key in cfg
    }
    node = cfg.get(experiment.CONFIG_KEY)
    settings = validate_node(
        node if node is not None else {}, experiment.Settings, experiment.CONFIG_KEY
    )
    return shared, settings


def train(cfg: DictConfig, overrides: Sequence[str] = ()) -> dict[str, float]:
    """Run the experiment that ``cfg`` selects; returns its sweep metrics.

    ``overrides`` are the command line's (Hydra's ``overrides.task``): under ``+smoke=ci`` they
    win over the CI sizes.
    """
    experiment = load_experiment(cfg.get("task"))
    apply_ci_sizes(cfg, experiment.CONFIG_KEY, overrides, ci_sizes_key(experiment))
    shared, settings = validate(cfg, experiment)
    output_dir = Path(cfg.paths.output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    # The config as run (CI sizes merged, interpolations resolved), beside Hydra's own record.
    OmegaConf.save(cfg, output_dir / "config_effective.yaml", resolve=True)

    from pytorch_lightning import seed_everything  # imports torch: only once a run starts

    seed_everything(cfg.seed, workers=True, verbose=False)
    standard_start_method()  # a job of the joblib launcher may start pools of its own
    context = RunContext(
        cfg=cfg, output_dir=output_dir, seed=cfg.seed, smoke=cfg.smoke, shared=shared
    )
    log.info(
        "EneAD %s: %s (seed %d%s) -> %s",
        __version__,
        cfg.task_name,
        cfg.seed,
        ", smoke" if cfg.smoke else "",
        output_dir,
    )
    start = time.perf_counter()
    with guarded(context):
        metrics = experiment.run(context, settings)
        if metrics is None:  # a helper rank: rank 0 evaluates and writes metrics.json
            log.info("helper rank of a multi-device run: rank 0 writes %s", output_dir)
            return {}
        metrics = {
            "experiment": cfg.task_name,
            "seed": cfg.seed,
            "smoke": cfg.smoke,
            "wall_time_s": time.perf_counter() - start,
            **metrics,
        }
        write_json_atomic(output_dir / "metrics.json", metrics)
        returned = {name: lookup_metric(metrics, name) for name in cfg.sweep_metrics}
    log.info("metrics: %s", output_dir / "metrics.json")
    return returned


def _help_page(*, _root_: DictConfig) -> str:
    from enead.help_page import help_page

    return help_page(_root_)


register_schemas()
if not OmegaConf.has_resolver("enead_help"):  # --help's page (conf/hydra/default.yaml)
    OmegaConf.register_new_resolver("enead_help", _help_page)


def _in_multirun() -> bool:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    return HydraConfig.get().mode == RunMode.MULTIRUN


@hydra.main(version_base="1.3", config_path=str(config_dir()), config_name="train")
def main(cfg: DictConfig) -> dict[str, float]:
    try:
        from hydra.core.hydra_config import HydraConfig

        OmegaConf.resolve(cfg)
        return train(cfg, HydraConfig.get().overrides.task)
    except ConfigError as error:
        if _in_multirun():  # this job fails; Hydra goes on with the others
            raise
        # A config mistake gets its message, not a traceback.
        log.error("config error: %s", error)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
