"""Bench group `overhead`: what the runtime monitor costs a control loop.

* the per-step cost of `SafetyShield` as a fraction of the bare crosswalk env step (goal <= 5%),
  with `rules/crosswalk.ssc`, for two policies: uniformly random proposals (about half of them
  are replaced) and a compliant policy (it proposes what the shield executed for the random one,
  so nothing is replaced). The bare env replays the executed actions on the same seeds, so all
  three drive the very same trajectories and the difference is the wrapper alone; the runs
  alternate in blocks and each figure is the median over the blocks (these machines are noisy);
* the same cost on highway-env's own `highway-fast-v0` with `rules/highway.ssc` and its feature
  binding (`runtime.embedding.highway_features`), for scale: there the simulator dominates;
* the latency of `Monitor.decide` and `Monitor.filter`, median and p99 per call, over modes
  recorded from real crosswalk driving; the baseline is the compiled function alone
  (`Ruleset.decide`) on the same modes, so the ratio is the monitor's own overhead.
"""

from __future__ import annotations

import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from runtime.applications.bench import BenchResult

RULES = Path(__file__).resolve().parents[3] / "rules" / "crosswalk.ssc"
CONFIG = {"gap": 25, "behaviour": "jaywalking"}


def _block(env: gym.Env, actions: list[int], seed: int) -> float:
    """Seconds per step over one block (resets included, as in a training loop)."""
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / len(actions)


def _executed(shield: gym.Env, proposals: list[int], seed: int) -> list[int]:
    """The actions the shield executes for these proposals (an untimed recording pass)."""
    shield.reset(seed=seed)
    out = []
    for a in proposals:
        _, _, terminated, truncated, info = shield.step(a)
        out.append(int(info["shield"]["applied"]))
        if terminated or truncated:
            shield.reset()
    return out


def _recorded_modes(n: int) -> list[dict]:
    from runtime.scenarios.crosswalk.env import CrosswalkEnv

    env = CrosswalkEnv(config=CONFIG)
    rng = np.random.default_rng(0)
    _, info = env.reset(seed=0)
    modes = []
    while len(modes) < n:
        modes.append(dict(info["mode"]))
        _, _, terminated, truncated, info = env.step(int(rng.integers(7)))
        if terminated or truncated:
            _, info = env.reset(seed=int(rng.integers(1 << 30)))
    return modes


def _latencies(call, args: list) -> np.ndarray:
    clock = time.perf_counter_ns
    out = np.empty(len(args), dtype=np.int64)
    for i, a in enumerate(args):
        t = clock()
        call(a)
        out[i] = clock() - t
    return out / 1000.0  # microseconds


def _highway(quick: bool) -> BenchResult:
    """On highway-fast-v0 a step takes milliseconds, so a difference of two timed runs is noise;
    instead the shield's own work (feature binding, decision, filter) is timed inside the loop."""
    import highway_env  # noqa: F401  (registers highway-fast-v0)

    from runtime.embedding.highway_features import HighwayFeatures
    from runtime.embedding.monitor import Monitor

    steps = 40 if quick else 300
    env = gym.make("highway-fast-v0")
    features = HighwayFeatures(env)
    monitor = Monitor.from_file(RULES.with_name("highway.ssc"))
    rng = np.random.default_rng(2)
    obs, info = env.reset(seed=0)
    clock = time.perf_counter
    shield_s = env_s = 0.0
    for _ in range(steps):
        t0 = clock()
        pending = monitor.assess_from(features, obs, info)
        action, _ = monitor.enforce(pending, int(rng.integers(5)))
        t1 = clock()
        obs, _, terminated, truncated, info = env.step(action)
        t2 = clock()
        shield_s += t1 - t0
        env_s += t2 - t1
        if terminated or truncated:
            obs, info = env.reset()
    return BenchResult(
        group="overhead",
        name="shield work per step, highway-fast-v0 (binding + decide + filter; ratio = fraction)",
        value=shield_s / steps * 1e6,
        unit="us/step",
        baseline=env_s / steps * 1e6,
        baseline_name="highway-fast-v0 step",
        goal="ratio <= 0.05",
    )


def run(quick: bool) -> list[BenchResult]:
    import numerla_dsl
    from runtime.scenarios.crosswalk.env import CrosswalkEnv
    from runtime.embedding.monitor import Monitor
    from runtime.embedding.shield import SafetyShield

    ruleset = numerla_dsl.load(RULES)
    results: list[BenchResult] = []

    # -- wrapper cost per step, bare vs shielded, alternating blocks
    steps = 2_000 if quick else 10_000
    blocks = 3 if quick else 9
    bare_env = CrosswalkEnv(config=CONFIG)
    shield_env = SafetyShield(CrosswalkEnv(config=CONFIG), Monitor(ruleset))
    rng = np.random.default_rng(0)
    proposals = [rng.integers(7, size=steps).tolist() for _ in range(blocks)]
    executed = [_executed(shield_env, proposals[b], seed=b) for b in range(blocks)]
    bare, randomly, compliant = [], [], []
    for b in range(blocks):
        runs = [
            (bare_env, executed[b], bare),
            (shield_env, proposals[b], randomly),
            (shield_env, executed[b], compliant),
        ]
        for env, actions, sink in runs[b % 3 :] + runs[: b % 3]:
            sink.append(_block(env, actions, seed=b))
    bare_us = float(np.median(bare)) * 1e6
    for label, times in (("random proposals", randomly), ("compliant proposals", compliant)):
        shield_us = float(np.median(times)) * 1e6
        results.append(
            BenchResult(
                group="overhead",
                name=f"SafetyShield step, {label} (crosswalk, rules/crosswalk.ssc)",
                value=shield_us,
                unit="us/step",
                baseline=bare_us,
                baseline_name="bare CrosswalkEnv step",
            )
        )
        results.append(
            BenchResult(
                group="overhead",
                name=f"shield overhead per step, {label} (ratio = fraction of the bare step)",
                value=shield_us - bare_us,
                unit="us/step",
                baseline=bare_us,
                baseline_name="bare CrosswalkEnv step",
                goal="ratio <= 0.05",
            )
        )

    # -- the same on highway-fast-v0 (feature binding included)
    results.append(_highway(quick))

    # -- decide / filter latency on recorded modes
    n = 5_000 if quick else 50_000
    modes = _recorded_modes(n)
    monitor = Monitor(ruleset)
    proposals = np.random.default_rng(1).integers(7, size=n).tolist()
    pairs = list(zip(modes, proposals))
    for _ in range(2):  # warm up (generated code, caches)
        _latencies(ruleset.decide, modes[:1000])
        _latencies(monitor.decide, modes[:1000])
    base = _latencies(ruleset.decide, modes)
    decide = _latencies(monitor.decide, modes)
    filt = _latencies(lambda p: monitor.filter(p[0], p[1]), pairs)
    for label, values in (("Monitor.decide", decide), ("Monitor.filter (random proposals)", filt)):
        for stat, q in (("median", 50), ("p99", 99)):
            results.append(
                BenchResult(
                    group="overhead",
                    name=f"{label} latency, {stat}",
                    value=float(np.percentile(values, q)),
                    unit="us",
                    baseline=float(np.percentile(base, q)),
                    baseline_name=f"Ruleset.decide {stat}",
                )
            )
    return results
