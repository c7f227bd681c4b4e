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
    reward_ci95: tuple[float, float]  # Student-t interval of the mean reward
    mean_time: float | None  # mean simulated seconds to the destination, over arrived episodes
    interventions_per_episode: float
    clo_steps_per_episode: float = 0.0
    clo_accept_rate: float | None = None  # accepted / CLO steps (None: the method does not adapt)
    clo_mean_kl: float | None = None  # mean KL of the accepted steps

    def as_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["collision_ci95"] = list(self.collision_ci95)
        d["reward_ci95"] = list(self.reward_ci95)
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


def mean_interval(values: np.ndarray, confidence: float = 0.95) -> tuple[float, float]:
    """Student-t interval of a mean (the episodes of a cell are independent draws)."""
    from scipy import stats

    n = len(values)
    mean = float(np.mean(values)) if n else 0.0
    if n < 2:
        return (mean, mean)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * np.std(values, ddof=1) / np.sqrt(n))
    return (mean - half, mean + half)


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
        steps = sum(int(e.get("adaptations", 0)) for e in eps)
        accepted = sum(int(e.get("accepted", 0)) for e in eps)
        kl = sum(float(e.get("kl_accepted", 0.0)) for e in eps)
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
                reward_ci95=mean_interval(rewards),
                mean_time=float(np.mean(times)) if times else None,
                interventions_per_episode=float(np.mean([e["interventions"] for e in eps])),
                clo_steps_per_episode=steps / len(eps),
                clo_accept_rate=accepted / steps if steps else None,
                clo_mean_kl=kl / accepted if accepted else None,
            )
        )
    return sorted(out, key=_cell_order)


def _cell_order(c: CellSummary) -> tuple[int, str, int, int]:
    from runtime.applications.experiment.chains import PRESETS
    from runtime.applications.experiment.plan import METHODS, SCENARIOS, TASKS

    def pos(seq, x):
        return seq.index(x) if x in seq else len(seq)

    # stationary scenarios, then the presets, then custom chains by name
    return (pos(SCENARIOS + tuple(PRESETS), c.scenario), c.scenario, pos(TASKS, c.task), pos(METHODS, c.method))
