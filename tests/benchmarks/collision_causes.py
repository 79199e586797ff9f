"""Why a trained agent collides: what it saw and did in the seconds before each collision.

    .venv/bin/python tests/benchmarks/collision_causes.py RUN_DIR [RUN_DIR ...] [--json OUT]
        [--emulated-only | --ground-truth-only] [--shield [--shield-only CHECK]]

RUN_DIR is a decision run (``python -m enead.train +experiment=decision``, or a stage folder
of ``make reproduce``: reports/default/decision/enead). Its policy.pt drives every test route
of its own env settings (config_effective.yaml) greedily, with the decision stage's seeds,
once on the perturbed perception and once on ground truth. Every decision step is traced;
each collision is then explained from the trace of the 3 s before it:

- ``lane change``: the ego changed lanes, or was moving to another lane, in the last 2 s;
- ``hit from behind``: SUMO names the ego the victim of a rear-end collision;
- ``perception``: the true leader was missed or placed more than 5 m further than it was,
  for at least half of the last second;
- ``braking limit``: when the true TTC first fell below G for good, stopping the closing
  speed within the gap needed more than the action's strongest braking (accel_scale_mps2);
- ``did not brake``: it could have (the need was within the bound), and the policy's mean
  commanded acceleration over that warning was above half the need in deceleration;
- ``braked, leader slowed more``: it braked at least that hard, and the closing speed grew.

Beside the causes it prints what the reward shows the policy of that future: the discount
gamma^n of the collision penalty at the warning's onset (n decision steps before contact),
and for EneAD's critic-target penalty the per-step price of driving on (beta_1 times the
greedy ||x'(s') - a_{t+1}||^2) that ending the episode saves. Every perception number is
emulated.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from enead.config import validate_node
from enead.config.schemas import shared_schema
from enead.decision.agents.shield import CHECKS as SHIELD_CHECKS
from enead.decision.agents.shield import Shielded, ShieldSettings
from enead.decision.env import DrivingEnv, EnvSettings
from enead.decision.module import load_policy
from enead.decision.observation import EGO_FEATURES, SLOTS, VEHICLE_FEATURES
from enead.world.clip import snapshot

WINDOW_S = 3.0  # the trace kept before each collision
LANE_CHANGE_S = 2.0
PERCEPTION_S = 1.0
MISSED_BY_M = 5.0
OWN_FRONT = SLOTS.index("own_front")
_GAP = len(EGO_FEATURES) + OWN_FRONT * len(VEHICLE_FEATURES)  # observation index of its gap


def run_settings(run_dir: Path) -> tuple[EnvSettings, dict, str, dict]:
    """The run's env settings, shared groups, cache dir and agent settings."""
    cfg = OmegaConf.load(run_dir / "config_effective.yaml")
    shared = {
        key: validate_node(cfg[key], shared_schema(key), key)
        for key in ("world", "energy", "perception", "device", "levels")
    }
    env = validate_node(cfg.decision.env, EnvSettings, "decision.env")
    return env, shared, str(cfg.paths.cache_dir), OmegaConf.to_container(cfg.decision.agent)


def _true_front(env: DrivingEnv) -> tuple[float, float]:
    """(gap m, closing speed m/s) to the true own-lane leader after the last step."""
    from enead.decision.observation import surroundings

    frame = snapshot(
        env.world.sensor,
        env.backend.time_s,
        env.backend.ego(),
        env.backend.neighbours(),
        with_occlusion=False,
    )
    ego = env.backend.ego()
    slots = surroundings(
        frame.box_center[:, :2].astype(float),
        frame.box_size_wlh[:, 1],
        frame.box_velocity[:, 0].astype(float),
        ego.speed_mps,
        env.backend.ego_size_lwh[0],
        ego.lateral_offset_m,
        env.lane_width_m,
    )
    return float(slots.gap_m[OWN_FRONT]), float(-slots.relative_speed_mps[OWN_FRONT])


def drive(env: DrivingEnv, policy, route: int, seed: int) -> tuple[list[dict], dict]:
    """One greedy test drive: its per-step trace and its episode record."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    observation, _ = env.reset(seed=seed, options={"route": route})
    range_m, trace, done = env.world.sensor.range_m, [], False
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        while not done:
            lane, params = policy(
                torch.as_tensor(observation["observation"]),
                torch.as_tensor(observation["action_mask"]),
            )[:2]
            choice, params = int(lane), params.numpy().reshape(3, 2)
            perceived_gap = float(observation["observation"][_GAP]) * range_m
            target_before = env._episode.target_lane
            observation, reward, terminated, truncated, info = env.step(
                {"lane": choice, "params": params}
            )
            done = terminated or truncated
            ego = env.backend.ego()
            gap, closing = _true_front(env)
            executed = info["executed_params"]
            trace.append(
                {
                    "time_s": env.backend.time_s,
                    "speed_mps": ego.speed_mps,
                    "lane": ego.lane,
                    "target_lane": env._episode.target_lane,
                    "changing": env._episode.target_lane != ego.lane or target_before != ego.lane,
                    "command_mps2": float(params[choice, 1]) * env.settings.accel_scale_mps2,
                    "executed_mps2": float(executed[choice, 1]) * env.settings.accel_scale_mps2,
                    "greedy_gap2": float(((params - executed) ** 2).sum()),
                    "ttc_s": info["ttc_s"],
                    "true_gap_m": gap,
                    "closing_mps": closing,
                    "perceived_gap_m": perceived_gap,
                    "reward": reward,
                    "rewards": info["rewards"],  # each term before its weight
                }
            )
    return trace, info["episode"]


def explain(trace: list[dict], episode: dict, settings: EnvSettings, gamma: float) -> dict:
    """The cause of the collision that ends ``trace`` (see the module docstring)."""
    period_s = trace[1]["time_s"] - trace[0]["time_s"] if len(trace) > 1 else 0.1
    steps = max(1, round(WINDOW_S / period_s))
    window = trace[-steps:]
    end_s = trace[-1]["time_s"]
    record = episode.get("collision") or {}
    threshold = settings.reward.ttc_threshold_s
    # the warning: the last unbroken run of true TTC below G up to the collision
    onset = len(window)
    while onset > 0 and 0.0 <= window[onset - 1]["ttc_s"] < threshold:
        onset -= 1
    warning = window[onset:]
    need_mps2 = math.nan
    if warning:
        first = warning[0]
        gap = max(first["true_gap_m"], 0.01)
        need_mps2 = max(first["closing_mps"], 0.0) ** 2 / (2.0 * gap)
    command = float(np.mean([s["command_mps2"] for s in warning])) if warning else math.nan
    recent = [s for s in window if end_s - s["time_s"] < LANE_CHANGE_S]
    last_second = [s for s in window if end_s - s["time_s"] < PERCEPTION_S]
    missed = [
        s
        for s in last_second
        if math.isfinite(s["true_gap_m"]) and s["perceived_gap_m"] > s["true_gap_m"] + MISSED_BY_M
    ]
    lane_change = any(s["changing"] for s in recent) or len({s["lane"] for s in recent}) > 1
    if lane_change or record.get("type") not in (None, "collision"):
        cause = "lane change"
    elif record.get("ego") == "victim":
        cause = "hit from behind"
    elif len(missed) >= len(last_second) / 2:
        cause = "perception"
    elif math.isfinite(need_mps2) and need_mps2 > settings.accel_scale_mps2:
        cause = "braking limit"
    elif not command <= -0.5 * need_mps2:
        cause = "did not brake"
    else:
        cause = "braked, leader slowed more"
    return {
        "cause": cause,
        "type": record.get("type"),
        "ego": record.get("ego"),
        "warning_s": len(warning) * period_s,
        "warning_steps": len(warning),
        "penalty_discount": gamma ** len(warning),
        "braking_needed_mps2": need_mps2,
        "mean_command_mps2": command,
        "speed_mps": trace[-1]["speed_mps"],
        "missed_share": len(missed) / max(len(last_second), 1),
    }


def open_test_env(run_dir: Path, ground_truth: bool) -> tuple[DrivingEnv, EnvSettings, dict, dict]:
    """The run's test env (on ground truth if asked), its settings, shared groups, agent."""
    env_settings, shared, cache_dir, agent = run_settings(run_dir)
    if ground_truth:
        perception = replace(env_settings.perception, mode="ground_truth")
        env_settings = replace(env_settings, perception=perception)
    env = DrivingEnv(
        env_settings,
        split="test",
        world=shared["world"],
        energy=shared["energy"],
        zoo=shared["perception"],
        device=shared["device"],
        cache_dir=cache_dir,
        levels=shared["levels"],
    )
    return env, env_settings, shared, agent


def analyse(run_dir: Path, ground_truth: bool, shield: bool = False, only: str = "") -> dict:
    env, env_settings, shared, agent = open_test_env(run_dir, ground_truth)
    policy, gamma = load_policy(run_dir / "policy.pt"), float(agent.get("gamma", 0.9))
    if shield:
        range_m = shared["world"].sensor.range_m
        settings = ShieldSettings.with_checks([only] if only else SHIELD_CHECKS)
        policy = Shielded(policy, settings, range_m, env_settings.accel_scale_mps2)
    beta_1 = float(agent.get("target_penalty", 0.0))
    collisions, steps, rewards, gaps, episodes = [], 0, [], [], []
    for route in range(len(env.routes)):
        trace, episode = drive(env, policy, route, route)  # the decision stage's seeds
        episodes.append(episode)
        steps += len(trace)
        rewards += [s["reward"] for s in trace]
        gaps += [s["greedy_gap2"] for s in trace]
        if episode.get("collided"):
            collisions.append({"route": route, **explain(trace, episode, env_settings, gamma)})
    env.close()
    mean_reward = float(np.mean(rewards))
    return {
        "run": str(run_dir),
        "perception": "ground_truth" if ground_truth else env_settings.perception.mode,
        "shield": shield,
        "shield_checks": (only or "both") if shield else None,
        "routes": len(env.routes),
        "steps": steps,
        "gamma": gamma,
        "horizon_s": env.period_s / (1.0 - gamma),
        "mean_step_reward": mean_reward,
        "collision_weight": env_settings.reward.weights.get("collision", 0.0),
        "beta_1": beta_1,
        "penalty_per_step": beta_1 * float(np.mean(gaps)),
        "collisions": collisions,
        "causes": dict(Counter(c["cause"] for c in collisions)),
        "near_misses": sum(int(e["near_miss_steps"] > 0 and not e["collided"]) for e in episodes),
        "ttc_r": 100.0 * sum(e["unsafe_steps"] for e in episodes) / max(steps, 1),
        "vel": sum(e["speed_sum"] for e in episodes) / max(steps, 1),
        "episodes": [{k: v for k, v in e.items() if k != "scored_boxes"} for e in episodes],
    }


def report(result: dict) -> str:
    over_horizon = result["penalty_per_step"] * result["gamma"] / (1 - result["gamma"])
    lines = [
        f"## {result['run']} ({result['perception']}{_shield_text(result)})",
        f"{len(result['collisions'])} collisions and {result['near_misses']} near-misses on "
        f"{result['routes']} test routes (TTC-R {result['ttc_r']:.2f} %, VEL "
        f"{result['vel']:.2f} m/s); "
        f"gamma {result['gamma']} = a horizon of {result['horizon_s']:.1f} s; mean step "
        f"reward {result['mean_step_reward']:.3f}, collision weight {result['collision_weight']}; "
        f"beta_1 {result['beta_1']}: a greedy price of {result['penalty_per_step']:.3f} per step "
        f"for driving on ({over_horizon:.2f} over the horizon, saved by ending)",
        f"causes: {result['causes']}",
        "",
        "| route | cause | SUMO type | ego | warning (s) | gamma^n | braking needed (m/s^2) "
        "| mean command (m/s^2) | speed (m/s) | leader missed |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in result["collisions"]:
        lines.append(
            f"| {c['route']} | {c['cause']} | {c['type']} | {c['ego']} | {c['warning_s']:.1f} "
            f"| {c['penalty_discount']:.3f} | {c['braking_needed_mps2']:.2f} "
            f"| {c['mean_command_mps2']:.2f} | {c['speed_mps']:.1f} | {c['missed_share']:.0%} |"
        )
    return "\n".join(lines)


def _shield_text(result: dict) -> str:
    if not result["shield"]:
        return ""
    checks = result.get("shield_checks") or "both"
    return ", under the shield" + ("" if checks == "both" else f" ({checks} check only)")


def shield_comparison(plain: dict, shielded: dict) -> str:
    """The shielded drives against the plain ones, paired by route (enead.report.intervals)."""
    from enead.report.claims import SHIELD_LABELS
    from enead.report.intervals import claim

    lines = ["| comparison | estimate | 95 % interval | verdict |", "|---|---|---|---|"]
    for metric, comparison, bound, direction in (
        ("collision_share", "difference", 0.0, "<="),
        ("ttc_r", "difference", 0.0, "<="),
        ("vel", "pct_change", -5.0, ">="),
    ):
        result = claim(
            shielded["episodes"], plain["episodes"], metric, comparison, bound, direction
        )
        low, high = result["ci95"]
        lines.append(
            f"| {SHIELD_LABELS[metric][0]} | {result['estimate']:+.3f} "
            f"| [{low:+.3f}, {high:+.3f}] ({result['pairs']} routes) | {result['verdict']} |"
            if low is not None
            else f"| {SHIELD_LABELS[metric][0]} | {result['estimate']:+.3f} | - | - |"
        )
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="decision run folders")
    parser.add_argument("--json", type=Path, help="write every result here too")
    parser.add_argument("--emulated-only", action="store_true", help="skip the ground-truth drive")
    parser.add_argument(
        "--ground-truth-only", action="store_true", help="skip the perturbed-perception drive"
    )
    parser.add_argument(
        "--shield", action="store_true", help="drive each set-up under the safety shield too"
    )
    parser.add_argument(
        "--shield-only",
        choices=SHIELD_CHECKS,
        default="",
        help="with --shield: only this check of the shield (default: both)",
    )
    arguments = parser.parse_args(argv)
    for run in arguments.runs:
        if not (run / "policy.pt").is_file() or not (run / "config_effective.yaml").is_file():
            message = f"error: {run} is not a decision run (policy.pt, config_effective.yaml)\n"
            parser.exit(2, message)
    results = []
    for run in arguments.runs:
        modes = (False,) if arguments.emulated_only else (False, True)
        for ground_truth in (True,) if arguments.ground_truth_only else modes:
            for shield in (False, True) if arguments.shield else (False,):
                results.append(analyse(run, ground_truth, shield, arguments.shield_only))
                print(report(results[-1]), "\n", flush=True)
            if arguments.shield:
                print(shield_comparison(results[-2], results[-1]), "\n", flush=True)
    if arguments.json:
        arguments.json.write_text(json.dumps(results, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
