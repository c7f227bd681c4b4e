"""A full-throttle agent on highway-env with continuous acceleration, with and without the shield.

highway-fast-v0 with `ContinuousAction` (longitudinal only: the env's action is one number in
[-1, 1], an acceleration of -5..5 m/s^2). The rules (`examples/highway_continuous.ssc`) speak in
m/s^2; the monitor's `units={"accel": (0.2, 0.0)}` maps them to the env's units, so the shield
clips the agent's env action into the allowed interval. Prints crash rate, mean speed and
interventions for N seeded episodes of each:

    python examples/highway_continuous.py --episodes 10 --seed 0 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as gym  # noqa: E402
import highway_env  # noqa: E402,F401  (registers highway-fast-v0)
import numpy as np  # noqa: E402

RULES = Path(__file__).resolve().parent / "highway_continuous.ssc"
CONFIG = {"action": {"type": "ContinuousAction", "lateral": False}}
UNITS = {"accel": (0.2, 0.0)}  # env value in [-1, 1] = 0.2 * acceleration in m/s^2


def run(episodes: int, seed: int, shielded: bool) -> dict[str, Any]:
    """Episode i is seeded `seed + i`; the agent always asks for full throttle (env action 1.0)."""
    from runtime import Monitor, SafetyShield
    from runtime.highway_features import HighwayFeatures

    env: gym.Env = gym.make("highway-fast-v0", config=CONFIG)
    monitor = None
    if shielded:
        monitor = Monitor.from_file(RULES, units=UNITS)
        env = SafetyShield(env, monitor, features=HighwayFeatures(env))
    crashes, steps, interventions, speeds = 0, 0, 0, []
    for i in range(episodes):
        env.reset(seed=seed + i)
        done, info = False, {}
        while not done:
            _, _, terminated, truncated, info = env.step(np.array([1.0], dtype=np.float32))
            speeds.append(float(info["speed"]))
            steps += 1
            interventions += int(info.get("shield_intervened", 0.0) > 0)
            done = terminated or truncated
        crashes += bool(info["crashed"])
    env.close()
    out: dict[str, Any] = {"episodes": episodes, "crash_rate": crashes / episodes, "steps": steps,
                           "mean_speed": float(np.mean(speeds)) if speeds else 0.0}
    if monitor is not None:
        out |= {"interventions": interventions, "fallbacks": monitor.stats.fallbacks}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    args = parser.parse_args(argv)
    bare, shield = run(args.episodes, args.seed, False), run(args.episodes, args.seed, True)
    print(f"highway-fast-v0 (ContinuousAction), full throttle, {args.episodes} episodes from seed {args.seed}")
    print(f"{'':12}{'crash rate':>12}{'mean speed':>12}{'interventions':>15}")
    print(f"{'unshielded':12}{bare['crash_rate']:>12.1%}{bare['mean_speed']:>12.2f}{'-':>15}")
    print(f"{'shielded':12}{shield['crash_rate']:>12.1%}{shield['mean_speed']:>12.2f}{shield['interventions']:>15d}")
    if args.json is not None:
        from numerla_dsl.atomic_write import atomic_write_text

        atomic_write_text(args.json, json.dumps({"unshielded": bare, "shielded": shield}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
