"""Per-cell statistics of a reproduce run: what `results.json`, the CSV, the tables and figures show."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable

import numpy as np


@dataclass(frozen=True)
class CellSummary:
    scenario: str
    task: int
    method: str
    episodes: int
    collisions: int
    collision_rate: float
    collision_ci95: tuple[float, float]  # Wilson score interval
    arrivals: int
    arrival_rate: float
    mean_reward: float
    std_reward: float
    mean_time: float | None  # mean simulated seconds to the destination, over arrived episodes
    interventions_per_episode: float

    def as_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["collision_ci95"] = list(self.collision_ci95)
        return d


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval for a binomial rate; sensible at 0 and n, unlike the normal one."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # At k=0 and k=n the bounds are exactly 0 and 1; the formula leaves rounding dust there.
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


def summarise(episodes: Iterable[dict[str, Any]]) -> list[CellSummary]:
    cells: dict[tuple[str, int, str], list[dict[str, Any]]] = {}
    for ep in episodes:
        cells.setdefault((ep["scenario"], ep["task"], ep["method"]), []).append(ep)
    out = []
    for (scenario, task, method), eps in cells.items():
        rewards = np.array([e["reward"] for e in eps], dtype=float)
        collisions = sum(bool(e["collision"]) for e in eps)
        arrivals = sum(bool(e["arrived"]) for e in eps)
        times = [e["time_s"] for e in eps if e["arrived"]]
        out.append(
            CellSummary(
                scenario=scenario,
                task=int(task),
                method=method,
                episodes=len(eps),
                collisions=collisions,
                collision_rate=collisions / len(eps),
                collision_ci95=wilson_interval(collisions, len(eps)),
                arrivals=arrivals,
                arrival_rate=arrivals / len(eps),
                mean_reward=float(rewards.mean()),
                std_reward=float(rewards.std(ddof=1)) if len(eps) > 1 else 0.0,
                mean_time=float(np.mean(times)) if times else None,
                interventions_per_episode=float(np.mean([e["interventions"] for e in eps])),
            )
        )
    return sorted(out, key=_cell_order)


def _cell_order(c: CellSummary) -> tuple[int, int, int]:
    from runtime.experiment.plan import METHODS, SCENARIOS, TASKS

    def pos(seq, x):
        return seq.index(x) if x in seq else len(seq)

    return (pos(SCENARIOS, c.scenario), pos(TASKS, c.task), pos(METHODS, c.method))
