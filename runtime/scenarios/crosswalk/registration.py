"""Registers the crosswalk environment with gymnasium (cheap: the entry point is a string)."""

from __future__ import annotations

ENV_ID = "numerla/Crosswalk-v0"


def register_envs() -> None:
    import gymnasium as gym  # here, not at the top: `runtime` registers from gymnasium's import hook

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="runtime.scenarios.crosswalk.env:CrosswalkEnv")
