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
    adaptations: int = 0  # CLO steps taken
    accepted: int = 0  # of which the line search accepted
    kl_accepted: float = 0.0  # sum of the accepted steps' KL


def _make_agent(method: str, rules: Path, env: str = "highway"):
    from runtime.agent import RULED, Agent
    from runtime.envs import get_env

    choice = get_env(env)
    return Agent(
        method=method, rules=rules if method in RULED else None,
        policy_path=choice.policy_path, data_path=choice.data_path,
    )  # fmt: skip


def _make_env(scenario: str, task: int, env: str = "highway"):
    from runtime.envs import get_env

    return get_env(env).make(task, scenario)


def run_chunk(chunk: list[EpisodeSpec], rules: str | None = None) -> list[dict[str, Any]]:
    """Run every episode of a chunk (all of one cell); returns plain dicts (picklable, JSON-ready)."""
    import torch

    torch.set_num_threads(1)  # one core per worker: the pool, not torch, parallelises
    if not chunk:
        return []
    first = chunk[0]
    env = _make_env(first.scenario, first.task, first.env)
    agent = _make_agent(first.method, Path(rules) if rules else DEFAULT_RULES, first.env)
    try:
        return [asdict(run_episode(env, agent, spec)) for spec in chunk]
    finally:
        env.close()  # a SUMO env holds the process's one libsumo simulation until closed


def run_episode(env, agent, spec: EpisodeSpec, on_step: Callable[[Any], None] | None = None) -> EpisodeResult:
    obs, info = env.reset(seed=spec.env_seed)
    agent.reset(seed=spec.agent_seed)
    total, steps, interventions = 0.0, 0, 0
    counts = (getattr(agent, "adaptations", 0), getattr(agent, "accepted", 0), getattr(agent, "kl_accepted", 0.0))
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
        adaptations=getattr(agent, "adaptations", 0) - counts[0],
        accepted=getattr(agent, "accepted", 0) - counts[1],
        kl_accepted=getattr(agent, "kl_accepted", 0.0) - counts[2],
    )
