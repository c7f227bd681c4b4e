"""The belief b_t over the known pedestrian modes: Bayes updates, a floor, a K-step forecast, surprise.

Each observation carries the current and the previous values (the crosswalk's 10-value state), so
one observation is one transition, and its likelihood under a mode comes from the documented
pedestrian model that the caller passes in (the scenario's behaviours, e.g.
`runtime.scenarios.crosswalk.behaviours`; `Belief.from_behaviours`):

* a pedestrian seen waiting at the previous step either starts during the step (likelihood
  `start_probability(light)`) or keeps waiting (`1 - start_probability(light)`);
* a pedestrian seen walking moves at its behaviour's `walking_speed` (a Gaussian kernel of width
  `speed_tolerance`, so that an unknown runner is explained by no mode);
* anything else (pedestrian unseen, just appeared, finished) carries no evidence: likelihood 1.

The update is the HMM filter: predict through the mode chain `p_z` (identity when the task is
stationary), multiply by the likelihoods, normalise, then raise every mode below `floor` to it
(so that a mode ruled out by one reading can come back after a switch, and a zero likelihood never
makes the belief undefined).

Surprise ("no known mode explains this"): `-log max_z L_z(o_t)`, the evidence against even the best
known mode. It is 0 for uninformative steps and grows without bound (capped at `-log eps`) when
every mode gives the transition (almost) zero probability; SSCA thresholds it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

# Observation layout (docs/architecture.md): current values then one step back.
D_PED, V_PED, LIGHT = 1, 3, 4
D_PED_PREV, V_PED_PREV, LIGHT_PREV = 6, 8, 9
LIGHT_NAMES = ("red", "yellow", "green")  # observation codes 0, 1, 2; -1 is unseen

Likelihood = Callable[[np.ndarray], np.ndarray]  # obs (10,) -> (n_modes,) likelihoods in [0, 1]


@dataclass(frozen=True)
class BehaviourLikelihood:
    """Per-mode likelihood of one observed transition, from each behaviour's documented model.

    `light_index` picks the observation column holding the light that the pedestrian's start
    decision saw (the environment asks the behaviour with the light in force during the step).
    """

    start_probabilities: np.ndarray  # (n_modes, 3): P(start in one step | light) per mode
    walking_speeds: np.ndarray  # (n_modes,)
    speed_tolerance: float = 0.15  # m/s; a walking reading within this of the mode's speed fits
    light_index: int = LIGHT  # the env advances the light, then draws the start with the new colour
    eps: float = 1e-9

    @classmethod
    def from_behaviours(cls, behaviours: Sequence[object], **kwargs: float) -> "BehaviourLikelihood":
        starts = np.array([[b.start_probability(light) for light in LIGHT_NAMES] for b in behaviours])  # type: ignore[attr-defined]
        speeds = np.array([float(b.walking_speed) for b in behaviours])  # type: ignore[attr-defined]
        return cls(starts, speeds, **kwargs)

    def __post_init__(self) -> None:
        # Per-light likelihood columns, computed once: `__call__` runs at every control step.
        starts = np.asarray(self.start_probabilities, dtype=np.float64)
        object.__setattr__(self, "_start", [starts[:, c].copy() for c in range(3)])
        object.__setattr__(self, "_wait", [1.0 - starts[:, c] for c in range(3)])
        object.__setattr__(self, "_ones", np.ones(len(self.walking_speeds)))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = obs.tolist() if isinstance(obs, np.ndarray) else list(obs)
        if o[D_PED_PREV] < 0 or o[V_PED_PREV] < 0 or o[D_PED] < 0 or o[V_PED] < 0:
            return self._ones  # pedestrian unseen now or one step back: no evidence
        if o[V_PED_PREV] == 0 and o[D_PED_PREV] > 0.05:  # it was waiting at the kerb
            code = int(o[self.light_index])
            if not 0 <= code <= 2:
                return self._ones
            return self._start[code] if o[V_PED] > 0 else self._wait[code]
        if o[V_PED] > 0:  # walking: does the speed fit the mode's?
            z = (o[V_PED] - self.walking_speeds) / self.speed_tolerance
            return np.exp(-0.5 * z * z)
        return self._ones


class Belief:
    """b_t over `modes`; call `reset()` at each episode and `update(obs)` at each step."""

    def __init__(
        self,
        modes: Sequence[str],
        likelihood: Likelihood,
        transition: np.ndarray | None = None,
        prior: Sequence[float] | None = None,
        floor: float = 1e-3,
    ) -> None:
        self.modes = tuple(modes)
        n = len(self.modes)
        if n == 0:
            raise ValueError("a belief needs at least one mode")
        if not 0 <= floor < 1.0 / n:
            raise ValueError(f"floor must be in [0, 1/{n}), got {floor}")
        self.likelihood = likelihood
        self.transition = np.eye(n) if transition is None else np.asarray(transition, dtype=np.float64)
        if self.transition.shape != (n, n) or not np.allclose(self.transition.sum(axis=1), 1.0):
            raise ValueError(f"transition must be a row-stochastic {n}x{n} matrix")
        self.prior = np.full(n, 1.0 / n) if prior is None else self._normalised(np.asarray(prior, float))
        self.floor = float(floor)
        self._eps = float(getattr(likelihood, "eps", 1e-9))
        self.reset()

    @classmethod
    def from_behaviours(
        cls, behaviours: Mapping[str, object], transition: np.ndarray | None = None, **kwargs: float
    ) -> "Belief":
        """A belief over the modes `behaviours` names, with their documented pedestrian model (each
        has `start_probability(light)` and `walking_speed`: a scenario's behaviour objects, e.g.
        `runtime.scenarios.crosswalk.behaviours.get_behaviour(name)`). COLA knows no scenario of its own."""
        names = list(behaviours)
        lik_keys = {"speed_tolerance", "light_index", "eps"}
        lik = BehaviourLikelihood.from_behaviours(
            [behaviours[m] for m in names], **{k: v for k, v in kwargs.items() if k in lik_keys}
        )
        rest = {k: v for k, v in kwargs.items() if k not in lik_keys}
        return cls(names, lik, transition=transition, **rest)  # type: ignore[arg-type]

    @staticmethod
    def _normalised(p: np.ndarray) -> np.ndarray:
        s = p.sum()
        if not np.isfinite(s) or s <= 0:
            raise ValueError("prior must have a positive finite sum")
        return p / s

    def reset(self, prior: Sequence[float] | None = None) -> None:
        self.probs = self.prior.copy() if prior is None else self._normalised(np.asarray(prior, float))
        self.surprise = 0.0  # last step's -log max_z L_z
        self.max_surprise = 0.0  # over the episode
        self.steps = 0

    def _apply_floor(self, p: np.ndarray) -> np.ndarray:
        # Raise the modes below the floor to it and take the mass from the others, proportionally.
        # Only modes under the floor are touched, so a well-supported belief is not pulled towards
        # uniform at every step (mixing with the uniform would act as a constant switch hazard).
        if self.floor <= 0 or p.min() >= self.floor:
            return p
        p = p.copy()
        low = np.zeros(len(p), dtype=bool)
        for _ in range(len(p)):
            low |= p < self.floor
            rest = p[~low].sum()
            p[low] = self.floor
            p[~low] *= (1.0 - self.floor * low.sum()) / rest
            if p.min() >= self.floor - 1e-15:
                break
        return p

    def update(self, obs: np.ndarray) -> np.ndarray:
        """One filter step with the transition encoded in `obs`; returns the new b_t."""
        lik = np.asarray(self.likelihood(np.asarray(obs, dtype=np.float64)), dtype=np.float64)
        best = float(lik.max())
        self.surprise = 0.0 if best >= 1.0 else float(-np.log(max(best, self._eps)))
        self.max_surprise = max(self.max_surprise, self.surprise)
        pred = self.probs @ self.transition
        post = pred * lik
        total = post.sum()
        # Nothing known explains the reading: keep the prediction rather than divide by ~0.
        self.probs = self._apply_floor(post / total if total > 0 else pred)
        self.steps += 1
        return self.probs

    def forecast(self, horizon: int) -> np.ndarray:
        """(horizon, n_modes): b_{t+1}, ..., b_{t+K} through the mode chain p_z."""
        out = np.empty((horizon, len(self.modes)))
        p = self.probs
        for k in range(horizon):
            p = p @ self.transition
            out[k] = p
        return out

    def as_dict(self) -> Mapping[str, float]:
        return dict(zip(self.modes, map(float, self.probs)))
