"""The thin Hydra Sweeper: it hands the launcher to enead.tuning.sweep.TuningSweep."""

from __future__ import annotations

from typing import Any

from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf

# Registers hydra/sweeper=enead_bo also when Hydra finds this class through its entry point.
from hydra_plugins.enead_bo_sweeper import config as _config  # noqa: F401


class EneadBOSweeper(Sweeper):
    def __init__(self, **settings: Any) -> None:
        super().__init__()
        self.settings = {
            k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
            for k, v in settings.items()
        }
        self.launcher = None
        self.config: DictConfig | None = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        from hydra.core.plugins import Plugins

        from enead.tuning.sweep import SweepSettings

        self.config = config
        settings = dict(self.settings)
        ci = settings.pop("ci", None)
        if ci and config.get("smoke"):
            settings.update(ci)
        self.sweep_settings = SweepSettings.of(settings, config)  # a bad config fails here
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )

    def sweep(self, arguments: list[str]) -> Any:
        from enead.tuning.sweep import TuningSweep

        assert self.config is not None and self.launcher is not None
        return TuningSweep(self.sweep_settings, self.launcher, self.config).run(arguments)
