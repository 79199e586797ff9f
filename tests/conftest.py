"""Shared fixtures: composing EneAD's Hydra config in-process, and SUMO helpers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, open_dict

from enead.config import config_dir

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Tests (and the runs they start) cache into a temporary folder, not the user's."""
    previous = os.environ.get("ENEAD_CACHE_DIR")
    os.environ["ENEAD_CACHE_DIR"] = str(tmp_path_factory.mktemp("enead-cache"))
    yield
    if previous is None:
        os.environ.pop("ENEAD_CACHE_DIR", None)
    else:
        os.environ["ENEAD_CACHE_DIR"] = previous


@pytest.fixture
def compose_cfg(tmp_path):
    """compose_cfg(*overrides) -> the composed train config with a temporary output dir."""

    def _compose(*overrides: str) -> DictConfig:
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose(config_name="train", overrides=list(overrides))
        with open_dict(cfg):
            cfg.paths.output_dir = str(tmp_path / "run")
        return cfg

    return _compose


def run_cli(
    *args: str, cwd: Path | None = None, timeout: float = 300
) -> subprocess.CompletedProcess:
    """Run ``python -m ...`` with this interpreter; never inherits a user's SUMO_HOME."""
    env = {k: v for k, v in os.environ.items() if k != "SUMO_HOME"}
    env["HYDRA_FULL_ERROR"] = "0"
    return subprocess.run(
        [sys.executable, *args],
        cwd=cwd or REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="session")
def small_levels():
    """small_levels(count) -> a levels artefact (enead.perception.levels.Levels) cut from 12
    short clips with one labeller draw, built once per count: for envs whose routes need true
    levels (the default artefact is cut from 640 clips of 20 s)."""
    built = {}

    def make(count: int):
        if count not in built:
            from enead.config import compose_groups
            from enead.perception.levels import LevelSettings, levels_for
            from enead.world.dataset import build_dataset
            from enead.world.scenario import ScenarioSetSettings

            _, shared = compose_groups("world", "energy", "perception")
            cache = os.environ["ENEAD_CACHE_DIR"]
            clips = ScenarioSetSettings(count=12, duration_s=4.0, test_fraction=0.0)
            dataset, _ = build_dataset(
                shared["world"], clips, 0, shared["energy"], cache, workers=0
            )
            settings = LevelSettings(
                count=count, draws=1, cut="equal", retest=False, workers=1, min_share=0.0
            )
            built[count] = levels_for(
                list(dataset), shared["perception"], settings, 0, shared["world"].step_s, cache,
                "the tests",
            )  # fmt: skip
        return built[count]

    return make
