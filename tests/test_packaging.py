"""The wheel carries conf/ and sweeps/, and EneAD finds them when run from the wheel."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import pytest

from .conftest import REPO


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
            str(REPO),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (path,) = out.glob("enead-*.whl")
    return path


def test_wheel_ships_configs_and_sweeps(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "enead/conf/train.yaml" in names
    assert "enead/conf/experiment/energy_budget.yaml" in names
    assert "enead/conf/device/rtx3090.yaml" in names
    assert "enead/sweeps/energy_budget_devices.yaml" in names
    assert not any(name.startswith(("tests/", "conf/")) for name in names)


def test_entry_point_runs_from_the_unpacked_wheel(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = dict(os.environ, PYTHONPATH=str(site))  # shadows the editable checkout
    where = subprocess.run(
        [
            sys.executable,
            "-c",
            "import enead.config as c; print(c.config_dir()); print(c.sweeps_dir())",
        ],
        env=env,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=True,
    ).stdout.split()
    assert where == [str(site / "enead" / "conf"), str(site / "enead" / "sweeps")]
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "enead.train",
            "+experiment=energy_budget",
            "+smoke=ci",
            f"hydra.run.dir={tmp_path / 'run'}",
        ],
        env=env,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "run" / "metrics.json").is_file()


def _python_from_wheel(wheel, tmp_path, *args: str, timeout: float = 120):
    """Run ``python *args`` with the unpacked wheel first on the path (it shadows the
    editable checkout)."""
    site = tmp_path / "site"
    if not site.is_dir():
        zipfile.ZipFile(wheel).extractall(site)
    env = dict(os.environ, PYTHONPATH=str(site))
    done = subprocess.run(
        [sys.executable, *args],
        env=env,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=timeout,
    )
    return site, done


def test_wheel_ships_the_sweeper_plugin_and_hydra_finds_it(wheel, tmp_path):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "hydra_plugins/enead_bo_sweeper/sweeper.py" in names
    assert "hydra_plugins/__init__.py" not in names  # a namespace package, as Hydra requires
    code = "import hydra_plugins.enead_bo_sweeper.sweeper as m; print(m.__file__)"
    site, where = _python_from_wheel(wheel, tmp_path, "-c", code)
    assert where.stdout.strip().startswith(str(site)), where.stderr
    _, done = _python_from_wheel(wheel, tmp_path, "-m", "enead.train", "--info", "plugins")
    assert done.returncode == 0, done.stderr[-2000:]
    sweepers = done.stdout.split("Sweeper:")[1].split("Profiling")[0]
    assert "EneadBOSweeper" in sweepers
    # The class Hydra discovers comes from the wheel. (Not read from --info's profiling table:
    # Hydra hides modules that took under 0.5 ms to import, so that check failed on fast CPUs.)
    _, found = _python_from_wheel(wheel, tmp_path, "-c", _DISCOVERED_SWEEPER_FILE)
    assert found.stdout.strip().startswith(str(site)), found.stderr[-2000:]


_DISCOVERED_SWEEPER_FILE = """
import sys
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
(cls,) = [c for c in Plugins.instance().discover(Sweeper) if c.__name__ == "EneadBOSweeper"]
print(sys.modules[cls.__module__].__file__)
"""
