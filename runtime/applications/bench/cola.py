"""Bench group `cola`: the cost of one online adaptation step, next to one policy forward pass.

* `adapt_step_ms` (median) and `adapt_step_ms_p99`: one CLO step of the agent (draw M=64 K=10
  fragments from the shipped D_z, CG with Fisher-vector products, line search) at states recorded
  from real crosswalk driving, with the shipped network. Goal <= 5 ms.
* the same for NUMERLA (fragments carry the rules' masks);
* `adapt_step_default_ms`: one CLO step with the agent's own defaults (K=15, see `runtime.learning.agent`);
* `act_mean_ms` per control step of the COLA agent with its defaults (adapts every `adapt_every`
  steps, every `adapt_every_seen` once the pedestrian / light is sensed: what an episode pays).

The baseline is one forward pass of the shipped policy on a single state (torch, no_grad), timed in
the same run on the same states.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from runtime.applications.bench import BenchResult

RULES = Path(__file__).resolve().parents[3] / "rules" / "crosswalk.ssc"


def _states(n: int) -> list[tuple[np.ndarray, dict]]:
    import gymnasium as gym

    import runtime  # noqa: F401

    env = gym.make("numerla/Crosswalk-v0", config={"gap": 25, "behaviour": "jaywalking"})
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=0)
    out = []
    while len(out) < n:
        out.append((obs.astype(np.float64), info))
        obs, _, term, trunc, info = env.step(int(rng.integers(7)))
        if term or trunc:
            obs, info = env.reset(seed=int(rng.integers(1 << 30)))
    return out


def _ms(samples: list[float]) -> tuple[float, float]:
    arr = np.asarray(samples) * 1e3
    return float(np.median(arr)), float(np.percentile(arr, 99))


def run(quick: bool) -> list[BenchResult]:
    import torch

    from runtime.learning.agent import Agent
    from runtime.learning.cola.policy import load_policy

    torch.set_num_threads(1)
    n = 200 if quick else 1000
    states = _states(n)
    policy = load_policy()
    cola = Agent("cola", samples=64, horizon=10)
    numerla = Agent("numerla", rules=RULES, samples=64, horizon=10)
    default = Agent("cola")
    clock = time.perf_counter

    fwd: list[float] = []
    adapt: list[float] = []
    adapt_numerla: list[float] = []
    adapt_default: list[float] = []
    with torch.no_grad():
        for obs, _ in states[:20]:  # warm-up
            policy(torch.as_tensor(obs, dtype=torch.float32)[None])
            cola.adapt(obs)
        for obs, _ in states:  # interleaved, so that noise hits all figures alike
            x = torch.as_tensor(obs, dtype=torch.float32)[None]
            t = clock()
            policy(x)
            fwd.append(clock() - t)
            t = clock()
            cola.adapt(obs)
            adapt.append(clock() - t)
            t = clock()
            numerla.adapt(obs)
            adapt_numerla.append(clock() - t)
            t = clock()
            default.adapt(obs)
            adapt_default.append(clock() - t)

    act: list[float] = []
    default.reset(0)
    for obs, info in states:
        t = clock()
        default.act(obs, info)
        act.append(clock() - t)

    f_med, _ = _ms(fwd)
    a_med, a_p99 = _ms(adapt)
    n_med, n_p99 = _ms(adapt_numerla)
    d_med, _ = _ms(adapt_default)
    act_med = float(np.mean(act) * 1e3)
    base = dict(group="cola", unit="ms", baseline=f_med, baseline_name="policy forward (torch, 1 state)")
    return [
        BenchResult(name="adapt_step_ms", value=a_med, goal="<= 5 ms (M=64, K=10)", **base),
        BenchResult(name="adapt_step_ms_p99", value=a_p99, goal="<= 5 ms (M=64, K=10)", **base),
        BenchResult(name="adapt_step_numerla_ms", value=n_med, **base),
        BenchResult(name="adapt_step_numerla_ms_p99", value=n_p99, **base),
        BenchResult(name="adapt_step_default_ms", value=d_med, goal=f"agent defaults (M={default.config.samples}, K={default.config.horizon})", **base),
        BenchResult(
            name="act_mean_ms", value=act_med, **base,
            goal=f"mean over steps, adapt_every={default.config.adapt_every}/{default.config.adapt_every_seen} (unsensed/sensed)",
        ),  # fmt: skip
        BenchResult(name="policy_forward_ms", value=f_med, unit="ms", group="cola"),
    ]
