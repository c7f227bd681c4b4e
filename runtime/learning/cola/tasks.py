"""What COLA's training set-up needs of a scenario, given as an argument: its tasks and its actions.

The PPO trainer (`ppo.train`, `ppo.evaluate`) and the collection of D_z (`offline_data.collect`) run
a scenario's environments, one per task z = (behaviour, gap). They take them as a `TaskSet`
instead of importing a scenario, the way `Belief.from_behaviours` takes its behaviour model; the
scenario builds its own (the crosswalk's: `runtime.scenarios.envs.EnvChoice.tasks`, which
`numerla train/collect --env highway|sumo` pass in). So COLA's modules import no scenario (a test
over the import graph checks it), and a new scenario brings its own `TaskSet`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np


@dataclass(frozen=True)
class TaskSet:
    name: str  # recorded with what is trained or collected on it (e.g. the `--env` value)
    make: Callable[..., Any]  # make(gap, behaviour, **config) -> a gymnasium env of that task
    behaviours: tuple[str, ...]  # the known modes Z (the pedestrian behaviours)
    gaps: tuple[int, ...]  # the task parameter: every behaviour runs at every gap
    actions: tuple[float, ...]  # the throttle of each discrete action index
    full_throttle: int  # the action of the evaluation's baseline, constant full throttle
    brakes: tuple[int, ...]  # full braking: what the "brake for a while" option of `collect` holds
    crossing_distance: Callable[[np.ndarray], float]  # from an observation, the distance to the crossing line [m]
    # config for envs that share one process (PPO steps every task's env at once)
    several_per_process: dict[str, Any] = field(default_factory=dict)

    def tasks(self) -> list[tuple[str, int]]:
        """(behaviour, gap) of every task, behaviour-major: the order of the envs and the results."""
        return [(b, int(g)) for b in self.behaviours for g in self.gaps]

    def make_all(self) -> list[Any]:
        """One env per task, in `tasks()` order, able to share this process."""
        return [self.make(g, b, **self.several_per_process) for b, g in self.tasks()]
