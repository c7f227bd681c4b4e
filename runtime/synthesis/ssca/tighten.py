"""Tightening the old partitions that led into a novel mode (optional, off by default).

A new mode can be dangerous *before* it shows: a runner who waits at the kerb exactly like a walker
(the first design of the crosswalk's `runner`, 5 m/s; the test uses it) lets the shipped rules
commit a car to the crossing on the bet that a pedestrian who starts now needs 1.2 s to reach the
lane; that runner needs 0.3 s. (The experiment's `runner` waits 4 m back, so it is out of space at
first sight and leaves nothing to tighten before it shows.) No rule over the runner's own modes
can undo that commitment. The paper's SSCA allows the other update too: "integrating the new mode
with an existing earlier mode (solving SSCAP with g_i)". Here g_i is an old rule's partition, the
samples are the states the detector kept from just before each novel episode showed (its
precursors), the rollouts run in copies of those episodes (so the novel mode is in force), and the
candidate sets are the non-empty subsets of the old rule's own allowed set: a tightened rule allows
less, never more, so it keeps every safety argument the old rule had, for every mode. The price is
speed in the known modes, which look the same while they wait; the experiment measures it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from runtime.synthesis.ssca.allowed_set import AllowedSetResult, RolloutSpec, Snapshot, synthesize_allowed_set
from runtime.synthesis.ssca.detection import NovelSample


@dataclass
class Tightening:
    rule_index: int
    rule: str
    old_actions: tuple[int, ...]
    allowed: AllowedSetResult
    samples: int


def tighten(
    old: Any,  # the compiled old ruleset
    precursors: Sequence[NovelSample],
    env_mask: Callable[[Any], np.ndarray],  # Decision -> bool mask over env actions
    make_spec: Callable[[Callable[[Mapping[str, Any]], bool]], RolloutSpec],
    n_actions: int,
    *,
    epsilon: float,
    delta: float,
    horizon: int,
    rollouts: int,
    seed: int,
    min_samples: int,
) -> list[Tightening]:
    """One SSCAP per old rule that decided at least `min_samples` precursor states, over subsets of
    that rule's allowed set; only rules whose set actually shrinks are returned."""
    groups: dict[int, list[NovelSample]] = {}
    masks: dict[int, np.ndarray] = {}
    for s in precursors:
        if s.snapshot is None:
            continue
        d = old.decide(s.mode)
        if d.source != "rule" or d.index is None:
            continue
        groups.setdefault(d.index, []).append(s)
        m = np.asarray(env_mask(d), dtype=bool)
        masks[d.index] = m if d.index not in masks else masks[d.index] & m
    out: list[Tightening] = []
    for k, i in enumerate(sorted(groups)):
        group = groups[i]
        allowed_old = tuple(int(a) for a in np.flatnonzero(masks[i]))
        if len(group) < min_samples or len(allowed_old) <= 1:
            continue  # too little evidence, or nothing to take away

        def in_rule(mode: Mapping[str, Any], i: int = i) -> bool:
            d = old.decide(mode)
            return d.source == "rule" and d.index == i

        result = synthesize_allowed_set(
            [Snapshot(s.snapshot, s.mode) for s in group], n_actions, make_spec(in_rule),
            epsilon=epsilon, delta=delta, horizon=horizon, rollouts=rollouts,
            seed=seed + 104729 * (k + 1), candidates=allowed_old,
        )  # fmt: skip
        if set(result.chosen.actions) != set(allowed_old):
            out.append(Tightening(i, old.ir.rules[i].name, allowed_old, result, len(group)))
    return out
