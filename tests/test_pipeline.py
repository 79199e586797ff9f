"""End-to-end pieces: predicted levels switching configurations in the loop, the classifier
as a level source, policy files, the Oracle's exhaustiveness check, framework configs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from enead.decision.env import KEEP, DrivingEnv
from enead.perception.configuration import Configuration

ROUTES = {"count": 10, "duration_s": 8.0}
CHEAP = {"model": "sparsebev", "skip": 4, "interpolation": "linear"}
FULL = {"model": "bevfusion", "skip": 0, "interpolation": "linear"}


class ScriptedLevels:
    """A level source that predicts a fixed sequence (one entry per classification)."""

    def __init__(self, levels: list[int], period_s: float, flops: float = 1e9) -> None:
        self.script, self.period_s, self.flops_each = levels, period_s, flops
        self.levels = 2

    def reset(self, route) -> None:
        self.flops, self.count, self.next_s, self.times = 0.0, 0, -math.inf, []

    def due(self, time_s: float) -> bool:
        return time_s >= self.next_s - 1e-9

    def classify(self, frame) -> int:
        self.times.append(float(frame.time_s[0]))
        level = self.script[min(self.count, len(self.script) - 1)]
        self.count += 1
        self.flops += self.flops_each
        self.next_s = float(frame.time_s[0]) + self.period_s
        return level


def keep() -> dict:
    return {"lane": KEEP, "params": np.zeros((3, 2), dtype=np.float32)}


def drive(env: DrivingEnv, route: int = 0) -> dict:
    env.reset(seed=3, options={"route": route})
    while True:
        _, _, terminated, truncated, info = env.step(keep())
        if terminated or truncated:
            return info["episode"]


def predicted_env(tmp_path, source, levels, **perception) -> DrivingEnv:
    settings = {
        "routes": ROUTES,
        "perception": {"assignment": "predicted", "by_level": [CHEAP, FULL], **perception},
    }
    return DrivingEnv(settings, cache_dir=tmp_path, level_source=source, levels=levels)


@pytest.mark.sumo
def test_predicted_levels_switch_the_configuration_and_count_every_flop(tmp_path, small_levels):
    source = ScriptedLevels([1, 1, 2, 2, 1, 1, 1, 1, 1], period_s=1.0)
    env = predicted_env(tmp_path, source, small_levels(2))
    try:
        episode = drive(env)
        zoo = env.zoo
    finally:
        env.close()
    # one classification per second of the 8-s route, from its first frame
    assert source.count == 9 and np.allclose(np.diff(source.times), 1.0, atol=0.051)
    timeline = episode["level_timeline"]
    assert [entry[1] for entry in timeline] == [1, 2, 1]  # start, up at 2 s, down at 4 s
    assert [entry[2] for entry in timeline] == [CHEAP, FULL, CHEAP]
    assert episode["switches"] == 2
    assert episode["predictions"] == {"1": 7, "2": 2}
    # FLOPs: each detector run of each stretch (a switch starts with a key frame) + classifier
    frames = round(8.0 / 0.05)
    starts = [round((t - timeline[0][0]) / 0.05) for t, *_ in timeline] + [frames + 1]
    detector = 0.0
    for (_, _, knobs), begin, end in zip(timeline, starts, starts[1:], strict=False):
        model = zoo.model(knobs["model"])
        runs = math.ceil((end - begin) / (knobs["skip"] + 1))
        detector += runs * model.cost.gflops_per_run * 1e9
    assert episode["classifier_flops"] == pytest.approx(9e9)
    assert episode["perception_flops"] == pytest.approx(detector + 9e9, rel=0.02)


def _dictionary(path, answers: dict[float, list[dict]]):
    """A tuning dictionary of two levels: {requirement: [level 1's knobs, level 2's]}."""
    import yaml

    instances = [
        {
            "overrides": [f"tune.level={level}"],
            "dictionary": {
                str(r): {f"tune.{k}": v for k, v in by_level[level - 1].items()}
                for r, by_level in answers.items()
            },
        }
        for level in (1, 2)
    ]
    path.write_text(yaml.safe_dump({"instances": instances}))
    return path


@pytest.mark.sumo
def test_requirements_with_one_configuration_map_drive_the_same_episodes(tmp_path, small_levels):
    """The premise of driving each configuration map once (the requirements stage): an
    end-to-end drive reads its requirement only through the dictionary's lookup."""
    from enead.pipeline.requirement_drives import shared_requirements

    other = {"model": "bevfusion_e", "skip": 1, "interpolation": "linear"}
    dictionary = _dictionary(
        tmp_path / "dictionary.yaml",
        {0.69: [CHEAP, FULL], 0.7: [CHEAP, FULL], 0.71: [other, FULL]},
    )
    thresholds = {"A1": 0.69, "A2": 0.7, "A3": 0.71}
    assert shared_requirements(dictionary, thresholds) == {"A2": "A1"}
    episodes = {}
    for name, requirement in thresholds.items():
        source = ScriptedLevels([1, 2, 2, 1, 1, 2, 1, 1, 1], period_s=1.0)
        env = predicted_env(
            tmp_path, source, small_levels(2), dictionary=str(dictionary), requirement=requirement
        )
        try:
            episodes[name] = drive(env)
        finally:
            env.close()
    assert episodes["A1"] == episodes["A2"]
    assert episodes["A1"] != episodes["A3"]  # another configuration drives otherwise


def test_a_shared_requirement_gets_the_driven_ones_metrics_relabelled(tmp_path):
    from enead.pipeline.requirement_drives import write_shared

    driven = {"perception": {"requirement": 0.73}, "test": {"overall": {"ene_p": 0.2}}}
    (tmp_path / "A5").mkdir()
    (tmp_path / "A5" / "metrics.json").write_text(json.dumps(driven))
    thresholds = {"A5": 0.73, "A6": 0.74}
    write_shared(tmp_path, {"A6": "A5"}, thresholds)
    shared = json.loads((tmp_path / "A6" / "metrics.json").read_text())
    assert shared == {**driven, "perception": {"requirement": 0.74}, "drives_of": "A5"}
    with pytest.raises(ValueError, match="not A6's 0.75"):  # a stale folder is refused
        write_shared(tmp_path, {"A7": "A6"}, {"A6": 0.75, "A7": 0.76})


@pytest.mark.sumo
def test_dwell_time_holds_a_configuration_against_rapid_switching(tmp_path, small_levels):
    flapping = [1, 2, 1, 2, 1, 2, 1, 2, 1]
    env = predicted_env(tmp_path, ScriptedLevels(flapping, 1.0), small_levels(2))
    try:
        assert drive(env)["switches"] == 8
    finally:
        env.close()
    held = predicted_env(tmp_path, ScriptedLevels(flapping, 1.0), small_levels(2), min_dwell_s=3.0)
    try:
        timeline = drive(held)["level_timeline"]
    finally:
        held.close()
    times = [t for t, *_ in timeline]
    assert len(times) >= 2 and all(np.diff(times) >= 3.0 - 1e-6)


def test_predicted_assignment_needs_a_matching_level_source(tmp_path, small_levels):
    with pytest.raises(ValueError, match="needs a level source"):
        predicted_env(tmp_path, None, small_levels(2))
    with pytest.raises(ValueError, match="predicts 4 difficulty levels.*dictionary has 2"):
        source = ScriptedLevels([1], 1.0)
        source.levels = 4
        predicted_env(tmp_path, source, small_levels(2))


# -- the classifier as the level source ------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """A Lightning checkpoint of a tiny (untrained) Swin-T classifier of 2 levels."""
    import pytorch_lightning as pl
    from omegaconf import OmegaConf

    from enead.classifier.model import DifficultyClassifier
    from enead.config import config_dir

    encoder = OmegaConf.to_container(
        OmegaConf.load(config_dir() / "classifier/encoder/swin_t.yaml")
    )
    encoder["kwargs"] = {**encoder["kwargs"], **encoder["tiny_kwargs"]}  # the CI-size Swin-T
    module = DifficultyClassifier(
        encoder,
        {"hidden": [16], "dropout": 0.5},
        {"passes": 4, "threshold": 0.02},
        {"lr": 1e-3, "weight_decay": 0.0, "warmup_epochs": 0.0, "label_smoothing": 0.0},
        2,
        (64, 96),
        (0.5, 0.5, 0.5),
        (0.25, 0.25, 0.25),
    )
    path = tmp_path_factory.mktemp("classifier") / "last.ckpt"
    torch.save(
        {
            "state_dict": module.state_dict(),
            "hyper_parameters": dict(module.hparams),
            "pytorch-lightning_version": pl.__version__,
        },
        path,
    )
    return path, module


@pytest.mark.sumo
def test_classifier_source_runs_at_its_rate_and_counts_its_flops(
    tmp_path, tiny_checkpoint, small_levels
):
    from enead.classifier.experiment import flops_per_image
    from enead.pipeline.level_source import ClassifierSourceFactory

    path, module = tiny_checkpoint
    source = ClassifierSourceFactory(str(path), rate_hz=2.0, lane_width_m=3.75, seed=0)()
    assert source.levels == 2 and source.tile_hw == (32, 32)
    env = predicted_env(tmp_path, source, small_levels(2))
    try:
        episode = drive(env)
        again = drive(env)
    finally:
        env.close()
    assert source.count == 17  # 8 s at 2 Hz, from the first frame
    per_image = flops_per_image(module, (64, 96))["total"]
    assert episode["classifier_flops"] == pytest.approx(17 * per_image)
    assert sum(episode["predictions"].values()) == 17
    # the rendered, corrupted images are seeded: the same drive predicts the same levels
    assert episode["predictions"] == again["predictions"]


def test_the_vote_is_the_most_frequent_decision_ties_to_the_harder_level():
    from enead.pipeline.level_source import vote

    assert vote([1, 2, 2]) == 2 and vote([3, 1, 1]) == 1 and vote([4]) == 4
    assert vote([1, 2]) == 2 and vote([3, 1, 2]) == 3  # ties: the harder level


@pytest.mark.sumo
def test_the_source_votes_over_its_window_of_the_routes_decisions(
    tmp_path, tiny_checkpoint, small_levels
):
    """With a window of 3 the level returned is the vote of the last three MC decisions of
    the route (none carried over from the last route)."""
    from enead.pipeline.level_source import ClassifierSourceFactory, vote

    path, _ = tiny_checkpoint
    source = ClassifierSourceFactory(str(path), 2.0, 3.75, 0, vote_window=3)()
    returned = []
    original = source.classify

    def spy(frame):
        returned.append(original(frame))
        return returned[-1]

    source.classify = spy
    env = predicted_env(tmp_path, source, small_levels(2))
    try:
        drive(env)
    finally:
        env.close()
    decisions = source.decisions
    assert len(decisions) == len(returned) == 17
    assert returned == [vote(decisions[max(0, i - 2) : i + 1]) for i in range(17)]


@pytest.mark.sumo
def test_the_loop_threshold_applies_the_rule_to_the_recorded_classifications(
    tmp_path, tiny_checkpoint, small_levels
):
    """The source records each classification's argmax and uncertainty u before the rule;
    its decisions are the paper's rule on them (u > G: the hardest level) with the loop's
    G (``end_to_end.classifier.threshold``), the checkpoint's by default; the episode record
    carries them, and the same drive under another G classifies the same images."""
    from enead.pipeline.level_source import ClassifierSourceFactory

    path, _ = tiny_checkpoint
    drives = {}
    for threshold in (None, 0.0, 1.0):
        source = ClassifierSourceFactory(str(path), 2.0, 3.75, 0, threshold=threshold)()
        env = predicted_env(tmp_path, source, small_levels(2))
        try:
            episode = drive(env)
        finally:
            env.close()
        assert episode["classifications"] == source.classifications
        drives[threshold] = (source.classifications, source.decisions)
    recorded = drives[None][0]
    assert len(recorded) == 17 and all(drives[g][0] == recorded for g in drives)
    for threshold, rule_g in ((None, 0.02), (0.0, 0.0), (1.0, 1.0)):
        expected = [2 if u > rule_g else level for level, u in recorded]
        assert drives[threshold][1] == expected
    assert drives[1.0][1] == [level for level, _ in recorded]  # u <= 0.25 < 1: never uncertain
    assert any(u > 0.0 for _, u in recorded)  # so G = 0 moves them to the hardest level


def test_classifier_source_names_a_missing_checkpoint(tmp_path):
    from enead.pipeline.level_source import ClassifierLevelSource

    with pytest.raises(FileNotFoundError, match="no classifier checkpoint"):
        ClassifierLevelSource(tmp_path / "none.ckpt", 1.0, 3.75, 0)
    garbage = tmp_path / "garbage.ckpt"
    garbage.write_bytes(b"\x80\x04not a checkpoint at all")
    with pytest.raises(ValueError, match=r"garbage.ckpt is not a classifier checkpoint"):
        ClassifierLevelSource(garbage, 1.0, 3.75, 0)


# -- policy files ---------------------------------------------------------------------------
def test_a_policy_file_acts_like_the_module_it_came_from(tmp_path):
    from enead.decision.module import DecisionModule, load_policy

    module = DecisionModule(
        {"name": "enead", "target_penalty": 0.4},
        25,
        3,
        2,
        total_frames=0,
        frames_per_batch=1,
        updates_per_frame=0.0,
        warmup_frames=0,
        learn_start=1,
    )
    torch.nn.init.normal_(next(module.acting.agent.parameters()))  # not the initial weights
    path = tmp_path / "policy.pt"
    module.export_policy(path)
    policy = load_policy(path)
    observation = torch.randn(8, 25)
    mask = torch.ones(8, 3, dtype=torch.int8)
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        expected = module.acting.agent.eval()(observation, mask)
        got = policy(observation, mask)
    assert torch.equal(expected[0], got[0]) and torch.allclose(expected[1], got[1])
    # greedy whatever the caller's exploration type: one observation, one action (the module
    # explores by default, and a loaded policy did: 3 lanes in 200 calls)
    one, allowed = torch.randn(1, 25), torch.ones(1, 3, dtype=torch.int8)
    actions = [policy(one, allowed) for _ in range(200)]
    assert len({int(a[0]) for a in actions}) == 1
    assert all(torch.equal(a[1], actions[0][1]) for a in actions)
    with pytest.raises(FileNotFoundError, match="no policy file"):
        load_policy(tmp_path / "missing.pt")
    (tmp_path / "bad.pt").write_bytes(b"not a policy")
    with pytest.raises(ValueError, match="not an EneAD policy file"):
        load_policy(tmp_path / "bad.pt")


def test_the_rule_agents_policy_file_keeps_its_driver_scales_and_old_files_load(tmp_path):
    """The rule agent's policy file carries the rule driver's sensor range and acceleration
    scale (they are not constructor arguments of the agent any more); a file written before
    (the scales among the hparams, e.g. a recorded run's) loads and acts the same."""
    from enead.decision.agents.rule import RuleDriver, RuleSettings
    from enead.decision.module import POLICY_HPARAMS, DecisionModule, load_policy

    rule = RuleDriver(RuleSettings(), range_m=50.0, accel_scale_mps2=3.0)
    sizes = dict(total_frames=0, frames_per_batch=1, updates_per_frame=0.0, learn_start=1)
    module = DecisionModule({"name": "rule"}, 25, 3, 2, warmup_frames=0, rule_driver=rule, **sizes)
    path = tmp_path / "policy.pt"
    module.export_policy(path)
    saved = torch.load(path, weights_only=False)
    assert saved["rule_driver"] == {"range_m": 50.0, "accel_scale_mps2": 3.0}
    legacy = tmp_path / "legacy.pt"
    hparams = {**saved.pop("rule_driver"), **saved["hparams"]}
    torch.save({**saved, "hparams": hparams}, legacy)
    observation = torch.zeros(1, 25)
    observation[0, 0] = 0.8  # speed, normalised: the ego well below the limit, a free road
    mask = torch.ones(1, 3, dtype=torch.int8)
    expected = rule(observation, mask)
    for file in (path, legacy):
        policy = load_policy(file)
        got = policy(observation, mask)
        assert int(got[0]) == int(expected[0]) and torch.allclose(got[1], expected[1])
        assert policy.policy.range_m == 50.0 and policy.policy.accel_scale == 3.0
    assert set(saved["hparams"]) <= set(POLICY_HPARAMS)


# -- the Oracle's dictionary ----------------------------------------------------------------
def test_the_oracle_accepts_only_a_whole_space_dictionary(tmp_path):
    from enead.tuning.dictionary import check_exhaustive

    dictionary = tmp_path / "dictionary.yaml"
    dictionary.write_text("instances: []\n")
    with pytest.raises(FileNotFoundError, match="metrics.json is missing"):
        check_exhaustive(dictionary)
    summary = {
        "instances": [
            {"overrides": ["tune.level=1"], "evaluations": 4, "space_size": 4},
            {"overrides": ["tune.level=2"], "evaluations": 3, "space_size": 4},
        ]
    }
    (tmp_path / "metrics.json").write_text(json.dumps(summary))
    with pytest.raises(ValueError, match=r"tune.level=2.*evaluated 3 of 4"):
        check_exhaustive(dictionary)
    summary["instances"][1]["evaluations"] = 4
    (tmp_path / "metrics.json").write_text(json.dumps(summary))
    check_exhaustive(dictionary)


# -- frameworks -----------------------------------------------------------------------------
PAPER_BASELINES = {  # the frameworks: perception model at full rate, policy
    "auto": ("bevfusion", "rpdqn"),
    "sparse": ("sparsebev", "rpdqn"),
    "quantize": ("bevfusion_fp16", "rpdqn"),
    "distill": ("distillbev", "rpdqn"),
    "ecofusion": ("ecofusion", "rpdqn"),
}


@pytest.mark.parametrize(
    "name", ["auto", "sparse", "quantize", "distill", "ecofusion", "enead", "oracle"]
)
def test_every_framework_composes_into_valid_settings(compose_cfg, name):
    from omegaconf import OmegaConf

    from enead.config import validate_node
    from enead.perception.zoo import PerceptionConfig
    from enead.pipeline.experiment import Settings, framework_env

    cfg = compose_cfg("+experiment=end_to_end", f"framework={name}")
    OmegaConf.resolve(cfg)
    settings = validate_node(cfg.end_to_end, Settings, "end_to_end")
    env = framework_env(settings)
    assert settings.framework.name == name
    assert env.perception.dataset.count == 640  # the scenarios stage's dataset: its levels
    zoo = validate_node(cfg.perception, PerceptionConfig, "perception")
    if name in PAPER_BASELINES:
        model, policy = PAPER_BASELINES[name]
        assert env.perception.assignment == "draw" and settings.framework.policy == policy
        (configuration,) = env.perception.configurations
        assert Configuration.from_knobs(dict(configuration), zoo) == Configuration(
            model, 0, "linear"
        )
    else:
        assert settings.framework.policy == "enead"
        expected = {"enead": "predicted", "oracle": "level"}[name]
        assert env.perception.assignment == expected
        assert settings.framework.exhaustive == (name == "oracle")
    # the same routes as the decision experiment's (its test routes are the policies' unseen ones)
    decision = compose_cfg("+experiment=decision")
    assert OmegaConf.to_container(decision.decision.env.routes) == OmegaConf.to_container(
        cfg.end_to_end.env.routes
    )


def test_in_loop_accuracy_counts_classifications_against_true_levels():
    from enead.pipeline.experiment import in_loop_accuracy

    episodes = [
        {"level": 1, "predictions": {"1": 6, "2": 2}, "switches": 2, "distance_km": 0.5},
        {"level": 2, "predictions": {"2": 1, "1": 1}, "switches": 1, "distance_km": 0.25},
        {"level": 1, "predictions": {}, "switches": 0, "distance_km": 0.5},
    ]
    result = in_loop_accuracy(episodes)
    assert result["classifications"] == 10 and result["accuracy"] == pytest.approx(0.7)
    assert result["per_true_level"] == {"1": 0.75, "2": 0.5}
    # safe: at or above the true level (level 1: all 8; level 2: the one "2")
    assert result["safe_rate"] == pytest.approx(0.9)
    assert result["safe_rate_per_true_level"] == {"1": 1.0, "2": 0.5}
    assert result["switches_per_km_per_true_level"] == {"1": 2.0, "2": 4.0}
    assert in_loop_accuracy([{"level": 1, "predictions": {}}]) is None


def test_the_framework_list_is_the_framework_config_group():
    from enead.config import config_dir
    from enead.pipeline import FRAMEWORKS

    assert sorted(FRAMEWORKS) == sorted(p.stem for p in (config_dir() / "framework").glob("*.yaml"))
    assert FRAMEWORKS[-2:] == ("enead", "oracle")  # EneAD and its Oracle after the baselines


def test_a_framework_drives_under_the_shield_checks_it_names(compose_cfg):
    """end_to_end.framework.shield: [] is the bare policy (the paper's frameworks); a list of
    checks wraps it in the shield with exactly those checks on; an unknown check is refused
    at set-up, naming the key and the allowed checks."""
    from types import SimpleNamespace

    from omegaconf import OmegaConf

    from enead.config import ConfigError, validate_node
    from enead.decision.agents.rule import RuleDriver
    from enead.decision.agents.shield import Shielded
    from enead.pipeline.experiment import Settings, acting_policy
    from enead.world.config import WorldConfig

    def settings(*overrides):
        cfg = compose_cfg("+experiment=end_to_end", "framework=enead", *overrides)
        OmegaConf.resolve(cfg)
        return cfg, validate_node(cfg.end_to_end, Settings, "end_to_end")

    cfg, plain = settings("end_to_end.framework.policy=rule")
    world = validate_node(cfg.world, WorldConfig, "world")
    context = SimpleNamespace(shared={"world": world})
    assert plain.framework.shield == [] and isinstance(acting_policy(plain, context), RuleDriver)
    _, lane_only = settings(
        "end_to_end.framework.policy=rule", "end_to_end.framework.shield=[lane_change]"
    )
    shielded = acting_policy(lane_only, context)
    assert isinstance(shielded, Shielded) and isinstance(shielded.policy, RuleDriver)
    assert shielded.settings.lane_change and not shielded.settings.longitudinal
    assert shielded.range_m == world.sensor.range_m
    with pytest.raises(ConfigError, match=r"framework.shield: \['brakes'\] not a check"):
        settings("end_to_end.framework.shield=[brakes]")


def _scene(route) -> tuple:
    """What makes a route's traffic and images: its SUMO seed, road, density and weather."""
    return (
        route.seed,
        route.lanes,
        route.speed_limit_mps,
        route.density_veh_per_km_lane,
        route.condition,
        route.severity,
    )


def test_the_test_routes_at_scale_are_no_scene_of_any_training_set(compose_cfg):
    """env=test_at_scale (reproduce --full's end_to_end_at_scale): 300 test routes of 2 min,
    none of them a scene of the scenario dataset (the classifier's images, the tuner's
    instances) of a run at seed 0, 1 or 2, or of the decision stage's training routes. The
    paper env's test routes are dataset scenes of a seed-0 run (route_seed 0 draws the
    dataset's own scenes): that is what it avoids."""
    from omegaconf import OmegaConf

    from enead.config import validate_node
    from enead.pipeline.experiment import Settings, framework_env
    from enead.train import apply_ci_sizes
    from enead.world.config import WorldConfig
    from enead.world.scenario import draw_scenarios

    def env_of(*overrides):
        overrides = ("+experiment=end_to_end", "framework=enead", *overrides)
        cfg = compose_cfg(*overrides)
        apply_ci_sizes(cfg, "end_to_end", overrides)  # as enead.train does at start-up
        OmegaConf.resolve(cfg)
        settings = validate_node(cfg.end_to_end, Settings, "end_to_end")
        return framework_env(settings), validate_node(cfg.world, WorldConfig, "world"), settings

    paper, world, _ = env_of()
    at_scale, _, settings = env_of("env@end_to_end.env=test_at_scale", "end_to_end.repeats=1")
    dataset = {  # the dataset of a run at seed 0, 1 or 2 (the run's seed draws it)
        _scene(s)
        for seed in (0, 1, 2)
        for s in draw_scenarios(world, paper.perception.dataset, seed)
    }
    paper_routes = draw_scenarios(world, paper.routes, paper.route_seed)
    training = {_scene(r) for r in paper_routes if r.split == "train"}
    test = [
        r for r in draw_scenarios(world, at_scale.routes, at_scale.route_seed) if r.split == "test"
    ]
    assert len(test) == 300 and {r.duration_s for r in test} == {120.0}
    assert settings.repeats == 1
    assert not {_scene(r) for r in test} & (dataset | training)
    seed_0 = {_scene(s) for s in draw_scenarios(world, paper.perception.dataset, 0)}
    assert {_scene(r) for r in paper_routes if r.split == "test"} <= seed_0
    # under +smoke=ci the stage drives the CI's routes (2 test routes of 8 s)
    smoke, _, _ = env_of("env@end_to_end.env=test_at_scale", "+smoke=ci")
    smoke_test = [
        r for r in draw_scenarios(world, smoke.routes, smoke.route_seed) if r.split == "test"
    ]
    assert len(smoke_test) == 2 and {r.duration_s for r in smoke_test} == {8.0}
    # env=requirements_at_scale (reproduce --full's requirements_at_scale): 50 such routes
    requirements, _, _ = env_of("env@end_to_end.env=requirements_at_scale")
    per_requirement = [
        r
        for r in draw_scenarios(world, requirements.routes, requirements.route_seed)
        if r.split == "test"
    ]
    assert len(per_requirement) == 50 and {r.duration_s for r in per_requirement} == {120.0}
    assert {r.density_band for r in per_requirement} == {"low", "medium", "high"}
    assert not {_scene(r) for r in per_requirement} & (dataset | training)
