"""Running episodes: one chunk of a plan in one process (local pool or Ray task alike)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

from runtime.applications.experiment.plan import EpisodeSpec

DEFAULT_RULES = Path(__file__).resolve().parents[3] / "rules" / "crosswalk.ssc"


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
    switches: int = 0  # mode switches within the episode (non-stationary scenarios)
    mode_trace: str = ""  # "mode@step ..." : the initial mode and every switch, by decision step
    # the simulator's collision verdict differs from our geometric overlap test (SUMO; else False)
    collision_disagreement: bool = False


def _make_agent(spec: EpisodeSpec, rules: Path):
    from runtime.learning.agent import RULED, Agent
    from runtime.scenarios.envs import get_env

    choice = get_env(spec.env)
    agent = Agent(
        method=spec.method, rules=rules if spec.method in RULED else None,
        policy_path=spec.policy or choice.policy_path, data_path=spec.data or choice.data_path,
        **dict(spec.overrides),
    )  # fmt: skip
    if spec.chain is not None:  # the belief predicts and forecasts through the env's p_z
        agent.set_transition(spec.chain.array, spec.chain.modes)
    return agent


def _make_env(spec: EpisodeSpec):
    from runtime.scenarios.envs import get_env

    config = {} if spec.noise is None else {"sensor_noise": dict(zip(("distance", "speed", "dropout"), spec.noise))}
    if spec.chain is None:
        return get_env(spec.env).make(spec.task, spec.scenario, **config)
    return get_env(spec.env).make(spec.task, spec.chain.initial, **spec.chain.env_config(), **config)


def run_chunk(chunk: list[EpisodeSpec], rules: str | None = None) -> list[dict[str, Any]]:
    """Run every episode of a chunk (all of one cell); returns plain dicts (picklable, JSON-ready)."""
    import torch

    torch.set_num_threads(1)  # one core per worker: the pool, not torch, parallelises
    if not chunk:
        return []
    first = chunk[0]
    env = _make_env(first)
    agent = _make_agent(first, Path(rules) if rules else DEFAULT_RULES)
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
    mode = info.get("true_mode")
    trace = [f"{mode}@0"] if mode is not None else []
    while True:
        action = agent.act(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        interventions += int(bool(getattr(agent, "last_intervened", False)))
        if info.get("true_mode", mode) != mode:
            mode = info["true_mode"]
            trace.append(f"{mode}@{steps}")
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
        switches=max(len(trace) - 1, 0),
        mode_trace=" ".join(trace),
        collision_disagreement=_verdicts_differ(info.get("collision_check")),
    )


def _verdicts_differ(check: dict | None) -> bool:
    return check is not None and bool(check["sumo"]) != bool(check["geometric"])
