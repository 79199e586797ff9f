"""Any parameterized-action gymnasium environment, ready for the agents and for torchrl.

The agents need ``Dict(lane=Discrete(K), params=Box(-1, 1, (K, P)))`` actions and a
``Dict(observation=Box, action_mask=MultiBinary(K))`` observation. :func:`check_spaces`
names what does not fit; :class:`WithActionMask` gives a Box-observation environment an
all-allowed mask; :func:`to_torchrl` wraps it with torchrl's GymWrapper (a Dict action works
there, a Tuple does not) and reads ``info["executed_params"]`` where the environment
reports it; :func:`process_collector` steps one in its own process beside the learner.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces


def check_spaces(env: gym.Env) -> tuple[int, int, int]:
    """(observation size, K, P) of a fitting environment; a clear error otherwise."""
    action = env.action_space
    expected = "Dict(lane=Discrete(K), params=Box(-1, 1, (K, P)))"
    if not isinstance(action, spaces.Dict) or set(action.spaces) != {"lane", "params"}:
        raise ValueError(f"action space {action}: the agents need {expected}")
    lane, params = action["lane"], action["params"]
    if not isinstance(lane, spaces.Discrete) or not isinstance(params, spaces.Box):
        raise ValueError(f"action space {action}: the agents need {expected}")
    if params.shape[:1] != (lane.n,) or len(params.shape) != 2:
        raise ValueError(f"params has shape {params.shape}: expected (K, P) with K = {lane.n}")
    if not (np.allclose(params.low, -1.0) and np.allclose(params.high, 1.0)):
        raise ValueError("params must be bounded in [-1, 1] (tanh actors, inverting gradients)")
    observation = env.observation_space
    if isinstance(observation, spaces.Dict):
        if "observation" not in observation.spaces:
            raise ValueError(f"observation space {observation}: needs an 'observation' Box")
        observation = observation["observation"]
    if not isinstance(observation, spaces.Box) or len(observation.shape) != 1:
        raise ValueError(f"observation {observation}: the agents need a flat Box")
    return int(observation.shape[0]), int(lane.n), int(params.shape[1])


class WithActionMask(gym.ObservationWrapper):
    """A Box observation as Dict(observation, action_mask) with every choice allowed."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        choices = int(env.action_space["lane"].n)
        self._mask = np.ones(choices, dtype=np.int8)
        self.observation_space = spaces.Dict(
            {"observation": env.observation_space, "action_mask": spaces.MultiBinary(choices)}
        )

    def observation(self, observation):
        return {"observation": np.asarray(observation, dtype=np.float32), "action_mask": self._mask}


def prepare(env: gym.Env) -> gym.Env:
    """``env`` with the observation the agents read (checked)."""
    check_spaces(env)
    if not isinstance(env.observation_space, spaces.Dict):
        env = WithActionMask(env)
    return env


def to_torchrl(env: gym.Env):
    """torchrl's GymWrapper of a prepared environment (reads executed_params when there)."""
    from torchrl.data import Unbounded
    from torchrl.envs import GymWrapper
    from torchrl.envs.gym_like import default_info_dict_reader

    env = prepare(env)
    wrapped = GymWrapper(env, categorical_action_encoding=True)
    if getattr(env.unwrapped, "reports_executed_params", False):
        shape = env.action_space["params"].shape
        wrapped.set_info_dict_reader(
            default_info_dict_reader(
                ["executed_params"], spec={"executed_params": Unbounded(shape)}
            )
        )
    return wrapped


def process_collector(make_env, policy, frames_per_batch: int):
    """torchrl's collector stepping ``make_env()`` in one worker process, asynchronously.

    The worker acts with the learner's weights and frame count as they change: they live in
    shared memory and the worker reads them in place (``atomic=False``, torchrl 0.15's
    behaviour, named here because 0.16 makes atomic copies the default, which would freeze
    the worker's policy until an explicit push). So nothing is pushed, and which weights act
    at which step depends on timing: runs in this mode are not reproducible step for step.
    """
    from torchrl.collectors import Collector
    from torchrl.weight_update import SharedMemWeightSyncScheme

    return Collector(
        [EndsWithParent(make_env)],
        policy,
        backend="process",
        num_collectors=1,
        sync=False,
        frames_per_batch=frames_per_batch,
        weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=False)},
    )


class EndsWithParent:
    """``make_env`` for a worker process that ends when its parent does.

    A learner killed with SIGKILL cannot shut its collector down, and the worker (a
    multiprocessing child) would live on, orphaned; called in the worker, this starts a
    daemon thread that exits the process once it has been re-parented (its parent died).
    Called in a main process (no multiprocessing parent), it only makes the env.
    """

    POLL_S = 1.0

    def __init__(self, make_env) -> None:
        self.make_env = make_env

    def __call__(self):
        if multiprocessing.parent_process() is not None:
            _watch_parent(self.POLL_S)
        return self.make_env()


_watching = threading.Event()


def _watch_parent(poll_s: float) -> None:
    if _watching.is_set():
        return
    _watching.set()
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)  # orphaned: nobody will read what this worker collects

    threading.Thread(target=watch, name="enead-parent-watch", daemon=True).start()
