"""What each trained policy earns, term by term, on the same test routes: is a slow policy
what the reward asks for, or a network that learnt less than the reward offers?

    .venv/bin/python tests/benchmarks/policy_rewards.py RUN_DIR [RUN_DIR ...] [--routes 20]
        [--ground-truth]

Each RUN_DIR is a decision run (policy.pt, config_effective.yaml). Its greedy policy drives
the first ``--routes`` test routes of its own env settings with the decision stage's seeds
(route i, seed i), on perturbed perception or, with ``--ground-truth``, on the true
surroundings. Per run it prints the mean weighted reward per decision step of each term and
in all, the mean discounted return from every visited state at the agent's gamma (what the
critic estimates), collisions, the mean speed over the route's limit, and the executed
velocity command: its mean and the share of steps at the bounds (-1 full braking, +1 full
acceleration). Runs whose routes are the same compare route for route; a policy that drives
slower and earns more per step is what the reward asks for, one that earns less is a
network stuck below what its reward offers. Every perception number is emulated.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from collision_causes import run_settings  # this folder (a script)

from enead.decision.env import DrivingEnv
from enead.decision.module import load_policy
from enead.decision.reward import TERMS


def drive_rewards(env: DrivingEnv, policy, route: int, gamma: float) -> dict:
    """One greedy drive: its weighted terms per step, discounted returns, speeds, commands."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    observation, _ = env.reset(seed=route, options={"route": route})
    weights, rows, done = env.settings.reward.weights, [], False
    limit = env._episode.route.speed_limit_mps
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        while not done:
            lane, params = policy(
                torch.as_tensor(observation["observation"]),
                torch.as_tensor(observation["action_mask"]),
            )[:2]
            choice = int(lane)
            action = {"lane": choice, "params": params.numpy().reshape(3, 2)}
            observation, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            terms = [weights.get(t, 0.0) * info["rewards"][t] for t in TERMS]
            command = float(info["executed_params"][choice, 1])
            rows.append([*terms, reward, env.backend.ego().speed_mps / limit, command])
    table = np.asarray(rows)
    returns = np.zeros(len(table))
    later = 0.0
    for i in range(len(table) - 1, -1, -1):  # the episode ends: nothing after the last step
        later = table[i, len(TERMS)] + gamma * later
        returns[i] = later
    return {"table": table, "returns": returns, "collided": bool(terminated)}


def analyse(run: Path, routes: int, ground_truth: bool) -> dict:
    env_settings, shared, cache_dir, agent = run_settings(run)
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
    policy, gamma = load_policy(run / "policy.pt"), float(agent.get("gamma", 0.9))
    drives = [drive_rewards(env, policy, r, gamma) for r in range(min(routes, len(env.routes)))]
    env.close()
    table = np.concatenate([d["table"] for d in drives])
    n = len(TERMS)
    return {
        "run": str(run),
        "routes": len(drives),
        "steps": len(table),
        "collisions": sum(d["collided"] for d in drives),
        "terms": {t: float(table[:, i].mean()) for i, t in enumerate(TERMS)},
        "reward": float(table[:, n].mean()),
        "return": float(np.concatenate([d["returns"] for d in drives]).mean()),
        "speed_over_limit": float(table[:, n + 1].mean()),
        "command_mean": float(table[:, n + 2].mean()),
        "command_full_brake": float((table[:, n + 2] <= -0.99).mean()),
        "command_full_throttle": float((table[:, n + 2] >= 0.99).mean()),
    }


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="decision run folders")
    parser.add_argument("--routes", type=int, default=20, help="the first N test routes")
    parser.add_argument("--ground-truth", action="store_true", help="true surroundings")
    arguments = parser.parse_args(argv)
    for run in arguments.runs:
        if not (run / "policy.pt").is_file() or not (run / "config_effective.yaml").is_file():
            parser.exit(
                2, f"error: {run} is not a decision run (policy.pt, config_effective.yaml)\n"
            )
    results = [analyse(run, arguments.routes, arguments.ground_truth) for run in arguments.runs]
    header = ["run", "routes", "collided", "v / limit", *TERMS, "reward / step"]
    header += ["discounted return", "command mean", "full brake", "full throttle"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in results:
        cells = [r["run"], str(r["routes"]), str(r["collisions"]), f"{r['speed_over_limit']:.3f}"]
        cells += [f"{r['terms'][t]:+.4f}" for t in TERMS]
        cells += [f"{r['reward']:+.4f}", f"{r['return']:+.3f}", f"{r['command_mean']:+.3f}"]
        cells += [f"{r['command_full_brake']:.3f}", f"{r['command_full_throttle']:.3f}"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
