"""Running episodes: one chunk of a plan in one process (local pool or Ray task alike)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

from runtime.experiment.plan import EpisodeSpec

DEFAULT_RULES = Path(__file__).resolve().parents[2] / "rules" / "crosswalk.ssc"


@dataclass(frozen=True)
class EpisodeResult:
    scenario: str
    task: int
    method: str
    index: int
    env_seed: int
    reward: float
    collision: bool
    arrived: bool
    steps: int
    time_s: float  # simulated seconds until the episode ended
    interventions: int


def _make_agent(method: str, rules: Path):
    from runtime.agent import Agent

    return Agent(method=method, rules=rules if method == "numerla" else None)


def _make_env(scenario: str, task: int):
    import gymnasium as gym

    import runtime  # noqa: F401  (registers numerla/Crosswalk-v0)

    return gym.make("numerla/Crosswalk-v0", config={"gap": task, "behaviour": scenario})


def run_chunk(chunk: list[EpisodeSpec], rules: str | None = None) -> list[dict[str, Any]]:
    """Run every episode of a chunk (all of one cell); returns plain dicts (picklable, JSON-ready)."""
    import torch

    torch.set_num_threads(1)  # one core per worker: the pool, not torch, parallelises
    if not chunk:
        return []
    first = chunk[0]
    env = _make_env(first.scenario, first.task)
    agent = _make_agent(first.method, Path(rules) if rules else DEFAULT_RULES)
    out = [asdict(run_episode(env, agent, spec)) for spec in chunk]
    env.close()
    return out


def run_episode(env, agent, spec: EpisodeSpec, on_step: Callable[[Any], None] | None = None) -> EpisodeResult:
    obs, info = env.reset(seed=spec.env_seed)
    agent.reset(seed=spec.agent_seed)
    total, steps, interventions = 0.0, 0, 0
    dt = 1.0 / float(env.unwrapped.config.get("policy_frequency", 10))
    while True:
        action = agent.act(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        interventions += int(bool(getattr(agent, "last_intervened", False)))
        if on_step is not None:
            on_step(info)
        if terminated or truncated:
            break
    return EpisodeResult(
        scenario=spec.scenario,
        task=spec.task,
        method=spec.method,
        index=spec.index,
        env_seed=spec.env_seed,
        reward=total,
        collision=bool(info.get("collision", False)),
        arrived=bool(info.get("arrived", False)),
        steps=steps,
        time_s=steps * dt,
        interventions=interventions,
    )
