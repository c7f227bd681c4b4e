"""Bench group `sumo`: decision steps per second of `numerla/SumoCrosswalk-v0` next to
`numerla/Crosswalk-v0` (highway-env), measured in the same run.

The same loop as the `env` group (uniformly random actions, a reset whenever an episode ends,
resets included: every SUMO reset reloads and reseeds the simulation), gap 35, jaywalking. SUMO is
measured through libsumo (in process) and through TraCI (a `sumo` process per env, what PPO uses to
step six envs at once). The issue's budget: the full SUMO reproduction (3 methods x 2 behaviours x 3
tasks x 1000 episodes) in 30 minutes on 2 cores.
"""

from __future__ import annotations

import gymnasium as gym

from runtime.applications.bench import BenchResult
from runtime.applications.bench.env import _steps_per_second

CONFIG = {"gap": 35, "behaviour": "jaywalking"}


def run(quick: bool) -> list[BenchResult]:
    import runtime  # noqa: F401  (registers both envs)

    highway_steps, sumo_steps = (3_000, 1_000) if quick else (30_000, 10_000)
    highway = gym.make("numerla/Crosswalk-v0", config=CONFIG)
    baseline = max(_steps_per_second(highway, highway_steps, seed) for seed in range(1 if quick else 3))
    highway.close()
    results = []
    for connection, steps in (("libsumo", sumo_steps), ("traci", sumo_steps // 4)):
        env = gym.make("numerla/SumoCrosswalk-v0", config={**CONFIG, "connection": connection})
        try:
            value = max(_steps_per_second(env, steps, seed) for seed in range(1 if quick else 3))
        finally:
            env.close()
        results.append(
            BenchResult(
                group="sumo",
                name=f"SumoCrosswalk-v0 steps/s ({connection})",
                value=value,
                unit="steps/s",
                baseline=baseline,
                baseline_name="Crosswalk-v0 (highway-env) steps/s",
                goal="full reproduction (18,000 episodes) <= 30 min on 2 cores",
            )
        )
    return results
