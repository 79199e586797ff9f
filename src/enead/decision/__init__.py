"""Robust decision: the parameterized-action driving environment and the P-DQN family.

Registered gymnasium ids: ``enead/Driving-v0`` (SUMO backend) and ``enead/DrivingHighway-v0``
(highway-env backend); keyword arguments go to :class:`enead.decision.env.DrivingEnv`.
``enead/ParamTarget-v0``: a small parameterized-action task for the agents on their own
(enead.decision.tasks; keyword arguments ``steps`` and ``wrong_ends``).
"""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = {"sumo": "enead/Driving-v0", "highway": "enead/DrivingHighway-v0"}
PARAM_TARGET_ID = "enead/ParamTarget-v0"


def _register() -> None:
    for backend, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point="enead.decision.env:DrivingEnv",
                kwargs={"settings": {"backend": backend}},
            )
    if PARAM_TARGET_ID not in gym.registry:
        gym.register(PARAM_TARGET_ID, entry_point="enead.decision.tasks:ParamTarget")


_register()
