"""Registers the SUMO crosswalk environment with gymnasium (cheap: nothing of SUMO is imported)."""

from __future__ import annotations

ENV_ID = "numerla/SumoCrosswalk-v0"


def register_envs() -> None:
    import gymnasium as gym  # here, not at the top: `runtime` registers from gymnasium's import hook

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="runtime.scenarios.sumo_crosswalk.env:SumoCrosswalkEnv")
