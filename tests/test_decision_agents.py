"""The agents as LightningModules: generic on parameterized-action envs, learning, resuming."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
import pytorch_lightning as pl
import torch
from gymnasium import spaces
from tensordict import TensorDict

from enead.decision.agents.rule import RuleDriver, RuleSettings
from enead.decision.module import DecisionModule, NonFiniteError
from enead.decision.tasks import ParamTarget
from enead.decision.wrappers import check_spaces, prepare, process_collector, to_torchrl

ONE_PARAMETER = {"exploration": {"noise_start": [0.3], "noise_end": [0.05]}}


def toy_module(agent: dict, **overrides) -> DecisionModule:
    """A DecisionModule for ParamTarget's shapes (2 observations, K = 2, P = 1)."""
    sizes = {
        "total_frames": 10,
        "frames_per_batch": 50,
        "updates_per_frame": 1.0,
        "warmup_frames": 0,
        "learn_start": 1,
    }
    return DecisionModule({**ONE_PARAMETER, **agent}, 2, 2, 1, **{**sizes, **overrides})


def fit(module: DecisionModule, root=None) -> DecisionModule:
    pl.Trainer(
        max_epochs=1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        default_root_dir=root,
    ).fit(module)
    return module


def train(
    agent: dict, frames: int, tmp_path=None, seed: int = 0, warmup: int = 0
) -> DecisionModule:
    from torchrl.collectors import Collector

    pl.seed_everything(seed, verbose=False)

    def make_collector(policy):
        env = to_torchrl(ParamTarget())
        env.set_seed(seed)
        return Collector(env, policy, frames_per_batch=50)

    module = toy_module(
        {
            "exploration": {"anneal_frames": frames // 2, **ONE_PARAMETER["exploration"]},
            "batch_size": 64,
            **agent,
        },
        total_frames=frames,
        warmup_frames=warmup,
        learn_start=200,
        make_collector=make_collector,
    )
    return fit(module, tmp_path)


def greedy_return(module: DecisionModule, episodes: int = 300) -> float:
    env = prepare(ParamTarget())
    total = 0.0
    for episode in range(episodes):
        observation, _ = env.reset(seed=10_000 + episode)
        lane, params = module.act(observation["observation"], observation["action_mask"])
        total += env.step({"lane": lane, "params": params})[1]
    return total / episodes


def test_the_spaces_are_checked_with_a_clear_message():
    class TupleEnv(ParamTarget):
        def __init__(self):
            super().__init__()
            self.action_space = spaces.Tuple(
                (spaces.Discrete(2), spaces.Box(-1, 1, (2, 1), np.float32))
            )

    with pytest.raises(ValueError, match=r"Dict\(lane=Discrete\(K\)"):
        check_spaces(TupleEnv())
    assert check_spaces(ParamTarget()) == (2, 2, 1)


@pytest.mark.parametrize(
    ("agent", "floor", "frames"),
    [
        # EneAD's greedy return: 0.991 after 2,000 frames, 0.994 after 4,000 (dev-2c, 2026-12-18)
        ({"name": "enead", "target_penalty": 0.4}, 0.9, 2000),
        pytest.param({"name": "pdqn"}, 0.9, 4000, marks=pytest.mark.slow),
        pytest.param({"name": "pddpg"}, 0.8, 4000, marks=pytest.mark.slow),
    ],
)
def test_agents_learn_a_second_parameterized_task(agent, floor, frames):
    random = np.mean(
        [
            (1 - (np.random.uniform(-1, 1) - np.random.uniform(-1, 1)) ** 2) * 0.5 - 0.25
            for _ in range(2000)
        ]
    )
    module = train(agent, frames=frames)
    achieved = greedy_return(module)
    assert achieved > floor > random + 0.5, (achieved, random)


def test_a_foreign_env_warms_up_on_random_actions_and_then_learns():
    """On an env the rule driver cannot read, the warm-up is uniformly random (before, any
    warm-up above 0 failed: "cannot reshape array of size 2 into shape (6,3)"), and the
    agent trains on after it (that it learns the task is the test above); asking for the
    rule driver there is refused by name."""
    module = train({"name": "enead", "target_penalty": 0.4}, frames=400, warmup=300)
    assert type(module.acting.rule).__name__ == "RandomPolicy"
    assert module.frames >= 400 and module.updates > 0  # it learns on after the warm-up
    with pytest.raises(ValueError, match=r"decision.agent.warmup: the rule driver .* none"):
        toy_module({"name": "enead", "warmup": "rule"}, warmup_frames=10)
    driving_rule = RuleDriver(RuleSettings(), range_m=50.0, accel_scale_mps2=3.0)
    with pytest.raises(ValueError, match=r"decision.agent.warmup: the rule driver reads"):
        toy_module({"name": "enead", "warmup": "rule"}, warmup_frames=10, rule_driver=driving_rule)


def test_the_agent_takes_its_rule_driver_from_the_env_and_no_driving_scales():
    """The constructor has no driving arguments: the driving experiment builds the rule
    driver (its sensor range and acceleration scale) and the agent warms up with that very
    object; `auto` on the driving env is the rule driver, random without one."""
    import inspect

    from enead.decision.module import DecisionModule

    names = set(inspect.signature(DecisionModule.__init__).parameters)
    assert not names & {"range_m", "accel_scale_mps2"}
    rule = RuleDriver(RuleSettings(), range_m=60.0, accel_scale_mps2=2.0)
    sizes = dict(total_frames=0, frames_per_batch=1, updates_per_frame=0.0, learn_start=1)
    module = DecisionModule(
        {"name": "enead"}, 25, 3, 2, warmup_frames=10, rule_driver=rule, **sizes
    )
    assert module.acting.rule is rule
    module = DecisionModule({"name": "enead"}, 25, 3, 2, warmup_frames=10, **sizes)
    assert type(module.acting.rule).__name__ == "RandomPolicy"


def test_transitions_carry_the_next_executed_parameters_across_batches():
    module = toy_module({"name": "enead", "target_penalty": 0.4}, frames_per_batch=3)

    def chunk(first: int, done_at: set[int]) -> TensorDict:
        n = 3
        steps = torch.arange(first, first + n, dtype=torch.float32)
        done = torch.tensor([[i in done_at] for i in range(first, first + n)])
        return TensorDict(
            {
                "observation": steps[:, None].repeat(1, 2),
                "action_mask": torch.ones(n, 2, dtype=torch.int8),
                "lane": torch.zeros(n, dtype=torch.long),
                "params": steps[:, None, None].repeat(1, 2, 1),
                "next": {
                    "observation": steps[:, None].repeat(1, 2) + 1,
                    "action_mask": torch.ones(n, 2, dtype=torch.int8),
                    "reward": torch.zeros(n, 1),
                    "done": done,
                    "terminated": done,
                    "executed_params": -steps[:, None, None].repeat(1, 2, 1),
                },
            },
            [n],
        )

    first = module.transitions(chunk(0, set()))  # step 2 waits for step 3's action
    assert first["observation"][:, 0].tolist() == [0.0, 1.0]
    assert first["next_executed_params"][:, 0, 0].tolist() == [-1.0, -2.0]
    second = module.transitions(chunk(3, {4}))  # the episode ends at step 4
    assert second["observation"][:, 0].tolist() == [2.0, 3.0, 4.0, 5.0][:3]
    assert second["next_executed_params"][:, 0, 0].tolist()[:2] == [-3.0, -4.0]
    assert second["has_next_action"].tolist() == [True, True, False]


def test_non_finite_observations_stop_training_naming_them():
    module = toy_module({"name": "pdqn"}, frames_per_batch=2)
    bad = TensorDict(
        {
            "observation": torch.tensor([[0.0, float("nan")], [0.0, 0.0]]),
            "next": {"observation": torch.zeros(2, 2), "reward": torch.zeros(2, 1)},
        },
        [2],
    )
    with pytest.raises(NonFiniteError, match="observation is not finite at frame 0"):
        module.training_step(bad, 0)


def test_idm_matches_highway_envs_idm():
    """Our IDM against highway-env's IDMVehicle.acceleration, with its parameters.

    highway-env measures centre to centre (its s0 includes a vehicle length) and uses its
    comfortable acceleration as IDM's a.
    """
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.behavior import IDMVehicle

    road = Road(RoadNetwork.straight_road_network(2), np_random=np.random.default_rng(0))
    lane = road.network.get_lane(("0", "1", 0))
    settings = RuleSettings(
        time_headway_s=IDMVehicle.TIME_WANTED,
        min_gap_m=IDMVehicle.DISTANCE_WANTED,
        max_accel_mps2=IDMVehicle.COMFORT_ACC_MAX,
        comfort_decel_mps2=-IDMVehicle.COMFORT_ACC_MIN,
    )
    rule = RuleDriver(settings, range_m=50.0, accel_scale_mps2=3.0)
    target = min(30.0, lane.speed_limit or np.inf)
    cases = [(25.0, 20.0, 30.0), (20.0, 25.0, 25.0), (30.0, 0.0, 60.0), (10.0, 10.0, 12.0)]
    for ego_speed, leader_speed, distance in cases:
        ego = IDMVehicle(road, lane.position(100, 0), speed=ego_speed, target_speed=target)
        leader = IDMVehicle(road, lane.position(100 + distance, 0), speed=leader_speed)
        theirs = ego.acceleration(ego, leader)
        ours = rule.idm(
            torch.tensor(ego_speed),
            torch.tensor(target),
            torch.tensor(distance),
            torch.tensor(leader_speed),
        )
        assert float(ours) == pytest.approx(theirs, rel=1e-4), (ego_speed, leader_speed)


def rule_observation(speed: float, limit: float, **gaps_m: tuple[float, float]) -> torch.Tensor:
    """An observation with lanes on both sides; ``slot=(gap_m, relative_speed)``, others empty."""
    from enead.decision.observation import (
        EGO_FEATURES,
        RELATIVE_SPEED_SCALE_MPS,
        SLOT_AHEAD,
        SLOTS,
        SPEED_LIMIT_SCALE_MPS,
    )

    ego = [speed / limit, 0.0, 0.0, 0.0, 1.0, 1.0, limit / SPEED_LIMIT_SCALE_MPS]
    cars = []
    for name, ahead in zip(SLOTS, SLOT_AHEAD, strict=True):
        gap, relative = gaps_m.get(name, (50.0 if ahead else -50.0, 0.0))
        cars += [gap / 50.0, relative / RELATIVE_SPEED_SCALE_MPS, 0.0]
    assert len(ego) == len(EGO_FEATURES)
    return torch.tensor(ego + cars, dtype=torch.float32)


def test_mobil_changes_lanes_only_where_it_is_safe():
    rule = RuleDriver(RuleSettings(), range_m=50.0, accel_scale_mps2=3.0)
    allowed = torch.ones(3, dtype=torch.int8)
    slow_leader = {"own_front": (15.0, -8.0), "left_front": (40.0, 0.0)}
    # a slow leader close ahead, free lanes beside: MOBIL leaves (right first: keep-right bias)
    lane, _ = rule(rule_observation(25.0, 30.0, **slow_leader), allowed)
    assert int(lane) == 2
    # the same with a car alongside on the right (its front gap below 0): left instead
    lane, _ = rule(rule_observation(25.0, 30.0, **slow_leader, right_front=(-1.3, 0.0)), allowed)
    assert int(lane) == 0
    # alongside on both sides: stay and brake; a rear car alongside blocks as well
    both = {**slow_leader, "right_front": (-1.3, 0.0), "left_rear": (1.0, 0.0)}
    lane, params = rule(rule_observation(25.0, 30.0, **both), allowed)
    assert int(lane) == 1 and float(params[1, 1]) < 0.0
    # a lane where the ego itself would brake beyond b_safe is no way out of a worse one
    phantom = {"own_front": (1.0, -5.0), "right_front": (3.0, -5.0), "left_front": (2.0, -5.0)}
    lane, _ = rule(rule_observation(25.0, 30.0, **phantom), allowed)
    assert int(lane) == 1


class CrashingOnce(ParamTarget):
    """ParamTarget whose process dies (SIGKILL, as a simulator segfault would) once."""

    def __init__(self, marker: str) -> None:
        super().__init__()
        self.marker, self.steps = marker, 0

    def step(self, action):
        self.steps += 1
        if self.steps == 120 and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)
        return super().step(action)


class _CrashingFactory:
    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __call__(self):
        return to_torchrl(CrashingOnce(self.marker))


def test_a_dead_collector_worker_is_restarted_and_training_goes_on(tmp_path):
    marker = str(tmp_path / "crashed")

    module = toy_module(
        {"name": "pdqn", "batch_size": 32},
        total_frames=400,
        updates_per_frame=0.2,
        learn_start=50,
        make_collector=lambda policy: process_collector(_CrashingFactory(marker), policy, 50),
    )
    fit(module, tmp_path)
    assert os.path.exists(marker)  # the worker did die
    assert module.collector_restarts == 1
    assert module.frames >= 400


class _ProbePolicy(torch.nn.Module):
    """Choice 0, parameters 0, and its weight and frame count copied into each step."""

    def __init__(self) -> None:
        super().__init__()
        self.weight = torch.nn.Parameter(torch.zeros(()))
        self.register_buffer("frames", torch.zeros((), dtype=torch.long))

    def forward(self, observation):
        batch = observation.shape[:-1]
        return (
            torch.zeros(batch, dtype=torch.long),
            torch.zeros((*batch, 2, 1)),
            self.weight.detach().expand(batch).clone(),
            self.frames.expand(batch).clone(),
        )


def test_the_collector_process_acts_with_the_learners_weights_as_they_change():
    """The worker reads the learner's weights and frame count in place, without a push;
    the reason the training loop pushes nothing (torchrl 0.16's atomic default would break
    this silently, so process_collector names the scheme)."""
    from tensordict.nn import TensorDictModule

    probe = _ProbePolicy()
    policy = TensorDictModule(
        probe, in_keys=["observation"], out_keys=["lane", "params", "seen_weight", "seen_frames"]
    )
    collector = process_collector(lambda: to_torchrl(ParamTarget()), policy, 20)
    batches = iter(collector)
    try:
        first = next(batches)
        assert (first["seen_weight"] == 0).all() and (first["seen_frames"] == 0).all()
        with torch.no_grad():  # as an optimiser step and the frame counter do
            probe.weight.add_(1.0)
            probe.frames.add_(100)
        # batches already under way may predate the change; later ones all see it
        seen = [next(batches) for _ in range(6)][-3:]
        for batch in seen:
            assert (batch["seen_weight"] == 1).all() and (batch["seen_frames"] == 100).all()
    finally:
        collector.shutdown()


ORPHAN_SCRIPT = """
import os, signal, sys, time
sys.path.insert(0, {tests!r})
from tensordict.nn import TensorDictModule
from enead.decision.agents.policy import RandomPolicy
from enead.decision.wrappers import process_collector, to_torchrl
from test_decision_agents import make_stuck_param_target

policy = TensorDictModule(
    RandomPolicy(2, 1), in_keys=["observation", "action_mask"], out_keys=["lane", "params"]
)
collector = process_collector(make_stuck_param_target, policy, 20)
next(iter(collector))
time.sleep(3)  # the worker collects on, into the step that hangs
children = open(f"/proc/{{os.getpid()}}/task/{{os.getpid()}}/children").read().split()
print(" ".join(children), flush=True)
os.kill(os.getpid(), signal.SIGKILL)  # no shutdown, as a killed training run
"""


class StuckParamTarget(ParamTarget):
    """ParamTarget whose 31st step does not return (a simulator that hangs): the worker is
    in it when the learner dies, after the first batch of 20."""

    steps = 0

    def step(self, action):
        StuckParamTarget.steps += 1
        if StuckParamTarget.steps > 30:
            import time

            time.sleep(3600)
        return super().step(action)


def make_stuck_param_target():
    return to_torchrl(StuckParamTarget())


def _ended(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(") ", 1)[1].startswith("Z")  # a zombie has ended
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
def test_a_killed_learner_takes_its_collector_worker_with_it(tmp_path):
    """Before, the worker of a SIGKILLed run lived on, orphaned (87 minutes, 200 MB): one
    busy in its env (here, one that hangs) never reads that its parent has gone."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    script = ORPHAN_SCRIPT.format(tests=str(Path(__file__).parent))
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == -signal.SIGKILL, run.stderr[-2000:]
    children = [int(pid) for pid in run.stdout.split()]
    assert children, "the collector started no worker process"
    deadline = time.monotonic() + 120.0  # generous: the worker polls its parent every second
    while time.monotonic() < deadline and not all(_ended(pid) for pid in children):
        time.sleep(0.5)
    assert all(_ended(pid) for pid in children), f"orphaned workers left: {children}"
