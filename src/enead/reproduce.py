"""``python -m enead.reproduce [--smoke] [--run NAME]``: the EneAD pipeline, stage by stage.

Each stage is an experiment (conf/experiment/NAME.yaml) run as ``python -m enead.train`` into
``reports/<run>/<stage>/``. A stage whose metrics.json exists with the same overrides and the
same config files is cached, so an interrupted reproduction resumes where it stopped. Stages
whose experiment is not built yet are listed as such, never faked.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from enead import __version__
from enead.config import config_dir


@dataclass(frozen=True)
class Stage:
    name: str
    experiment: str
    what: str
    sweep: bool = False  # a Hydra multirun (its sweeper writes metrics.json into the folder)
    # (config key, file of an earlier stage relative to reports/<run>/): passed as overrides,
    # and the files' contents are part of the cache key
    inputs: tuple[tuple[str, str], ...] = ()


# In data-flow order: world -> perception -> (classifier, tuning) -> decision -> pipeline.
STAGES = (
    Stage("energy", "energy_budget", "energy model: Ene-D of a highway trip, Ene-P and DR"),
    Stage("scenarios", "scenarios", "SUMO traffic world: the scenario dataset"),
    Stage("calibrate", "calibrate", "detector emulators against published figures"),
    Stage("predictor", "predictor", "trajectory predictor for the 'prediction' knob"),
    Stage("classifier", "classifier", "scenario-difficulty classifier (Swin-T, MC dropout)"),
    Stage("tuning", "tune", "knob tuning: multi-objective BO with meta-surrogate", sweep=True),
    Stage(
        "decision",
        "decision",
        "robust decision: regularised P-DQN and baselines",
        inputs=(("decision.env.perception.dictionary", "tuning/dictionary.yaml"),),
    ),
    Stage("end_to_end", "end_to_end", "EneAD against the paper's baselines"),
)


def stage_built(stage: Stage) -> bool:
    return (config_dir() / "experiment" / f"{stage.experiment}.yaml").is_file()


def config_fingerprint() -> str:
    """A hash of every config file: a cached stage is rerun when any of them changes."""
    digest = hashlib.sha256(__version__.encode())
    for path in sorted(config_dir().rglob("*.yaml")):
        digest.update(str(path.relative_to(config_dir())).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def run_stage(stage: Stage, folder: Path, smoke: bool) -> tuple[str, float]:
    overrides = [f"+experiment={stage.experiment}"] + (["+smoke=ci"] if smoke else [])
    inputs = {}
    for config_key, relative in stage.inputs:
        path = folder.parent / relative
        if not path.is_file():
            raise SystemExit(f"stage {stage.name} needs {path} (written by an earlier stage)")
        overrides.append(f"{config_key}={path}")
        inputs[relative] = hashlib.sha256(path.read_bytes()).hexdigest()
    key = {"overrides": overrides, "configs": config_fingerprint(), "inputs": inputs}
    record = folder / "stage.json"
    if (folder / "metrics.json").is_file() and record.is_file():
        if json.loads(record.read_text()) == key:
            return "cached", 0.0
    start = time.perf_counter()
    if stage.sweep:
        command = [
            sys.executable,
            "-m",
            "enead.train",
            "-m",
            *overrides,
            f"hydra.sweep.dir={folder}",
        ]
    else:
        command = [sys.executable, "-m", "enead.train", *overrides, f"hydra.run.dir={folder}"]
    done = subprocess.run(command)
    if done.returncode != 0:
        raise SystemExit(f"stage {stage.name} failed (exit {done.returncode}); see {folder}")
    record.write_text(json.dumps(key) + "\n")
    return "done", time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m enead.reproduce", description=__doc__)
    parser.add_argument("--smoke", action="store_true", help="every stage at CI size")
    parser.add_argument("--run", default=None, help="report name (default: default or smoke)")
    parser.add_argument("--reports", default="reports", help="where reports/<run>/ goes")
    args = parser.parse_args(argv)
    run_name = args.run or ("smoke" if args.smoke else "default")
    root = Path(args.reports).resolve() / run_name
    built = [s for s in STAGES if stage_built(s)]
    missing = [s for s in STAGES if not stage_built(s)]
    print(f"EneAD reproduction '{run_name}' -> {root}")
    lines = [
        f"# EneAD reproduction: {run_name}",
        "",
        "| stage | status | metrics |",
        "|---|---|---|",
    ]
    for index, stage in enumerate(built, start=1):
        print(f"[{index}/{len(built)}] {stage.name}: {stage.what} ...", flush=True)
        status, seconds = run_stage(stage, root / stage.name, args.smoke)
        print(
            f"[{index}/{len(built)}] {stage.name}: {status}"
            + (f" in {seconds:.0f} s" if status == "done" else ""),
            flush=True,
        )
        lines.append(
            f"| {stage.name} | {status} | [{stage.name}/metrics.json]({stage.name}/metrics.json) |"
        )
    for stage in missing:
        lines.append(f"| {stage.name} | not built yet | - |")
    if missing:
        print("not built yet: " + ", ".join(f"{s.name} ({s.what})" for s in missing))
    root.mkdir(parents=True, exist_ok=True)
    (root / "report.md").write_text("\n".join(lines) + "\n")
    print(f"report: {root / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
