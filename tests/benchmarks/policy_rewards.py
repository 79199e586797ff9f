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
from pathlib import Path

import numpy as np
from collision_causes import drive, open_test_env  # this folder (a script)

from enead.decision.module import load_policy
from enead.decision.reward import TERMS


def analyse(run: Path, routes: int, ground_truth: bool) -> dict:
    env, env_settings, _, agent = open_test_env(run, ground_truth)
    policy, gamma = load_policy(run / "policy.pt"), float(agent.get("gamma", 0.9))
    weights, scale = env_settings.reward.weights, env_settings.accel_scale_mps2
    rows, returns, collisions = [], [], 0
    for route in range(min(routes, len(env.routes))):
        trace, episode = drive(env, policy, route, route)  # the decision stage's seeds
        limit = env._episode.route.speed_limit_mps
        collisions += bool(episode.get("collided"))
        later, ahead = 0.0, []
        for step in reversed(trace):  # the episode ends: nothing after the last step
            later = step["reward"] + gamma * later
            ahead.append(later)
        returns += ahead
        rows += [
            [weights.get(t, 0.0) * s["rewards"][t] for t in TERMS]
            + [s["reward"], s["speed_mps"] / limit, s["executed_mps2"] / scale]
            for s in trace
        ]
    env.close()
    table, n = np.asarray(rows), len(TERMS)
    return {
        "run": str(run),
        "routes": min(routes, len(env.routes)),
        "steps": len(table),
        "collisions": collisions,
        "terms": {t: float(table[:, i].mean()) for i, t in enumerate(TERMS)},
        "reward": float(table[:, n].mean()),
        "return": float(np.mean(returns)),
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
