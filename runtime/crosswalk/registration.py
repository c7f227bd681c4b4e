"""Registers the crosswalk environment with gymnasium (cheap: the entry point is a string)."""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "numerla/Crosswalk-v0"


def register_envs() -> None:
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="runtime.crosswalk.env:CrosswalkEnv")
