"""The enead_bo Hydra sweeper on a toy app: discovery, results, resume, failures, bad config."""

from __future__ import annotations

import json

import pytest
import yaml

from .conftest import REPO, run_cli

APP = str(REPO / "tests" / "apps" / "toy_tune.py")


def sweep(tmp_path, *overrides, name="sweep"):
    folder = tmp_path / name
    done = run_cli(APP, "-m", f"hydra.sweep.dir={folder}", *overrides, timeout=300)
    return folder, done


def test_hydra_discovers_the_sweeper():
    done = run_cli("-m", "enead.train", "--info", "plugins")
    assert done.returncode == 0, done.stderr
    assert "EneadBOSweeper" in done.stdout


def test_results_resume_and_unique_jobs(tmp_path):
    folder, done = sweep(tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    output = done.stdout + done.stderr
    assert "tuning: 1 / 16 evaluations (6 %)" in output  # k of N, each with an ETA
    assert "tuning: 16 / 16 evaluations (100 %)" in output and "ETA " in output
    assert "resuming the sweep" not in output
    results = yaml.safe_load((folder / "optimization_results.yaml").read_text())
    assert [len(i["history"]) for i in results["instances"]] == [8, 8]
    jobs = [h["job"] for i in results["instances"] for h in i["history"]]
    assert jobs == list(range(16))
    assert sorted(int(p.name) for p in folder.iterdir() if p.name.isdigit()) == jobs
    first = results["instances"][0]["history"]
    assert [h["params"] for h in first[:2]] == [
        {"model": "small", "skip": 5},
        {"model": "large", "skip": 0},
    ]  # the anchors first
    dictionary = yaml.safe_load((folder / "dictionary.yaml").read_text())
    assert [i["overrides"] for i in dictionary["instances"]] == [["level=1"], ["level=2"]]
    assert set(dictionary["instances"][0]["dictionary"]) == {"0.6", "0.65", "0.7", "0.74"}
    # Pareto set: no member dominated by another evaluation of its instance.
    for instance in results["instances"]:
        for p in instance["pareto"]:
            for h in instance["history"]:
                better = (
                    h["values"]["flops"] <= p["values"]["flops"]
                    and h["values"]["nds"] >= p["values"]["nds"]
                )
                strictly = (
                    h["values"]["flops"] < p["values"]["flops"]
                    or h["values"]["nds"] > p["values"]["nds"]
                )
                assert not (better and strictly)

    # Cut the journal after 5 evaluations (a kill) and rerun: the same results, no job repeated.
    journal = folder / "journal.jsonl"
    lines = journal.read_text().splitlines()
    journal.write_text("\n".join(lines[:5]) + "\n" + lines[5][:10])  # the 6th line cut mid-way
    again, done = sweep(tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "resuming the sweep: 5 evaluations replayed from" in done.stdout + done.stderr
    assert "tuning: 6 / 16 evaluations" in done.stdout + done.stderr  # goes on from the 5
    resumed = yaml.safe_load((again / "optimization_results.yaml").read_text())
    assert resumed["instances"][0]["dictionary"] == results["instances"][0]["dictionary"]
    assert [h["params"] for i in resumed["instances"] for h in i["history"]] == [
        h["params"] for i in results["instances"] for h in i["history"]
    ]
    entries = [
        json.loads(line)
        for line in journal.read_text().splitlines()
        if line.startswith("{") and line.endswith("}")
    ]
    assert len(entries) == 16 and len({e["job"] for e in entries}) == 16
    # A finished sweep rerun launches nothing.
    _, done = sweep(tmp_path)
    assert done.returncode == 0 and "Launching" not in done.stdout + done.stderr


def test_failed_and_nan_evaluations_are_recorded_and_the_sweep_goes_on(tmp_path):
    folder, done = sweep(
        tmp_path,
        "fail_skip=2",
        "nan_skip=1",
        "hydra.sweeper.max_evals=18",
        "hydra.sweeper.instances=[['level=1']]",
        "hydra.sweeper.max_failure_rate=0.5",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    history = yaml.safe_load((folder / "optimization_results.yaml").read_text())["instances"][0][
        "history"
    ]
    failed = [h for h in history if h["status"] == "failed"]
    assert len(history) == 18 and len(failed) == 6  # skip 1 and skip 2 of each model
    assert any("objective 'nds' = nan is not finite" in h["error"] for h in failed)
    assert any("crashes this toy" in h["error"] for h in failed)


def test_too_many_failures_stop_with_a_message(tmp_path):
    _, done = sweep(
        tmp_path,
        "fail_skip=2",
        "nan_skip=1",
        "hydra.sweeper.max_evals=18",
        "hydra.sweeper.instances=[['level=1']]",
        "hydra.sweeper.max_failure_rate=0.1",
    )
    assert done.returncode != 0
    assert "more than max_failure_rate = 0.1" in done.stderr


@pytest.mark.parametrize(
    "override, message",
    [
        ("hydra.sweeper.method=annealing", "method = 'annealing'; allowed"),
        ("hydra.sweeper.params.skip='interval(0,5)'", "continuous intervals are not supported"),
        ("+hydra.sweeper.requirements.map=[0.5]", "requirements.map: not an objective"),
        ("hydra.sweeper.anchors=[['model=tiny'],['model=large','skip=0']]", "outside the space"),
        ("hydra.sweeper.fallback=cheapest", "fallback = 'cheapest'; allowed"),
        ("hydra.sweeper.meta_uncertainty=wide", "meta_uncertainty = 'wide'; allowed"),
        ("hydra.sweeper.acquisition=ucb", "acquisition = 'ucb'; allowed"),
        ("hydra.sweeper.known_cost=toy_tune.no_such", "known_cost = 'toy_tune.no_such'"),
        (
            ("hydra.sweeper.acquisition=requirements", "hydra.sweeper.requirements.nds=[]"),
            "give hydra.sweeper.requirements.<quality objective>",
        ),
    ],
)
def test_bad_config_is_a_clear_error_at_setup(tmp_path, override, message):
    folder, done = sweep(tmp_path, *([override] if isinstance(override, str) else override))
    assert done.returncode != 0
    assert message in done.stderr
    assert not (folder / "journal.jsonl").exists()


def test_cost_estimate_finds_the_anchors(tmp_path):
    folder, done = sweep(
        tmp_path,
        "hydra.sweeper.anchors=null",
        "hydra.sweeper.cost_estimate=toy_tune.cost_estimate",
        "hydra.sweeper.max_evals=2",
        "hydra.sweeper.instances=[['level=1']]",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    history = yaml.safe_load((folder / "optimization_results.yaml").read_text())["instances"][0][
        "history"
    ]
    assert [h["params"] for h in history] == [
        {"model": "small", "skip": 5},
        {"model": "large", "skip": 0},
    ]


def test_known_cost_is_every_configurations_cost_and_reaches_the_results(tmp_path, monkeypatch):
    """hydra.sweeper.known_cost: the function's value for every configuration of the space
    (here the toy's own cost, its flops objective exactly); a non-finite value is refused by
    name; a bo sweep given it runs and records it."""
    from enead.tuning.engine import TuningError
    from enead.tuning.sweep import SweepSettings

    monkeypatch.syspath_prepend(str(REPO / "tests" / "apps"))
    toy = _toy_module()
    base = {
        "params": {"model": "choice(small, medium, large)", "skip": "range(0, 6)"},
        "objectives": {"flops": "minimize", "nds": "maximize"},
        "anchors": [["model=small", "skip=5"], ["model=large", "skip=0"]],
    }
    settings = SweepSettings.of({**base, "known_cost": "toy_tune.cost_estimate"})
    want = [
        toy.objectives(c["model"], c["skip"], 1)["flops"] for c in settings.space.configurations()
    ]
    assert list(settings.known_costs) == want
    assert SweepSettings.of(base).known_costs is None  # modelled: the paper's form
    monkeypatch.setattr(toy, "cost_estimate", lambda params, config: float("nan"), raising=True)
    import sys

    monkeypatch.setitem(sys.modules, "toy_tune", toy)
    with pytest.raises(TuningError, match=r"known_cost = 'toy_tune.cost_estimate': not finite"):
        SweepSettings.of({**base, "known_cost": "toy_tune.cost_estimate"})
    folder, done = sweep(
        tmp_path,
        "hydra.sweeper.known_cost=toy_tune.cost_estimate",
        "hydra.sweeper.max_evals=5",
        "hydra.sweeper.instances=[['level=1']]",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    results = yaml.safe_load((folder / "optimization_results.yaml").read_text())
    assert results["known_cost"] == "toy_tune.cost_estimate"
    assert len(results["instances"][0]["history"]) == 5


def test_tune_experiment_searches_the_paper_knob_space():
    """conf/experiment/tune.yaml's sweeper params list exactly conf/knobs/paper.yaml's values."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    tune = yaml.safe_load((REPO / "conf" / "experiment" / "tune.yaml").read_text())
    knobs = yaml.safe_load((REPO / "conf" / "knobs" / "paper.yaml").read_text())["knobs"]
    parser = OverridesParser.create()
    params = tune["hydra"]["sweeper"]["params"]
    assert {key.removeprefix("tune.") for key in params} == set(knobs)
    for key, text in params.items():
        values = list(parser.parse_override(f"{key}={text}").sweep_iterator())
        assert values == knobs[key.removeprefix("tune.")], key


@pytest.mark.parametrize(
    "method",
    ["heuristic", "rl", "random", "exhaustive", "bo-rank", "bo-own-data", "bo-requirements"],
)
def test_every_method_runs_through_the_sweeper(tmp_path, method):
    if method == "bo-rank":  # bo with the ranking-weighted meta prior on the second instance
        chosen = ["hydra.sweeper.method=bo", "hydra.sweeper.meta_weighting=rank"]
    elif method == "bo-own-data":  # the meta prior with the own data's spread as a floor
        chosen = ["hydra.sweeper.method=bo", "hydra.sweeper.meta_uncertainty=own_data"]
    elif method == "bo-requirements":  # the requirement-aware acquisition (#26 item 2)
        chosen = ["hydra.sweeper.method=bo", "hydra.sweeper.acquisition=requirements"]
    else:
        chosen = [f"hydra.sweeper.method={method}"]
    folder, done = sweep(tmp_path, *chosen, "hydra.sweeper.max_evals=5")
    assert done.returncode == 0, done.stderr[-3000:]
    results = yaml.safe_load((folder / "optimization_results.yaml").read_text())
    assert len(results["instances"]) == 2
    if method == "bo-own-data":
        assert results["meta_uncertainty"] == "own_data"
    if method == "bo-requirements":
        assert results["acquisition"] == "requirements"
    for instance in results["instances"]:
        params = [tuple(h["params"].values()) for h in instance["history"]]
        assert len(params) == len(set(params)) == 5
        assert params[:2] == [("small", 5), ("large", 0)]  # every method starts from the anchors


def test_batches_run_in_parallel_with_joblib(tmp_path):
    folder, done = sweep(
        tmp_path,
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "hydra.sweeper.batch_size=2",
        "hydra.sweeper.max_evals=6",
        "hydra.sweeper.instances=[['level=1']]",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert (done.stdout + done.stderr).count("is launching 2 jobs") == 3  # anchors, then 2 x 2
    history = yaml.safe_load((folder / "optimization_results.yaml").read_text())["instances"][0][
        "history"
    ]
    assert [h["job"] for h in history] == list(range(6))
    assert sorted(int(p.name) for p in folder.iterdir() if p.name.isdigit()) == list(range(6))
    assert len({tuple(h["params"].values()) for h in history}) == 6


def test_batches_and_resume_with_the_submitit_launcher(tmp_path):
    """The launcher docs/end_to_end.md names for SLURM, run by submitit's local executor (the
    same Hydra launcher code, a job per process): batches of 2, then the same command with
    a larger budget resumes from the journal and launches only the new configurations."""
    common = [
        "hydra/launcher=submitit_local",
        "hydra.sweeper.batch_size=2",
        "hydra.sweeper.instances=[['level=1']]",
    ]
    folder, done = sweep(tmp_path, *common, "hydra.sweeper.max_evals=6")
    assert done.returncode == 0, done.stderr[-3000:]
    assert (done.stdout + done.stderr).count("Submitit 'local' sweep output dir") == 3
    folder, again = sweep(tmp_path, *common, "hydra.sweeper.max_evals=8")
    assert again.returncode == 0, again.stderr[-3000:]
    log = again.stdout + again.stderr
    assert (
        log.count("Submitit 'local' sweep output dir") == 1 and "#6 :" in log and "#5 :" not in log
    )
    history = yaml.safe_load((folder / "optimization_results.yaml").read_text())["instances"][0][
        "history"
    ]
    assert [h["job"] for h in history] == list(range(8))
    assert len({tuple(h["params"].values()) for h in history}) == 8
    assert all((folder / str(job) / ".hydra").is_dir() for job in range(8))


def test_results_are_written_after_each_instance(tmp_path):
    # In the second instance the low anchor (small, skip 5) fails, which stops the sweep
    # (no normalisation without both anchors); the first instance's results are on disk.
    folder, done = sweep(
        tmp_path,
        "hydra.sweeper.instances=[['level=1'],['level=2','fail_skip=5']]",
        "hydra.sweeper.max_evals=4",
    )
    assert done.returncode != 0 and "anchor configuration" in done.stderr
    results = yaml.safe_load((folder / "optimization_results.yaml").read_text())
    assert [i["overrides"] for i in results["instances"]] == [["level=1"]]
    assert len(results["instances"][0]["history"]) == 4


def test_the_fallback_for_unmet_requirements_and_rederiving_a_dictionary(tmp_path):
    """NDS 0.8 is out of reach (the toy's best is 0.76): most_accurate answers the best
    configuration evaluated; a finished sweep's dictionary re-derived from its results under
    either rule, nothing rerun, equals what the sweeper itself writes under that rule. Each
    answer's margin and the standard error the task reported for it are recorded."""
    from enead.tuning.dictionary import main, rederive, tuned_answers

    toy = _toy_objectives()
    sem = _toy_module().nds_sem
    common = [
        "report_sem=true",
        "hydra.sweeper.method=exhaustive",
        "hydra.sweeper.max_evals=18",
        "hydra.sweeper.instances=[['level=2']]",
        "hydra.sweeper.requirements.nds=[0.6,0.8]",
        # the highest-computation anchor made a less accurate one, so the two rules differ
        "hydra.sweeper.anchors=[['model=small','skip=5'],['model=medium','skip=0']]",
    ]
    answers = {}
    for rule in ("most_accurate", "highest_cost"):
        folder, done = sweep(tmp_path, *common, f"hydra.sweeper.fallback={rule}", name=rule)
        assert done.returncode == 0, done.stderr[-3000:]
        written = yaml.safe_load((folder / "dictionary.yaml").read_text())["instances"][0]
        answers[rule] = written["dictionary"]
        for other in ("most_accurate", "highest_cost"):
            again = rederive(folder / "optimization_results.yaml", other)["instances"][0]
            if other == rule:
                assert again["dictionary"] == written["dictionary"]
    # the independent reference: the toy's own objectives over its whole space
    space = [(m, s) for m in ("small", "medium", "large") for s in range(6)]
    cheapest = min(
        (c for c in space if toy(*c, 2)["nds"] >= 0.6), key=lambda c: toy(*c, 2)["flops"]
    )
    best = max(space, key=lambda c: (toy(*c, 2)["nds"], -toy(*c, 2)["flops"]))
    assert best == ("large", 0)
    for rule, unmet in (("most_accurate", best), ("highest_cost", ("medium", 0))):
        got = {t: (p["model"], p["skip"]) for t, p in answers[rule].items()}
        assert got == {"0.6": cheapest, "0.8": unmet}, rule
        # each answer's margin over its requirement, from the toy's own NDS: written by the
        # sweeper and by the re-derivation alike (negative where the answer is a fallback)
        want = {"0.6": toy(*cheapest, 2)["nds"] - 0.6, "0.8": toy(*unmet, 2)["nds"] - 0.8}
        results = yaml.safe_load((tmp_path / rule / "optimization_results.yaml").read_text())
        again = rederive(tmp_path / rule / "optimization_results.yaml", rule)["instances"][0]
        for margins in (results["instances"][0]["margins"], again["margins"]):
            assert margins == pytest.approx(want), rule
        want_sems = {"0.6": sem(*cheapest), "0.8": sem(*unmet)}
        for sems in (results["instances"][0]["sems"], again["sems"]):
            assert sems == pytest.approx(want_sems), rule
    # the command line writes the re-derived file; a missing file is named
    out = tmp_path / "again" / "dictionary.yaml"
    results = tmp_path / "highest_cost" / "optimization_results.yaml"
    # what the report reads: the answer at a requirement with the accuracy measured for it
    (answer,) = tuned_answers(results, 0.6).values()
    assert answer["configuration"] == {"model": cheapest[0], "skip": cheapest[1]}
    assert answer["accuracy"] == pytest.approx(toy(*cheapest, 2)["nds"])
    assert list(tuned_answers(results, 0.8)) == [2]
    assert main([str(results), "--fallback", "most_accurate", "--out", str(out)]) == 0
    assert yaml.safe_load(out.read_text())["instances"][0]["dictionary"] == answers["most_accurate"]
    (tmp_path / "plain").write_text("")  # the mode open() gives (the file was 0600)
    assert out.stat().st_mode & 0o777 == (tmp_path / "plain").stat().st_mode & 0o777
    with pytest.raises(SystemExit):
        main([str(tmp_path / "nope.yaml"), "--fallback", "most_accurate", "--out", str(out)])


def _toy_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("toy_tune", APP)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _toy_objectives():
    return _toy_module().objectives
