"""The simulators the crosswalk pipeline runs on (`--env` of collect, train and reproduce).

Each choice names a gymnasium id and the assets trained on it: a meta-policy and a D_z belong to
the simulator that produced them, so `--env sumo` never silently reuses the highway-env ones.

* `highway`: `numerla/Crosswalk-v0`, our scene on highway-env (`runtime.scenarios.crosswalk`);
* `sumo`: `numerla/SumoCrosswalk-v0`, the same task on Eclipse SUMO (`runtime.scenarios.sumo_crosswalk`,
  the optional extra `numerla[sumo]`).

Both take the same `config` keys `gap` and `behaviour` and give the same observation and
`info["mode"]`, which is what lets one agent, one rule file and one experiment serve both.
`EnvChoice.tasks()` describes a simulator's crosswalk tasks to COLA's training set-up (the PPO
trainer and the collection of D_z take it as an argument: `runtime.learning.cola.tasks.TaskSet`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

if TYPE_CHECKING:
    from runtime.learning.cola.tasks import TaskSet

_DATA = Path(__file__).resolve().parents[1] / "data"
_ROOT = Path(__file__).resolve().parents[2]
GAPS = (15, 25, 35)  # the tasks' gaps [m] that `numerla train` and `numerla collect` run


@dataclass(frozen=True)
class EnvChoice:
    name: str  # the `--env` value
    env_id: str  # gymnasium id
    label: str  # for titles: "highway-env", "Eclipse SUMO"
    policy_path: Path  # the meta-policy trained on it (`numerla train --env NAME`)
    data_path: Path  # its D_z (`numerla collect --env NAME`)
    curve_path: Path  # the training curve figure
    extra: str | None = None  # the pip extra it needs
    # config for an env that shares its process with others of its kind (PPO steps six at once):
    # libsumo runs one simulation per process, so those SUMO envs talk to their own sumo over TraCI
    several_per_process: tuple[tuple[str, Any], ...] = ()

    def make(self, task: float, behaviour: str, render_mode: str | None = None, **config: Any) -> Any:
        """`gymnasium.make` of this env for one task (gap) and pedestrian behaviour."""
        import gymnasium as gym

        import runtime  # noqa: F401  (registers the envs)

        return gym.make(self.env_id, config={"gap": task, "behaviour": behaviour, **config}, render_mode=render_mode)

    def tasks(self, gaps: Sequence[int] = GAPS, behaviours: Sequence[str] | None = None) -> "TaskSet":
        """This simulator's crosswalk tasks for COLA's training set-up: every known behaviour (or
        `behaviours`) at every gap, the crosswalk's actions, full throttle and full braking."""
        from runtime.learning.cola.tasks import TaskSet
        from runtime.scenarios.crosswalk.behaviours import KNOWN_MODES
        from runtime.scenarios.crosswalk.env import ACTIONS
        from runtime.scenarios.crosswalk.scene import DESTINATION_AFTER

        return TaskSet(
            name=self.name, make=self.make, behaviours=tuple(KNOWN_MODES if behaviours is None else behaviours),
            gaps=tuple(int(g) for g in gaps), actions=ACTIONS, full_throttle=ACTIONS.index(1.0),
            brakes=(ACTIONS.index(-1.0),), crossing_distance=partial(_crossing_distance, DESTINATION_AFTER),
            several_per_process=dict(self.several_per_process),
        )  # fmt: skip


def _crossing_distance(after: float, obs: Any) -> float:
    """The car's distance to the crossing line [m]: an observation's first value is the distance to
    the destination, `after` metres past the line."""
    return float(obs[0]) - after


ENVS: dict[str, EnvChoice] = {
    "highway": EnvChoice(
        "highway", "numerla/Crosswalk-v0", "highway-env",
        _DATA / "meta_policy.pt", _DATA / "offline_data.npz",
        _ROOT / "docs" / "figures" / "meta_policy_learning_curve.png",
    ),
    "sumo": EnvChoice(
        "sumo", "numerla/SumoCrosswalk-v0", "Eclipse SUMO",
        _DATA / "sumo" / "meta_policy.pt", _DATA / "sumo" / "offline_data.npz",
        _ROOT / "docs" / "figures" / "meta_policy_learning_curve_sumo.png",
        extra="sumo", several_per_process=(("connection", "traci"),),
    ),
}  # fmt: skip
DEFAULT_ENV = "highway"

EnvName = Enum("EnvName", {name: name for name in ENVS}, type=str)
"""The `--env` choices, as typer wants them (it lists them in --help and rejects others)."""


def get_env(name: str) -> EnvChoice:
    """The env choice called `name`; a ValueError lists the choices otherwise."""
    try:
        return ENVS[name]
    except KeyError:
        raise ValueError(f"unknown env {name!r}; choose from {', '.join(ENVS)}") from None
