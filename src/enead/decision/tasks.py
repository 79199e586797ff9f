"""A small parameterized-action task beside the driving env: ``enead/ParamTarget-v0``.

The agents are generic (any ``Dict(lane=Discrete(K), params=Box(-1, 1, (K, P)))`` env); this
task checks that they learn something other than driving, in seconds:

    python -m enead.train +experiment=decision_gym agent=pdqn   # docs/decision.md

s ~ U(-1, 1)^2; the right choice is 1 when s_1 > 0, else 0; its parameter should be s_0
(choice 0) or -s_0 (choice 1). A right choice earns (1 - (p - target)^2) / steps, a wrong one
-0.5 / steps; an episode is ``steps`` decisions (a new state each), and with ``wrong_ends`` a
wrong choice ends it at once (terminated, as a collision ends a drive: what the rewards after
it would have been is not paid, so a return-maximising agent must not learn to end early).
The optimal return is 1.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

WRONG_REWARD = -0.5


class ParamTarget(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, steps: int = 1, wrong_ends: bool = False) -> None:
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
            raise ValueError(f"ParamTarget steps = {steps!r}: expected an integer >= 1")
        self.steps, self.wrong_ends = steps, bool(wrong_ends)
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Dict(
            {"lane": spaces.Discrete(2), "params": spaces.Box(-1.0, 1.0, (2, 1), np.float32)}
        )
        self.state = np.zeros(2, np.float32)
        self.step_index = 0

    def _draw(self) -> np.ndarray:
        self.state = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return self.state

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.step_index = 0
        return self._draw().copy(), {}

    def step(self, action):
        choice, params = int(action["lane"]), np.asarray(action["params"])
        right = int(self.state[1] > 0)
        target = self.state[0] if right == 0 else -self.state[0]
        hit = choice == right
        reward = (1.0 - float(params[choice, 0] - target) ** 2) if hit else WRONG_REWARD
        self.step_index += 1
        terminated = self.step_index >= self.steps or (self.wrong_ends and not hit)
        observation = (self.state if terminated else self._draw()).copy()
        return observation, reward / self.steps, terminated, False, {"right": hit}
