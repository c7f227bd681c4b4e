"""What a reproduce run executes: the grid of (scenario, task, method) cells and their episode seeds.

Every method sees the same environment seeds in a cell (common random numbers), so differences
between methods are not differences in pedestrian draws. Seeds derive from the run seed by
`numpy.random.SeedSequence`, so a run is reproduced exactly from `--seed`, whatever the worker count.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from runtime.applications.experiment.chains import ModeChain

SCENARIOS = ("well_behaved", "jaywalking")
TASKS = (15, 25, 35)
METHODS = ("rl", "rules_only", "rl_rules", "cola_paper", "cola", "numerla")  # = runtime.learning.agent.METHODS


@dataclass(frozen=True)
class EpisodeSpec:
    scenario: str
    task: int
    method: str
    index: int  # episode number inside the cell
    env_seed: int
    agent_seed: int
    env: str = "highway"  # runtime.scenarios.envs.ENVS key: the simulator it runs on
    chain: ModeChain | None = None  # the mode chain of a non-stationary scenario
    policy: str | None = None  # meta-policy file [default: the env's shipped one]
    data: str | None = None  # D_z file [default: the env's shipped one]
    noise: tuple[float, float, float] | None = None  # sensor noise: distance m, speed m/s, dropout p
    overrides: tuple[tuple[str, Any], ...] = ()  # AgentConfig fields for this run (a search's point)


@dataclass(frozen=True)
class Plan:
    seed: int
    episodes: int
    scenarios: tuple[str, ...] = SCENARIOS
    tasks: tuple[int, ...] = TASKS
    methods: tuple[str, ...] = METHODS
    env: str = "highway"  # runtime.scenarios.envs.ENVS key; the seeds do not depend on it
    chains: tuple[ModeChain, ...] = ()  # non-stationary scenarios, after the stationary ones
    policy: str | None = None
    data: str | None = None
    noise: tuple[float, float, float] | None = None  # the env's sensor_noise (distance, speed, dropout)
    overrides: tuple[tuple[str, Any], ...] = ()  # AgentConfig fields for every agent of the plan

    @property
    def all_scenarios(self) -> tuple[str, ...]:
        return self.scenarios + tuple(c.name for c in self.chains)

    def cells(self) -> list[tuple[str, int, str]]:
        return [(s, t, m) for s in self.all_scenarios for t in self.tasks for m in self.methods]

    def episode_specs(self) -> list[EpisodeSpec]:
        specs: list[EpisodeSpec] = []
        chains = {c.name: c for c in self.chains}
        for scenario in self.all_scenarios:
            for task in self.tasks:
                # One stream per (scenario, task): identical env seeds for every method.
                cell_key = [self.seed, _scenario_key(scenario), task]
                env_seeds = np.random.SeedSequence(cell_key).generate_state(self.episodes, dtype=np.uint32)
                agent_seeds = np.random.SeedSequence(cell_key + [1]).generate_state(self.episodes, dtype=np.uint32)
                for method in self.methods:
                    for i in range(self.episodes):
                        specs.append(
                            EpisodeSpec(
                                scenario, task, method, i, int(env_seeds[i]), int(agent_seeds[i]), self.env,
                                chains.get(scenario), self.policy, self.data, self.noise, self.overrides,
                            )  # fmt: skip
                        )
        return specs

    def chunks(self, size: int) -> list[list[EpisodeSpec]]:
        """Episodes grouped so that a chunk shares one env and one agent (cheap to set up)."""
        by_cell: dict[tuple[str, int, str], list[EpisodeSpec]] = {}
        for spec in self.episode_specs():
            by_cell.setdefault((spec.scenario, spec.task, spec.method), []).append(spec)
        out: list[list[EpisodeSpec]] = []
        for cell in by_cell.values():
            out.extend(cell[i : i + size] for i in range(0, len(cell), size))
        return out


def _scenario_key(scenario: str) -> int:
    """A scenario's place in the seed key: the stationary ones by index (the seeds of earlier runs
    stay), a chain by a stable hash of its name (not Python's salted `hash`)."""
    if scenario in SCENARIOS:
        return SCENARIOS.index(scenario)
    return 100 + zlib.crc32(scenario.encode())
