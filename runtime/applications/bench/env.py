"""Bench group `env`: crosswalk decision steps per second, next to highway-env's `highway-fast-v0`.

Both run in the same process on one core, without rendering, with uniformly random actions and a
reset whenever an episode ends (resets are included in the time). The goal is >= 5000 crosswalk
decision steps per second.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from runtime.applications.bench import BenchResult

GOAL = ">= 5000 steps/s"


def _steps_per_second(env: gym.Env, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    n_actions = int(env.action_space.n)
    actions = rng.integers(n_actions, size=steps)
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def run(quick: bool) -> list[BenchResult]:
    import highway_env  # noqa: F401  (registers highway-fast-v0)

    import runtime  # noqa: F401  (registers numerla/Crosswalk-v0)
    from runtime.scenarios.crosswalk.env import CrosswalkEnv

    cw_steps = 5_000 if quick else 50_000
    hw_steps = 100 if quick else 600
    highway = gym.make("highway-fast-v0")
    baseline = _steps_per_second(highway, hw_steps)
    highway.close()
    results = []
    for name, env in (
        ("crosswalk steps/s (CrosswalkEnv)", CrosswalkEnv(config={"gap": 35, "behaviour": "jaywalking"})),
        (
            "crosswalk steps/s (gymnasium.make, wrappers)",
            gym.make("numerla/Crosswalk-v0", config={"gap": 35, "behaviour": "jaywalking"}),
        ),
    ):
        value = max(_steps_per_second(env, cw_steps, seed) for seed in range(1 if quick else 3))
        env.close()
        results.append(
            BenchResult(
                group="env",
                name=name,
                value=value,
                unit="steps/s",
                baseline=baseline,
                baseline_name="highway-fast-v0 steps/s",
                goal=GOAL,
            )
        )
    return results
