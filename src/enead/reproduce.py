"""``python -m enead.reproduce [--smoke] [--full] [--run NAME] [--seed N]``: EneAD's pipeline.

``--full`` adds the paper's tables that do not fit the default run's hour: the four encoders'
classifier table, the tuning methods' curves with the meta transfer (10 seeds), the RL
table of five agents over five seeds, the end-to-end comparison on 300 test routes of
2 minutes and EneAD at the accuracy requirements A1..A8 on 50 such routes each, none of them
a training scene (about 7.5 more hours on 2 cores).

Each stage is an experiment (conf/experiment/NAME.yaml) run as ``python -m enead.train`` into
``reports/<run>/<stage>/``. A stage whose metrics.json exists with the same overrides and the
same config files, code and input files is cached, so an interrupted reproduction resumes at the
stage where it stopped; a multirun stage (a sweeps/ recipe, joblib launcher) reruns while
any job's metrics.json is missing, and a decision job then resumes from its checkpoint. A
stage whose overrides, configs, code or inputs changed starts from an empty folder: nothing of the
old settings' checkpoints or journals is resumed. At the end
enead.report.end_to_end writes report.md, summary.json, figures/ and tables/.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from enead import __version__
from enead.config import config_dir, sweeps_dir
from enead.pipeline import FRAMEWORKS


@dataclass(frozen=True)
class Stage:
    name: str
    experiment: str
    what: str
    sweep: bool = False  # a Hydra multirun (its sweeper writes metrics.json into the folder)
    # a multirun recipe of sweeps/ whose jobs write <folder>/<job>/metrics.json
    recipe: str | None = None
    jobs: tuple[str, ...] = ()
    # (config key, file of an earlier stage relative to reports/<run>/): passed as overrides,
    # and the files' contents are part of the cache key
    inputs: tuple[tuple[str, str], ...] = ()
    overrides: tuple[str, ...] = ()  # the stage's own overrides, after +experiment
    # a command-line module instead of an experiment: python -m MODULE *args --out <folder>
    module: str | None = None
    module_args: tuple[str, ...] = ()
    smoke_args: tuple[str, ...] = ()  # instead of module_args under --smoke: its CI sizes
    marker: str | None = None  # the file whose presence means the stage finished
    # jobs are accuracy requirements (the override accuracy.default): each distinct
    # configuration map of the dictionary is driven once (enead.pipeline.requirement_drives)
    one_drive_per_configuration_map: bool = False

    def finished(self, folder: Path) -> bool:
        if self.marker:
            return (folder / self.marker).is_file()
        if self.recipe:
            return all((folder / job / "metrics.json").is_file() for job in self.jobs)
        return (folder / "metrics.json").is_file()


DICTIONARY = "tuning/dictionary.yaml"
# the one difficulty-level artefact (enead.perception.levels): every later stage reads it
LEVELS = ("levels.file", "scenarios/levels.json")
REQUIREMENTS = tuple(f"A{i}" for i in range(1, 9))
_END_TO_END_INPUTS = (
    LEVELS,
    ("end_to_end.env.perception.dictionary", DICTIONARY),
    ("end_to_end.policies.enead", "decision/enead/policy.pt"),
    ("end_to_end.policies.rpdqn", "decision/rpdqn/policy.pt"),
    ("end_to_end.classifier.checkpoint", "classifier/checkpoints/last.ckpt"),
)

# In data-flow order: world -> perception -> (classifier, tuning) -> decision -> pipeline.
STAGES = (
    Stage("energy", "energy_budget", "energy model: Ene-D of a highway trip, Ene-P and DR"),
    Stage("scenarios", "scenarios", "SUMO traffic world: the scenario dataset"),
    Stage("calibrate", "calibrate", "detector emulators against published figures"),
    Stage("predictor", "predictor", "trajectory predictor for the 'prediction' knob"),
    Stage(
        "classifier",
        "classifier",
        "scenario-difficulty classifier (Swin-T, MC dropout)",
        inputs=(LEVELS,),
    ),
    Stage(
        "tuning",
        "tune",
        "knob tuning: multi-objective BO with meta-surrogate",
        sweep=True,
        # two configurations per proposal, evaluated by two joblib workers: the jobs are
        # single-threaded, and with max_evals = the whole space the dictionary is the
        # exhaustive one whatever the order (batch 1 left one core idle for ~10 minutes);
        # the clips exist already (scenarios stage), so no generating pool in the workers;
        # each configuration's NDS averaged over emulator draws until its standard error is
        # about 0.002 (Stein's two-stage rule from 4 draws: #26 item 3, docs/tuning.md)
        overrides=(
            "hydra/launcher=local",
            "hydra.sweeper.batch_size=2",
            "tune.workers=0",
            "tune.draws=4",
            "tune.target_sem=0.002",
        ),
        inputs=(LEVELS,),
    ),
    Stage(
        "decision",
        "decision",
        "robust decision: EneAD's and RP-DQN's policies, trained side by side",
        recipe="decision_policies",
        jobs=("enead", "rpdqn"),
        inputs=(LEVELS, ("decision.env.perception.dictionary", DICTIONARY)),
    ),
    Stage(
        "end_to_end",
        "end_to_end",
        "EneAD against the paper's baselines and the Oracle, one job per framework",
        recipe="end_to_end",
        jobs=FRAMEWORKS,
        inputs=_END_TO_END_INPUTS,
    ),
    Stage(
        "requirements",
        "end_to_end",
        "EneAD end to end at the accuracy requirements A1..A8",
        recipe="accuracy_requirements",
        jobs=REQUIREMENTS,
        inputs=_END_TO_END_INPUTS,
        one_drive_per_configuration_map=True,
    ),
)


# ``--full``: the tables whose runs exceed the default hour, after the default stages.
EXTENDED = (
    Stage(
        "encoders",
        "classifier",
        "the classifier table: Swin-T against ViT, MobileNetV2 and ResNet-50",
        recipe="classifier_encoders",
        marker="classifier_encoders.md",
        inputs=(LEVELS,),
    ),
    Stage(
        "tuning_study",
        "tune",
        "the tuning methods' curves and the meta transfer over 10 seeds",
        module="enead.tuning.study",
        module_args=("--seeds", "10"),
        smoke_args=("--smoke", "--seeds", "2"),
        marker="summary.md",
        inputs=(("levels", LEVELS[1]),),  # a module's input: --levels <file>
    ),
    Stage(
        "agents",
        "decision",
        "the RL table: EneAD, P-DQN, RP-DQN, P-DDPG and the rule driver over five seeds",
        recipe="decision_agents",
        marker="decision_agents.md",
        inputs=(LEVELS, ("decision.env.perception.dictionary", DICTIONARY)),
    ),
    Stage(
        "end_to_end_at_scale",
        "end_to_end",
        "EneAD against the baselines on 300 test routes of 2 min, apart from every training set",
        recipe="end_to_end",
        jobs=FRAMEWORKS,
        inputs=_END_TO_END_INPUTS,
        # one drive per route: more routes, not more noise draws of the same ones
        overrides=("env@end_to_end.env=test_at_scale", "end_to_end.repeats=1"),
    ),
    Stage(
        "requirements_at_scale",
        "end_to_end",
        "EneAD end to end at A1..A8 on 50 test routes of 2 min, apart from every training set",
        recipe="accuracy_requirements",
        jobs=REQUIREMENTS,
        inputs=_END_TO_END_INPUTS,
        one_drive_per_configuration_map=True,
        overrides=("env@end_to_end.env=requirements_at_scale", "end_to_end.repeats=1"),
    ),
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


def code_fingerprint() -> str:
    """A hash of EneAD's own code (the enead package and its sweeper plugin, as installed):
    a cached stage is rerun when the code that produced it changed, so an edited emulator
    or agent never reports the old code's results."""
    import enead
    import hydra_plugins.enead_bo_sweeper as plugin

    digest = hashlib.sha256()
    for root in (Path(enead.__file__).parent, Path(plugin.__file__).parent):
        for path in sorted(root.rglob("*.py")):
            digest.update(f"{root.name}/{path.relative_to(root)}".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


# beside stage.json (the cache key): how long the stage took when it last ran to the end
STAGE_SECONDS = "stage_seconds.json"


def run_stage(stage: Stage, folder: Path, smoke: bool, seed: int = 0) -> tuple[str, float]:
    """("done", seconds) after running the stage, or ("cached", the seconds it took when it
    ran) when its outputs are those of the same key. ``seed``: the run's ``seed`` (every
    experiment's generators: its dataset, initialisations, draws; the test routes stay
    ``route_seed``'s), passed to every experiment stage when it is not the default 0."""
    from enead import sweep

    overrides = [f"+experiment={stage.experiment}", *stage.overrides]
    overrides += ["+smoke=ci"] if smoke else []
    overrides += [f"seed={seed}"] if seed and not stage.module else []
    inputs = {}
    for config_key, relative in stage.inputs:
        path = folder.parent / relative
        if not path.is_file():
            raise SystemExit(f"stage {stage.name} needs {path} (written by an earlier stage)")
        if not stage.module:
            overrides.append(f"{config_key}={path}")
        inputs[relative] = _file_hash(path)
    key = {
        "overrides": overrides,
        "configs": config_fingerprint(),
        "code": code_fingerprint(),
        "inputs": inputs,
    }
    if stage.recipe:
        key["recipe"] = (sweeps_dir() / f"{stage.recipe}.yaml").read_text()
    if stage.module:  # the module reads the config itself; its arguments are its settings
        key["module"] = [stage.module, *(stage.smoke_args if smoke else stage.module_args)]
    record, timing = folder / "stage.json", folder / STAGE_SECONDS
    previous = json.loads(record.read_text()) if record.is_file() else None
    if previous == key and stage.finished(folder):
        # the time the stage took when it ran (a resumed reproduction's report keeps it)
        ran = json.loads(timing.read_text()) if timing.is_file() else {}
        return "cached", float(ran.get("seconds", 0.0))
    if previous != key and folder.exists():
        # The folder holds another configuration's outputs: its checkpoints and journals
        # would be resumed as this run's (a classifier would keep its old weights, a tuning
        # journal its old evaluations). Only an interrupted run of the same key resumes.
        print(f"  {folder} holds outputs of other settings or inputs: removed", flush=True)
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps(key) + "\n")  # first: an interrupted run then resumes
    start = time.perf_counter()
    if stage.module:  # its inputs as options: --<key> <path>
        options = [a for k, r in stage.inputs for a in (f"--{k}", str(folder.parent / r))]
        command = [sys.executable, "-m", *key["module"], *options, "--out", str(folder)]
    elif stage.recipe:  # the recipe names the experiment; ours must agree
        extra = [*overrides[1:], f"hydra.sweep.dir={folder}"]
        if stage.one_drive_per_configuration_map:
            shared, thresholds = _shared_requirements(stage, folder, smoke)
            extra.append("accuracy.default=" + ",".join(j for j in stage.jobs if j not in shared))
        command = sweep.command(stage.recipe, extra)
        if f"+experiment={stage.experiment}" not in command:
            raise SystemExit(f"sweeps/{stage.recipe}.yaml does not run {stage.experiment}")
    elif stage.sweep:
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
    if done.returncode == 0 and stage.one_drive_per_configuration_map:
        from enead.pipeline.requirement_drives import write_shared

        write_shared(folder, shared, thresholds)
    if done.returncode != 0 or not stage.finished(folder):
        raise SystemExit(f"stage {stage.name} failed (exit {done.returncode}); see {folder}")
    seconds = time.perf_counter() - start
    timing.write_text(json.dumps({"seconds": seconds}) + "\n")
    return "done", seconds


def _shared_requirements(
    stage: Stage, folder: Path, smoke: bool
) -> tuple[dict[str, str], dict[str, float]]:
    """({requirement: the requirement whose drives it shares}, {requirement: NDS}) of a
    stage whose jobs are the accuracy requirements, from its dictionary input."""
    from enead.pipeline.requirement_drives import requirement_thresholds, shared_requirements

    thresholds = requirement_thresholds(
        [f"+experiment={stage.experiment}", *(["+smoke=ci"] if smoke else [])]
    )
    thresholds = {job: thresholds[job] for job in stage.jobs}
    shared = shared_requirements(folder.parent / DICTIONARY, thresholds)
    if shared:
        print(f"  drives shared (same configuration at every level): {shared}", flush=True)
    return shared, thresholds


def _file_hash(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:  # checkpoints are hundreds of MB: in chunks
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m enead.reproduce", description=__doc__)
    parser.add_argument("--smoke", action="store_true", help="every stage at CI size")
    parser.add_argument(
        "--full",
        action="store_true",
        help="also what exceeds the default hour: encoders, tuning study, RL agents, 300 "
        "routes end to end, 50 per accuracy requirement",
    )
    parser.add_argument("--run", default=None, help="report name (default: default or smoke)")
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="the run's seed (every stage's dataset, training and draws; the test routes stay "
        "the same): two seeds' reports compare with python -m enead.report.stability",
    )
    parser.add_argument("--reports", default="reports", help="where reports/<run>/ goes")
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error(f"--seed {args.seed}: expected a seed >= 0")
    run_name = args.run or ("smoke" if args.smoke else "default")
    root = Path(args.reports).resolve() / run_name
    stages_to_run = STAGES + (EXTENDED if args.full else ())
    missing = [s.experiment for s in stages_to_run if not stage_built(s)]
    if missing:  # every stage exists; a missing file is a broken install
        raise SystemExit(f"conf/experiment/ lacks {sorted(set(missing))}: reinstall EneAD")
    print(f"EneAD reproduction '{run_name}' -> {root}")
    stages: dict[str, dict] = {}
    started = time.perf_counter()
    for index, stage in enumerate(stages_to_run, start=1):
        print(f"[{index}/{len(stages_to_run)}] {stage.name}: {stage.what} ...", flush=True)
        status, seconds = run_stage(stage, root / stage.name, args.smoke, args.seed)
        print(
            f"[{index}/{len(stages_to_run)}] {stage.name}: {status}"
            + (f" in {seconds:.0f} s" if status == "done" else f" (it ran in {seconds:.0f} s)"),
            flush=True,
        )
        stages[stage.name] = {"status": status, "seconds": seconds, "what": stage.what}
    from enead.report.end_to_end import write_report
    from enead.utils.run import write_json_atomic

    write_json_atomic(root / "stages.json", stages)
    write_report(root, stages)
    print(f"all stages in {time.perf_counter() - started:.0f} s; report: {root / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
