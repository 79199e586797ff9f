"""What one knob-tuning job costs inside a launcher's worker, warm: Hydra's composition, the
config validation and the evaluation, timed separately.

    .venv/bin/python tests/benchmarks/tune_job_cost.py LEVELS_JSON [jobs] [--profile]

A joblib worker of the tuning stage (hydra/launcher=local) composes every job's config anew
and validates it before the evaluation; this runs ``jobs`` tune jobs (level 1, SparseBEV, skip
1..jobs, linear) one after another in one process, as such a worker does, after one job to
warm the imports, and prints each job's three times (``--profile``: cProfile of the warm jobs,
by cumulative time). LEVELS_JSON is a scenarios stage's levels.json (reports/default/
scenarios/levels.json); the clips come from ENEAD_CACHE_DIR as in the run.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf, open_dict

from enead import train
from enead.config import config_dir


def tune_job(levels: Path, skip: int, out: Path) -> tuple[float, float, float]:
    """One job as the launcher's worker runs it: (compose s, validate s, evaluation s)."""
    overrides = [
        "+experiment=tune",
        "tune.workers=0",
        f"levels.file={levels}",
        "tune.level=1",
        "tune.model=sparsebev",
        f"tune.skip={skip}",
        "tune.interpolation=linear",
        f"hydra.run.dir={out}",
        f"paths.output_dir={out}",
    ]
    start = time.perf_counter()
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=overrides, return_hydra_config=True)
    composed = time.perf_counter()
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    OmegaConf.resolve(cfg)
    experiment = train.load_experiment(cfg.get("task"))
    train.validate(cfg, experiment)
    validated = time.perf_counter()
    train.train(cfg, overrides)  # validates again, then evaluates: its own time minus that
    done = time.perf_counter()
    return composed - start, validated - composed, (done - validated) - (validated - composed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("levels", type=Path, help="a scenarios stage's levels.json")
    parser.add_argument("jobs", type=int, nargs="?", default=3)
    parser.add_argument("--profile", action="store_true")
    arguments = parser.parse_args()
    out = Path(tempfile.mkdtemp())
    tune_job(arguments.levels, 0, out / "warm")
    profile = cProfile.Profile() if arguments.profile else None
    if profile:
        profile.enable()
    for skip in range(1, arguments.jobs + 1):
        compose_s, validate_s, evaluate_s = tune_job(arguments.levels, skip, out / str(skip))
        print(
            f"job {skip}: compose {compose_s:.2f} s, validate {validate_s:.2f} s, "
            f"evaluate {evaluate_s:.2f} s"
        )
    if profile:
        profile.disable()
        pstats.Stats(profile).sort_stats("cumulative").print_stats(30)


if __name__ == "__main__":
    main()
