"""Does the trained critic see a collision coming, and does it prefer braking before one?

    .venv/bin/python tests/benchmarks/critic_foresight.py RUN_DIR [RUN_DIR ...] [--routes 100]
        [--ground-truth] [--json OUT]
    .venv/bin/python tests/benchmarks/critic_foresight.py --summary OUT.json [OUT.json ...]
    .venv/bin/python tests/benchmarks/critic_foresight.py --buffer-only RUN_DIR [RUN_DIR ...]

Each RUN_DIR is a P-DQN-family decision run (EneAD, P-DQN, RP-DQN: policy.pt with an actor
and a critic, config_effective.yaml). Its greedy policy drives the first ``--routes`` test
routes of its own env settings with the decision stage's seeds (route i, seed i), as
collision_causes.py does. At every decision step the script reads the critic's value of the
greedy action, Q(s, k*, x(s)), and of the same state with the keep-lane choice's
acceleration set to full braking, Q(s, keep, x(s) | a = -1); after the drive it computes the
realised discounted return G_t = sum_i gamma^i r_{t+i} at the run's gamma and weights (what
Q estimates, up to EneAD's critic-target penalty, a constant offset here).

The steps are grouped by how many decisions lie before the route's collision (1-5, 6-10,
11-20, 21-40, 41 or more) and the steps of routes without one (their last 50 steps left
out: a truncated route's return has no tail). Per group: mean G, mean Q, and the share of
steps where the critic values full braking above its own choice. The **foresight** is
(Q[1-10] - Q[no collision]) / (G[1-10] - G[no collision]): 1 where the critic's drop before a
collision is the drop of the return, 0 where it does not see the collision at all. A critic
that sees it but does not prefer braking points at the value of braking (the horizon); one
that prefers braking while the policy does not points at the actor; one that does not see
it points at the value learning. Beside it, the actor's hidden ReLU units that are active on
at least one visited state (live) and the spread of each output parameter over the states:
an actor whose units died gives the same parameters whatever it sees. Where the run kept
its checkpoint, the same slopes on the replay buffer's states, the ones the actor trained
on (``buffer_slopes``). Every perception number is emulated.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
from collision_causes import drive, open_test_env  # this folder (a script)

from enead.decision.module import load_policy

KEEP, ACCEL = 1, 1  # the keep-lane choice; the acceleration parameter of each choice
ACCEL_GRID = torch.linspace(-1.0, 1.0, 21)
GROUPS = ((1, 5), (6, 10), (11, 20), (21, 40), (41, None))
TAIL_STEPS = 50  # gamma^50 < 0.01 at gamma 0.9: a truncated route's last steps are left out


class CriticReader(torch.nn.Module):
    """The greedy policy, reading its critic at each step it is asked to act."""

    def __init__(self, greedy: torch.nn.Module) -> None:
        super().__init__()
        own = greedy.policy
        if not hasattr(own, "critic"):
            raise SystemExit("critic_foresight: the run's policy has no P-DQN critic")
        self.greedy, self.actor, self.critic = greedy, own.actor, own.critic
        self.q_chosen: list[float] = []
        self.q_braking: list[float] = []
        self.changing: list[float] = []  # 1 where the greedy choice is a lane change
        self.accel: list[tuple[float, float, float, float]] = []  # see _acceleration
        self.seen: list[torch.Tensor] = []  # every observation of the run

    @torch.no_grad()
    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor):
        out = self.greedy(observation, action_mask)
        x = self.actor(observation)
        self.seen.append(observation.detach().clone())
        braking = x.unflatten(-1, (3, -1)).clone()
        braking[KEEP, ACCEL] = -1.0
        self.q_chosen.append(float(self.critic(observation, x)[int(out[0])]))
        self.q_braking.append(float(self.critic(observation, braking.flatten())[KEEP]))
        self.changing.append(float(int(out[0]) != KEEP))
        self.accel.append(self._acceleration(observation, x))
        return out

    def _acceleration(self, observation: torch.Tensor, x: torch.Tensor) -> tuple:
        """The keep-lane acceleration parameter: the actor's, the critic's best on a grid
        of [-1, 1], and at the actor's the slope of Q(s, keep, x) (the keep head's own)
        and of sum_k Q(s, k, x) (what P-DQN's actor loss follows) along it."""
        grid = x.unflatten(-1, (3, -1)).repeat(len(ACCEL_GRID), 1, 1)
        grid[:, KEEP, ACCEL] = ACCEL_GRID
        values = self.critic(observation.expand(len(ACCEL_GRID), -1), grid.flatten(1))[:, KEEP]
        with torch.enable_grad():
            at = x.detach().clone().requires_grad_(True)
            q = self.critic(observation, at)
            (own,) = torch.autograd.grad(q[KEEP], at, retain_graph=True)
            (summed,) = torch.autograd.grad(q.sum(), at)
        index = KEEP * (len(x) // 3) + ACCEL
        best = float(ACCEL_GRID[int(values.argmax())])
        return float(x[index]), best, float(own[index]), float(summed[index])


def _returns(rewards: list[float], gamma: float) -> np.ndarray:
    later, out = 0.0, []
    for reward in reversed(rewards):
        later = reward + gamma * later
        out.append(later)
    return np.asarray(out[::-1])


@torch.no_grad()
def actor_units(actor: torch.nn.Module, observations: torch.Tensor) -> dict:
    """Per hidden ReLU layer of the actor, how many units are active (> 0) on at least one
    of the visited states (a unit active on none is dead: its weights no longer learn); and
    the spread (std over the states) of each output parameter."""
    live, h = [], observations
    for layer in actor.body:
        h = layer(h)
        if isinstance(layer, torch.nn.ReLU):
            live.append([int((h > 0).any(0).sum()), h.shape[-1]])
    outputs = actor(observations)
    return {"live_units": live, "output_std": [float(v) for v in outputs.std(0)]}


def buffer_slopes(run: Path, parts: int = 3) -> list[dict] | None:
    """On the states the actor trained on (the replay buffer of checkpoints/last.ckpt, in
    ``parts`` stretches of collection order), the final critic's slope along the keep-lane
    acceleration, of the keep head and of the summed heads (what P-DQN's actor loss
    follows), the actor's keep-lane acceleration there, and the acceleration stored (the
    executed action, exploration noise included). None without a checkpoint."""
    path = run / "checkpoints" / "last.ckpt"
    if not path.is_file():
        return None
    saved = torch.load(path, map_location="cpu", weights_only=False)["replay_buffer"]
    storage, stored = saved["_storage"]["_storage"], int(saved["_storage"]["_len"])
    own = load_policy(run / "policy.pt").policy
    index = KEEP * own.params + ACCEL
    out = []
    for chunk in np.array_split(np.arange(stored), parts):
        states = storage["observation"][chunk]
        x = own.actor(states).detach().requires_grad_(True)
        q = own.critic(states, x)
        accel = x.detach()[:, index]
        (keep,) = torch.autograd.grad(q[:, KEEP].sum(), x, retain_graph=True)
        (summed,) = torch.autograd.grad(q.sum(), x)
        executed = storage["params"][chunk][:, KEEP, ACCEL]
        out.append(
            {
                "transitions": [int(chunk[0]), int(chunk[-1]) + 1],
                "own_slope_brakes": float((keep[:, index] < 0).float().mean()),
                "summed_slope_brakes": float((summed[:, index] < 0).float().mean()),
                "summed_slope_mean": float(summed[:, index].mean()),
                "summed_slope_median": float(summed[:, index].median()),
                "actor_accel": float(accel.mean()),
                "stored_accel_mean": float(executed.mean()),
                "stored_accel_std": float(executed.std()),
            }
        )
    return out


def analyse(run: Path, routes: int, ground_truth: bool) -> dict:
    env, _, _, agent = open_test_env(run, ground_truth)
    reader, gamma = CriticReader(load_policy(run / "policy.pt")), float(agent.get("gamma", 0.9))
    rows = []  # (steps before the collision or 0, G, Q, Q braking, lane change chosen)
    collided = 0
    for route in range(min(routes, len(env.routes))):
        for kept in (reader.q_chosen, reader.q_braking, reader.changing, reader.accel):
            kept.clear()
        trace, episode = drive(env, reader, route, route)  # the decision stage's seeds
        g = _returns([s["reward"] for s in trace], gamma)
        n = len(trace)
        if episode.get("collided"):
            collided += 1
            before = range(n, 0, -1)  # the last step is the contact: 1 decision before it
        else:
            before = [0] * max(n - TAIL_STEPS, 0) + [-1] * min(TAIL_STEPS, n)
        steps = (g, reader.q_chosen, reader.q_braking, reader.changing)
        per_step = zip(before, *steps, strict=True)
        rows += [(*r, *a) for r, a in zip(per_step, reader.accel, strict=True)]
    env.close()
    table = np.asarray(rows, dtype=float)
    groups = {"no collision": table[table[:, 0] == 0]}
    for low, high in GROUPS:
        upper = np.inf if high is None else high
        groups[f"{low}-{high or ''}"] = table[(table[:, 0] >= low) & (table[:, 0] <= upper)]
    summary = {
        name: {
            "steps": len(g),
            "return": float(g[:, 1].mean()) if len(g) else None,
            "q": float(g[:, 2].mean()) if len(g) else None,
            "braking_preferred": float((g[:, 3] > g[:, 2]).mean()) if len(g) else None,
            "lane_change_chosen": float(g[:, 4].mean()) if len(g) else None,
            "actor_accel": float(g[:, 5].mean()) if len(g) else None,
            "critic_best_accel": float(g[:, 6].mean()) if len(g) else None,
            "own_slope_brakes": float((g[:, 7] < 0).mean()) if len(g) else None,
            "summed_slope_brakes": float((g[:, 8] < 0).mean()) if len(g) else None,
        }
        for name, g in groups.items()
    }
    near = table[(table[:, 0] >= 1) & (table[:, 0] <= 10)]
    safe = groups["no collision"]
    foresight = None
    if len(near) and len(safe):
        drop_g = near[:, 1].mean() - safe[:, 1].mean()
        foresight = float((near[:, 2].mean() - safe[:, 2].mean()) / drop_g) if drop_g else None
    return {
        "run": str(run),
        "perception": "ground_truth" if ground_truth else "emulated",
        "routes": min(routes, len(env.routes)),
        "collided": collided,
        "gamma": gamma,
        "groups": summary,
        "foresight": foresight,
        "actor": actor_units(reader.actor, torch.stack(reader.seen)),
        "buffer": buffer_slopes(run),
    }


COLUMNS = (  # (header, key, format)
    ("steps", "steps", "{}"),
    ("mean G", "return", "{:+.2f}"),
    ("mean Q", "q", "{:+.2f}"),
    ("full braking valued above the choice", "braking_preferred", "{:.2f}"),
    ("a lane change chosen", "lane_change_chosen", "{:.2f}"),
    ("keep-lane accel, actor", "actor_accel", "{:+.2f}"),
    ("keep-lane accel, critic's best", "critic_best_accel", "{:+.2f}"),
    ("own head's slope says brake", "own_slope_brakes", "{:.2f}"),
    ("summed heads' slope says brake", "summed_slope_brakes", "{:.2f}"),
)


def report(result: dict) -> str:
    foresight = result["foresight"]
    lines = [
        f"{result['run']} ({result['perception']}): {result['collided']} of {result['routes']} "
        f"routes collided, gamma {result['gamma']}, foresight "
        + ("n/a" if foresight is None else f"{foresight:.2f}"),
        "actor: live ReLU units per hidden layer on the visited states "
        + ", ".join(f"{a} of {b}" for a, b in result["actor"]["live_units"])
        + "; std of each output parameter over the states "
        + ", ".join(f"{v:.3f}" for v in result["actor"]["output_std"]),
        "",
        "| decisions before the collision | " + " | ".join(c[0] for c in COLUMNS) + " |",
        "|---|" + "---|" * len(COLUMNS),
    ]
    for name, g in result["groups"].items():
        cells = [form.format(g[key]) if g["steps"] else "" for _, key, form in COLUMNS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if result.get("buffer"):
        lines += ["", *buffer_lines(result["buffer"])]
    return "\n".join(lines)


def buffer_lines(buffer: list[dict]) -> list[str]:
    lines = ["On the replay buffer (the final networks, in collection order):", ""]
    lines += [
        "| transitions | keep head's slope says brake | summed heads' slope says brake "
        "| summed slope, mean / median | keep-lane accel, actor | stored, mean (std) |",
        "|---|---|---|---|---|---|",
    ]
    for b in buffer:
        lines.append(
            f"| {b['transitions'][0]:,}-{b['transitions'][1]:,} | {b['own_slope_brakes']:.2f} "
            f"| {b['summed_slope_brakes']:.2f} | {b['summed_slope_mean']:+.3f} / "
            f"{b['summed_slope_median']:+.3f} | {b['actor_accel']:+.3f} "
            f"| {b['stored_accel_mean']:+.3f} ({b['stored_accel_std']:.3f}) |"
        )
    return lines


def _last_second(groups: dict, key: str) -> float:
    near = [groups["1-5"], groups["6-10"]]
    steps = sum(g["steps"] for g in near)
    return sum(g["steps"] * g[key] for g in near) / steps if steps else float("nan")


def summary_table(results: list[dict]) -> str:
    """One line per run: collisions, the actor's live units and keep-lane acceleration
    spread, and over the last second before the collisions (1-10 decisions) the critic's
    foresight, Q - G, how often it values full braking above the choice, and the keep-lane
    acceleration the actor gives against the critic's best."""
    header = (
        "| run | collided routes | live units (layer 1, layer 2) | keep-lane accel std "
        "| foresight | Q - G, last second | full braking preferred, last second "
        "| keep-lane accel: actor / critic's best, last second |"
    )
    lines = [header, "|---|---|---|---|---|---|---|---|"]
    for r in results:
        g, live = r["groups"], r["actor"]["live_units"]
        gap = _last_second(g, "q") - _last_second(g, "return")
        foresight = "n/a" if r["foresight"] is None else f"{r['foresight']:.2f}"
        keep_std = r["actor"]["output_std"][KEEP * len(r["actor"]["output_std"]) // 3 + ACCEL]
        lines.append(
            f"| {r['run']} | {r['collided']} / {r['routes']} "
            f"| {', '.join(f'{a} / {b}' for a, b in live)} | {keep_std:.3f} | {foresight} "
            f"| {gap:+.1f} | {_last_second(g, 'braking_preferred'):.2f} "
            f"| {_last_second(g, 'actor_accel'):+.2f} / "
            f"{_last_second(g, 'critic_best_accel'):+.2f} |"
        )
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="decision run folders")
    parser.add_argument("--routes", type=int, default=100, help="the first N test routes")
    parser.add_argument("--ground-truth", action="store_true", help="true surroundings")
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument(
        "--summary", action="store_true", help="RUNS are --json outputs: their summary table"
    )
    parser.add_argument(
        "--buffer-only", action="store_true", help="only the slopes on the replay buffer"
    )
    arguments = parser.parse_args(argv)
    if arguments.summary:
        print(summary_table([r for f in arguments.runs for r in json.loads(f.read_text())]))
        return
    if arguments.buffer_only:
        for run in arguments.runs:
            buffer = buffer_slopes(run)
            print(f"{run}:\n\n" + ("\n".join(buffer_lines(buffer)) if buffer else "no checkpoint"))
            print(flush=True)
        return
    for run in arguments.runs:
        if not (run / "policy.pt").is_file() or not (run / "config_effective.yaml").is_file():
            parser.exit(
                2, f"error: {run} is not a decision run (policy.pt, config_effective.yaml)\n"
            )
    results = []
    for run in arguments.runs:
        results.append(analyse(run, arguments.routes, arguments.ground_truth))
        print(report(results[-1]) + "\n", flush=True)
    print(summary_table(results))
    if arguments.json:
        arguments.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main(sys.argv[1:])
