"""An honest search of faithful COLA's knobs: delta, K and the adaptation period, on training seeds.

Faithful COLA is `cola_paper` (the IS gradient of the trajectory-wise (CLO) objective, TRPO's
damping; `runtime.learning.agent.PAPER_CLO`); the search varies delta, K (`horizon`), the adaptation period
(`adapt_every_seen`, CLO steps every N control steps once the pedestrian is sensed) and what is
adapted (the head, or the whole network). Every point runs on the *training* run seed (default
1000, whose environment seeds no `reproduce --seed 0..999` run shares), all six stationary tasks,
the same episodes for every point; the point with the lowest mean collision rate (ties: the higher
mean reward) is chosen, and only then evaluated on the reproduce seeds by the caller.

The grid is `GRID` over the head; then the whole network is tried at the chosen head point's K
and period with every delta of the grid (`NETWORK_DELTAS`): the network adaptation costs several
times as much per step, so it is searched where the head search says it matters.

    python -m runtime.applications.experiment.search --episodes 30 --out runs/search.json [--policy P --data D]

Writes the grid's rows (JSON) and prints them; long: hold the heavy lock.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from numerla_dsl.atomic_write import atomic_write_text

GRID: dict[str, tuple[Any, ...]] = {
    "delta": (0.05, 0.2, 1.0),
    "horizon": (5, 10),
    "adapt_every_seen": (1, 2),
    "adapt": ("head",),
}
NETWORK_DELTAS: tuple[float, ...] = GRID["delta"]


def search(
    episodes: int, seed: int = 1000, workers: str = "2", grid: dict[str, tuple[Any, ...]] = GRID,
    policy: str | None = None, data: str | None = None,
) -> list[dict[str, Any]]:
    from runtime.applications.experiment.backends import parse_workers, run_chunks
    from runtime.applications.experiment.plan import Plan
    from runtime.applications.experiment.summary import summarise, wilson_interval

    backend = parse_workers(workers)
    rows = []
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid, values))
        plan = Plan(seed=seed, episodes=episodes, methods=("cola_paper",), overrides=tuple(point.items()), policy=policy, data=data)
        start = time.perf_counter()
        eps = [e for chunk in run_chunks(backend, plan.chunks(25), None) for e in chunk]
        cells = summarise(eps)
        row = {
            **point,
            "collision_rate": float(np.mean([c.collision_rate for c in cells])),
            "collision_ci95": list(wilson_interval(sum(c.collisions for c in cells), sum(c.episodes for c in cells))),
            "mean_reward": float(np.mean([c.mean_reward for c in cells])),
            "clo_accept_rate": float(np.mean([c.clo_accept_rate or 0.0 for c in cells])),
            "clo_mean_kl": float(np.mean([c.clo_mean_kl or 0.0 for c in cells])),
            "episodes": sum(c.episodes for c in cells),
            "elapsed_s": round(time.perf_counter() - start, 1),
        }
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def best(rows: list[dict[str, Any]]) -> dict[str, Any]:
    return min(rows, key=lambda r: (r["collision_rate"], -r["mean_reward"]))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=30, help="episodes per task and grid point")
    p.add_argument("--seed", type=int, default=1000, help="the training run seed (not a reproduce seed)")
    p.add_argument("--workers", default="2")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--policy", default=None, help="meta-policy file [default: the shipped one]")
    p.add_argument("--data", default=None, help="its D_z [default: the shipped one]")
    p.add_argument(
        "--evaluate", type=Path, default=None,
        help="then run the chosen point on the reproduce plan (seed 0, every scenario and task) into this folder",
    )  # fmt: skip
    p.add_argument("--evaluate-episodes", type=int, default=100, help="episodes per cell of that evaluation")
    args = p.parse_args(argv)
    rows = search(args.episodes, args.seed, args.workers, policy=args.policy, data=args.data)
    head = best(rows)
    network = {"delta": NETWORK_DELTAS, "horizon": (head["horizon"],), "adapt_every_seen": (head["adapt_every_seen"],), "adapt": ("network",)}
    rows += search(args.episodes, args.seed, args.workers, network, policy=args.policy, data=args.data)
    chosen = best(rows)
    grids = {"head": {k: list(v) for k, v in GRID.items()}, "network": {k: list(v) for k, v in network.items()}}
    atomic_write_text(args.out, json.dumps({"seed": args.seed, "episodes": args.episodes, "grid": grids, "rows": rows, "chosen": chosen}, indent=2))
    print("chosen:", json.dumps(chosen))
    if args.evaluate is not None:
        evaluate(chosen, args.evaluate_episodes, args.evaluate, args.workers, args.policy, args.data)
    return 0


KNOBS = ("delta", "horizon", "adapt_every_seen", "adapt")


def evaluate(chosen: dict[str, Any], episodes: int, out: Path, workers: str = "1",
             policy: str | None = None, data: str | None = None) -> Any:
    """`cola_paper` at the chosen point on `numerla reproduce --seed 0`'s plan (its environment
    seeds, so its rows pair with the reproduce run's episode for episode)."""
    from runtime.applications.experiment.backends import parse_workers
    from runtime.applications.experiment.chains import PRESETS
    from runtime.applications.experiment.plan import Plan
    from runtime.applications.experiment.reproduce import reproduce

    point = tuple((k, chosen[k]) for k in KNOBS)
    plan = Plan(seed=0, episodes=episodes, methods=("cola_paper",), chains=tuple(PRESETS.values()),
                overrides=point, policy=policy, data=data)  # fmt: skip
    return reproduce(plan, parse_workers(workers), out, None)


if __name__ == "__main__":
    raise SystemExit(main())
