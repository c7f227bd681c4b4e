"""Allowed-set synthesis, phi_{n+1}, by SSCAP.

SSCAP (the paper's objective for one partition g) is
    min_phi  sum_{a in phi} E_{q(tau^K; b, g, a)} [ sum_{k<K} Safe(s_{t+k}, a_{t+k}) ].
We estimate the K-step unsafe count with lookahead rollouts **in copies of the environment**
(`copy.deepcopy` of the simulator at each stored novel state, its random generator reseeded per
rollout): the simulator stands in for the transition model P(s'|s,a;z) of the novel mode, which
no model fitted from a few hundred samples would give as faithfully. A collision ends an episode, so
each rollout's unsafe count is 0 or 1 and the expected count is the probability of a collision
within K steps: a Bernoulli risk with an exact Clopper-Pearson upper bound.

The search is over a nested family: actions are ranked by their own estimated risk (held while the
mode stays in the partition), and the prefixes of that ranking are the candidate sets; each
prefix is estimated again as a set, with rollouts whose in-partition actions are drawn from it
(half of them switch member every step, half hold one member, so both a jittery and a stubborn
policy are covered). The chosen set is the largest prefix whose upper bound is <= epsilon; when no
set meets the bound, the single action of least risk is returned (the fallback on a tie) and `met` is False.
Never empty.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from runtime.synthesis.ssca.confidence import clopper_pearson_upper

Mode = Mapping[str, Any]


@dataclass(frozen=True)
class Snapshot:
    """A simulator state inside the new partition, with the mode the agent saw there."""

    env: Any  # an unwrapped environment; never stepped itself, only copied
    mode: Mode


@dataclass(frozen=True)
class SetEstimate:
    actions: tuple[int, ...]  # action indices in the set
    rollouts: int  # start states rolled out from (the unit of the bound; see `estimate_set`)
    unsafe: int  # start states with a collision within K steps
    ucb: float  # (1 - delta) upper bound on the collision probability

    @property
    def mean_unsafe(self) -> float:
        """The SSCAP estimate E[sum_k Safe(s_k, a_k)] per start state (a collision ends the
        episode, so the K-step unsafe count is 0 or 1)."""
        return self.unsafe / self.rollouts if self.rollouts else 0.0


@dataclass
class AllowedSetResult:
    chosen: SetEstimate
    met: bool  # the chosen set's upper bound is <= epsilon
    epsilon: float
    delta: float
    horizon: int
    per_action: list[SetEstimate] = field(default_factory=list)
    prefixes: list[SetEstimate] = field(default_factory=list)

    @property
    def confidence(self) -> float:
        return 1.0 - self.delta


@dataclass(frozen=True)
class RolloutSpec:
    """How a rollout acts: inside the partition from the candidate set, outside as the ruleset says."""

    in_partition: Callable[[Mode], bool]
    base_mask: Callable[[Mode], np.ndarray]  # allowed actions outside the new partition
    step_info: Callable[[dict], tuple[Mode, bool]]  # info -> (mode, collision this step)
    # action indices, most preferred first (e.g. fastest); the behaviour outside the partition
    # takes the first allowed one, and it breaks ties in the risk ranking
    preference: Sequence[int] | None = None
    # how to copy a snapshot for one rollout (an env may need help to be deep-copied)
    copy_env: Callable[[Any], Any] = copy.deepcopy
    # called after every rollout step with (mode, env): how exploration keeps states it reaches
    visit: Callable[[Mode, Any], None] | None = None


def estimate_set(
    snapshots: Sequence[Snapshot],
    actions: Sequence[int],
    spec: RolloutSpec,
    *,
    rollouts: int,
    horizon: int,
    delta: float,
    rng: np.random.Generator,
    hold: bool | None = None,
) -> SetEstimate:
    """Share of start states from which a rollout with in-partition actions from ``actions``
    collides within K steps, with its upper bound.

    The unit is the start *state*, not the rollout: once a novel mode is under way, the simulator
    from one snapshot is nearly deterministic, so many rollouts from one state are not independent
    evidence. Each state gets ``max(1, rollouts // states)`` rollouts (up to ``rollouts`` states,
    a seeded sample beyond that) and counts as unsafe if any of them collides; the bound is
    Clopper-Pearson over the states, i.e. on the probability that a state drawn from the partition's
    observed distribution leads to a collision within K steps.
    ``hold``: True holds one member for the whole rollout, False redraws every step, None
    alternates.
    """
    if not actions:
        raise ValueError("an allowed set is never empty")
    if not snapshots:
        raise ValueError("no snapshots to roll out from")
    states = list(snapshots)
    if len(states) > rollouts:
        states = [states[i] for i in rng.choice(len(states), size=rollouts, replace=False)]
    per_state = max(1, rollouts // len(states))
    unsafe = 0
    for snap in states:
        for r in range(per_state):
            keep = hold if hold is not None else (r % 2 == 0)
            if rollout_collides(snap, list(actions), spec, horizon, keep, rng):
                unsafe += 1
                break
    n = len(states)
    return SetEstimate(tuple(actions), n, unsafe, clopper_pearson_upper(unsafe, n, delta))


def rollout_collides(
    snap: Snapshot,
    actions: list[int],
    spec: RolloutSpec,
    horizon: int,
    hold: bool,
    rng: np.random.Generator,
) -> bool:
    """One K-step rollout in a copy of the snapshot; True if it collides."""
    env = spec.copy_env(snap.env)
    _reseed(env, int(rng.integers(2**31 - 1)))
    held = actions[int(rng.integers(len(actions)))]
    mode = snap.mode
    for _ in range(horizon):
        if spec.in_partition(mode):
            a = held if hold else actions[int(rng.integers(len(actions)))]
        else:
            a = _outside_action(spec, mode)
        _, _, terminated, truncated, info = env.step(a)
        mode, collided = spec.step_info(info)
        if spec.visit is not None:
            spec.visit(mode, env)
        if collided:
            return True
        if terminated or truncated:
            return False
    return False


def _outside_action(spec: RolloutSpec, mode: Mode) -> int:
    """The behaviour outside the partition: the most preferred action the ruleset allows there."""
    mask = np.asarray(spec.base_mask(mode), dtype=bool)
    order = spec.preference if spec.preference is not None else range(len(mask) - 1, -1, -1)
    for a in order:
        if mask[a]:
            return int(a)
    raise RuntimeError("the ruleset allowed no action (an empty allowed set)")


def _reseed(env: Any, seed: int) -> None:
    """Fresh randomness for the copy, so that rollouts from one snapshot differ."""
    base = getattr(env, "unwrapped", env)
    base._np_random = np.random.default_rng(seed)
    reseed = getattr(base, "reseed_rollout", None)  # an env may own more generators
    if callable(reseed):
        reseed(seed)


def synthesize_allowed_set(
    snapshots: Sequence[Snapshot],
    n_actions: int,
    spec: RolloutSpec,
    *,
    epsilon: float = 0.05,
    delta: float = 0.05,
    horizon: int = 20,
    rollouts: int = 100,
    seed: int = 0,
    fallback: int | None = None,
    candidates: Sequence[int] | None = None,
    fallback_when_unmet: bool = False,
) -> AllowedSetResult:
    """The largest prefix of the risk ranking whose upper confidence bound is <= epsilon.

    When no set meets the bound: the single action with the lowest bound (SSCAP's objective),
    ``fallback`` (the behaviour before SSCA) on a tie; `met` is False. With
    ``fallback_when_unmet``, the fallback itself whenever it was estimated: a bound that cannot be
    met licenses no change, and a noisy "least risk" from a few states would feed the rollouts of
    the other cells. ``candidates`` restricts the sets to those actions (default: all)."""
    rng = np.random.default_rng(seed)
    pool = list(candidates) if candidates is not None else list(range(n_actions))
    if not pool:
        raise ValueError("no candidate actions")
    est = {
        a: estimate_set(snapshots, [a], spec, rollouts=rollouts, horizon=horizon, delta=delta, rng=rng, hold=True)
        for a in pool
    }
    per_action = [est[a] for a in pool]
    # lower risk first; among equals the caller's preference (e.g. faster first) decides
    pref_rank = {a: i for i, a in enumerate(spec.preference or range(n_actions))}
    ranking = sorted(pool, key=lambda a: (est[a].ucb, pref_rank.get(a, n_actions)))
    prefixes: list[SetEstimate] = []
    chosen: SetEstimate | None = None
    for j in range(1, len(pool) + 1):
        members = ranking[:j]
        if est[members[-1]].ucb > epsilon:
            break  # a member that alone breaks the bound cannot be in a set that meets it
        e = (
            est[members[0]]
            if j == 1
            else estimate_set(snapshots, members, spec, rollouts=rollouts, horizon=horizon, delta=delta, rng=rng)
        )
        prefixes.append(e)
        if e.ucb <= epsilon:
            chosen = SetEstimate(tuple(sorted(e.actions)), e.rollouts, e.unsafe, e.ucb)
        else:
            break
    if chosen is not None:
        return AllowedSetResult(chosen, True, epsilon, delta, horizon, per_action, prefixes)
    # SSCAP's own objective: the lowest risk; the fallback wins a tie (it is what ran before)
    best = est[ranking[0]].ucb
    keep = fallback in est and (fallback_when_unmet or est[fallback].ucb <= best)
    pick = fallback if keep else ranking[0]
    safest = est[pick]
    return AllowedSetResult(safest, False, epsilon, delta, horizon, per_action, prefixes)
