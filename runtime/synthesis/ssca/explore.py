"""Exploration rollouts: states of the new partition that the fallback never visits.

The samples of a novel mode are collected while the car drives under the fallback, so they only
show what braking leads to. A cell whose SSCAP set is smaller than its old rule's set may be held
back by exactly that: the old rule `commit` (push through before a waiting pedestrian can reach
the lane) is safe for the runner only if the car keeps pushing once the runner starts, and that
state (a committed car, a running runner: old rule `walking_committed`) never occurs under the
fallback. Its cell has no samples, so it keeps the fallback, the brake, and the rollouts of
`commit` then brake in the middle of the crossing and collide.

So, from the start states of such a cell, rollouts in copies of the environment follow the old
rule's own judgment (one of its actions, held while in the cell; elsewhere the current cells'
sets) and keep the first state of each rollout that lands in a cell with too few samples. Those states are
genuine simulator states of the novel mode; they become start states (and may create cells of old
rules the fallback never visited), and SSCAP runs again on all of them. Nothing is certified by
exploration itself: every set is still chosen by its own Clopper-Pearson bound.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from runtime.synthesis.ssca.allowed_set import RolloutSpec, Snapshot, rollout_collides

Mode = Mapping[str, Any]


def reached_states(
    starts: Sequence[Snapshot],
    actions: Sequence[int],
    spec: RolloutSpec,
    wanted: Callable[[Mode], bool],
    *,
    rollouts_per_state: int,
    horizon: int,
    cap: int,
    rng: np.random.Generator,
) -> list[Snapshot]:
    """Roll out from each start, holding one of `actions` while in the spec's partition; keep a copy
    of the first state of each rollout that `wanted` accepts (at most `cap` in all)."""
    if not actions:
        raise ValueError("exploration needs at least one action")
    found: list[Snapshot] = []
    for snap in starts:
        for _ in range(rollouts_per_state):
            hit: list[Snapshot] = []

            def visit(mode: Mode, env: Any, hit: list[Snapshot] = hit) -> None:
                if not hit and wanted(mode):
                    hit.append(Snapshot(spec.copy_env(env), dict(mode)))

            rollout_collides(snap, list(actions), replace(spec, visit=visit), horizon, True, rng)
            found.extend(hit)
            if len(found) >= cap:
                return found[:cap]
    return found


__all__ = ["reached_states"]
