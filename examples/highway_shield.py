"""A stock highway-env agent with and without the NUMERLA shield.

Runs an agent on highway-env's own `highway-fast-v0` for N seeded episodes, first bare and then
behind `SafetyShield`, on the same episode seeds, and prints the crash rate, mean speed and
interventions of both:

    python examples/highway_shield.py --episodes 50 --seed 0 --agent faster --json out.json
    python examples/highway_shield.py --action continuous --episodes 10

`--action discrete` (the default): DiscreteMetaAction with `rules/highway.ssc`; agents `faster`
(always FASTER: aggressive, shows what the shield is for) and `random` (uniform over the five
meta-actions, seeded per episode). `--action continuous`: `ContinuousAction`, longitudinal only
(the env's action is one number in [-1, 1], an acceleration of -5..5 m/s^2) with
`examples/highway_continuous.ssc`, whose rules speak in m/s^2; the monitor's
`units={"accel": (0.2, 0.0)}` maps them to the env's units, so the shield clips the agent's env
action into the allowed interval; the agent always asks for full throttle. The JSON file holds
`{"unshielded": {"episodes", "crash_rate", "mean_speed", ...},
  "shielded": {"episodes", "crash_rate", "mean_speed", "interventions", ...}, ...}`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as gym  # noqa: E402
import highway_env  # noqa: E402,F401  (registers highway-fast-v0)
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RULES = ROOT / "rules" / "highway.ssc"
CONTINUOUS_RULES = ROOT / "examples" / "highway_continuous.ssc"
FASTER = 3  # DiscreteMetaAction index of FASTER
CONTINUOUS = {"action": {"type": "ContinuousAction", "lateral": False}}
UNITS = {"accel": (0.2, 0.0)}  # env value in [-1, 1] = 0.2 * acceleration in m/s^2


def run(episodes: int, seed: int, agent: str, shielded: bool, rules: Path = RULES,
        continuous: bool = False) -> dict[str, Any]:
    """Roll out `episodes` episodes (episode i is seeded `seed + i`) and summarise them."""
    from runtime import Monitor, SafetyShield
    from runtime.embedding.highway_features import HighwayFeatures

    env: gym.Env = gym.make("highway-fast-v0", config=CONTINUOUS) if continuous else gym.make("highway-fast-v0")
    monitor = None
    if shielded:
        monitor = Monitor.from_file(rules, units=UNITS) if continuous else Monitor.from_file(rules)
        env = SafetyShield(env, monitor, features=HighwayFeatures(env))
    crashes = 0
    speeds: list[float] = []
    steps = 0
    interventions = 0
    for i in range(episodes):
        rng = np.random.default_rng(seed + i)
        _, info = env.reset(seed=seed + i)
        done = False
        while not done:
            if continuous:
                action = np.array([1.0], dtype=np.float32)  # full throttle
            else:
                action = FASTER if agent == "faster" else int(rng.integers(env.action_space.n))
            _, _, terminated, truncated, info = env.step(action)
            speeds.append(float(info["speed"]))
            steps += 1
            interventions += int(info.get("shield_intervened", 0.0) > 0)
            done = terminated or truncated
        crashes += bool(info["crashed"])
    env.close()
    out: dict[str, Any] = {
        "episodes": episodes,
        "crash_rate": crashes / episodes if episodes else 0.0,
        "mean_speed": float(np.mean(speeds)) if speeds else 0.0,
        "steps": steps,
    }
    if shielded:
        assert monitor is not None
        out["interventions"] = interventions
        out["intervention_rate"] = interventions / steps if steps else 0.0
        out["fallbacks"] = monitor.stats.fallbacks
        out["interventions_per_rule"] = dict(monitor.stats.interventions_per_rule)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=20, help="episodes per run (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="episode i is seeded SEED + i")
    parser.add_argument("--action", choices=("discrete", "continuous"), default="discrete",
                        help="DiscreteMetaAction (default) or longitudinal ContinuousAction")
    parser.add_argument("--agent", choices=("faster", "random"), default="faster", help="(discrete) the agent")
    parser.add_argument("--rules", type=Path, default=None,
                        help="the rule file (default rules/highway.ssc; continuous: examples/highway_continuous.ssc)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    continuous = args.action == "continuous"
    if args.rules is None:
        args.rules = CONTINUOUS_RULES if continuous else RULES

    import numerla_dsl

    try:
        numerla_dsl.load(args.rules)
    except numerla_dsl.RulesetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot read {args.rules}: {exc}", file=sys.stderr)
        return 2

    bare = run(args.episodes, args.seed, args.agent, shielded=False, rules=args.rules, continuous=continuous)
    shield = run(args.episodes, args.seed, args.agent, shielded=True, rules=args.rules, continuous=continuous)
    agent = "full throttle (ContinuousAction)" if continuous else f"agent {args.agent!r}"
    print(f"highway-fast-v0, {agent}, {args.episodes} episodes from seed {args.seed}")
    print(f"{'':12}{'crash rate':>12}{'mean speed':>12}{'interventions':>15}")
    print(f"{'unshielded':12}{bare['crash_rate']:>12.1%}{bare['mean_speed']:>12.2f}{'-':>15}")
    print(f"{'shielded':12}{shield['crash_rate']:>12.1%}{shield['mean_speed']:>12.2f}{shield['interventions']:>15d}")
    if args.json is not None:
        from numerla_dsl.atomic_write import atomic_write_text

        result = {
            "env": "highway-fast-v0",
            "action": args.action,
            "agent": "full-throttle" if continuous else args.agent,
            "seed": args.seed,
            "rules": str(args.rules),
            "unshielded": bare,
            "shielded": shield,
        }
        atomic_write_text(args.json, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
