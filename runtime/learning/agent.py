"""One driving agent, six methods: the three of the paper and the ablations between them.

* `rl`: sample from the meta-policy pi(.|s; theta).
* `rules_only`: no learning at all: full throttle, or, where the rules forbid it, the allowed
  action with the most throttle (the rules alone; deterministic).
* `rl_rules`: the meta-policy masked by the rules' allowed set, no adaptation (NUMERLA without CLO).
* `cola_paper`: COLA with CLO as the paper writes it: the plain IS gradient of the trajectory-wise
  (CLO) objective, TRPO's damping 0.1, delta 0.2 and K 10 (`PAPER_CLO`; the paper states neither K
  nor delta, these are the values this project used before tuning, where the trust region binds).
* `cola`: the paper's Algorithm 1. Each step updates the belief b_t over the known modes; every
  `adapt_every` steps (`adapt_every_seen` once the pedestrian / light is sensed) it draws M K-step
  fragments from D_z (modes by the forecast belief, starts near s_t) and takes one CLO
  trust-region step (`runtime.learning.cola.clo`) of the policy head; it acts with the adapted policy.
* `numerla`: COLA kept inside the symbolic safety constraints. The executed policy is masked by the
  allowed set of the current mode (the monitor's `mask`), and CLO's objective and KL use, at each
  fragment step, the policy masked by the allowed set the rules impose in that D_z state
  (precomputed for all of D_z with one `decide_batch`). So the adaptation optimises the policy
  that will actually run, and no disallowed action is ever executed.

Knobs (`AgentConfig`) and why these defaults. They were chosen, and the figures below measured,
with the previous meta-policy (the project's own PPO, 200k steps), which had collapsed onto full
throttle. Against the shipped SB3 meta-policy, which brakes for walkers by itself, the same
deviations make `cola` collide more often than `rl` (README, "The main experiment"); they are kept
as this project's measured deviation, not retuned:

* `horizon` K=15 (1.5 s at 10 Hz): long enough to contain both the start of a braking stretch and
  the collision it avoids; `samples` M=64 (the paper's setting, and the benchmark's).
* `delta` 3.0 and `direction` "return_weighted" (see `runtime.learning.cola.clo.clo_step`), with D_z
  collected with the "brake for a while" option (`numerla collect --brake-hold 0.08`): the
  meta-policy brakes fully ~0.1% of the time and throttles ~68%, so a policy that actually stops
  for a walking pedestrian (full brake >~0.7 per step for ~1 s) lies ~1-3 nats of KL away, and the
  IS gradient at theta cannot see multi-step braking at all. Measured on 100 paired episodes per
  task (env seed 5000+i, agent seed 5000+7919i+1, the same for every method): RL 0.45/0.50/0.51/0.14/0.30/0.37
  collisions (wb15/25/35, jw15/25/35); the previous defaults (delta 0.2, K=10, IS gradient, D_z
  without holds) 0.45/0.49/0.51/0.12/0.28/0.37; these defaults 0.10/0.13/0.13/0.14/0.21/0.28.
  delta 1.0 with the return-weighted direction helped only wb15 (0.34).
* `damping` 0.001 (TRPO uses 0.1): the meta-policy gives full braking ~0.1% probability, so the
  Fisher's eigenvalues along "brake more" are tiny; a damping of 0.1 would swamp exactly the
  direction a near-collision needs.
* `cg_iters` 10: TRPO's default; enough for the 455-dimensional head system.
* `estimator` "per_decision": the same objective as the paper's trajectory-wise (CLO) product, with
  each reward weighted only by the ratios of the actions before it (lower variance; see `clo.py`).
* `adapt_every` 5 while nothing is sensed (the belief and the nearest D_z states change little
  within 0.5 s there), `adapt_every_seen` 2 once the pedestrian / light is within sensing range:
  that is where a pedestrian's start must be answered by braking. Measured (100 paired episodes per
  task, the six tasks): every step 0.163 mean collision rate in 85 s, every 2nd step 0.165 in 59 s;
  2 keeps the 18,000-episode experiment inside its 15-minute budget.
* `anchor` "meta": every CLO step starts from the meta-policy theta, as in the paper's (CLO), whose
  KL is taken against pi_theta (the ratio against mu, D_z's stored behaviour). The adapted policy
  thus stays within delta of theta. "current" chains
  the steps (trust region around theta_t); `reset_each_episode` then restores theta at `reset`.
* `neighbours` 32: fragment starts are drawn among the 32 nearest D_z states of the drawn mode.

Belief-bound mode variables. A rule file may declare a mode variable `belief_<mode>` (real in
[0, 1]) for a known mode; the agent binds it to b_t(mode) in the monitor's input, and for CLO it
takes the forecast rules (what `Monitor.prepare` gives) at every fragment step k, with the D_z
state of that step and b_{t+k} from the belief's forecast through p_z, so the lookahead objective
uses the constraints the rules will impose at t+k. A rule file without such variables gets the
same masks precomputed once for all of D_z (its rules do not depend on t).
A rule may use a belief variable to relax an efficiency or liveness constraint (allow slowing down
when a jaywalker is likely), never to decide safety: the belief is an inference under the known
modes' model, it lags a switch by several readings and is confidently wrong for a novel mode, and
those are the moments the monitor exists for. A safety argument must hold for every pedestrian the
mode space admits, whatever b_t says.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import numpy as np

from runtime.learning.cola.belief import Belief
from runtime.learning.cola.clo import CLOConfig, CLOResult, LinearHeadModel, MLPModel, clo_step
from runtime.learning.cola.constraints import action_control, dz_masks, dz_rule_columns, env_order, to_env_mask
from runtime.learning.cola.offline_data import DEFAULT_DATA_PATH, OfflineData
from runtime.learning.cola.policy import DEFAULT_POLICY_PATH, NumpyPolicy, log_softmax, policy_fingerprint
from runtime.learning.cola.sampler import FragmentSampler

Method = Literal["rl", "rules_only", "rl_rules", "cola_paper", "cola", "numerla"]
METHODS: tuple[str, ...] = ("rl", "rules_only", "rl_rules", "cola_paper", "cola", "numerla")
RULED: frozenset[str] = frozenset({"rules_only", "rl_rules", "numerla"})  # act inside the allowed set
ADAPTING: frozenset[str] = frozenset({"cola_paper", "cola", "numerla"})  # run CLO online
BELIEF_PREFIX = "belief_"  # a rule mode variable `belief_<mode>` is bound to b_t(mode)
FULL_THROTTLE = 1  # env action index of throttle 1.0 (`runtime.scenarios.crosswalk.env.ACTIONS`)


@dataclass(frozen=True)
class AgentConfig:
    horizon: int = 15
    samples: int = 64
    delta: float = 3.0
    cg_iters: int = 10
    damping: float = 0.001
    adapt_every: int = 5
    adapt_every_seen: int = 2  # while the pedestrian / light is sensed
    direction: Literal["gradient", "return_weighted"] = "return_weighted"
    anchor: Literal["meta", "current"] = "meta"
    reset_each_episode: bool = True
    neighbours: int = 32
    belief_floor: float = 1e-3
    greedy: bool = False  # act by argmax instead of sampling
    estimator: Literal["per_decision", "trajectory"] = "per_decision"
    adapt: Literal["head", "network"] = "head"  # what CLO adapts: the last layer, or every weight

    def __post_init__(self) -> None:
        for name in ("horizon", "samples", "adapt_every", "adapt_every_seen", "neighbours"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.anchor not in ("meta", "current"):
            raise ValueError(f"anchor must be 'meta' or 'current', got {self.anchor!r}")
        if self.adapt not in ("head", "network"):
            raise ValueError(f"adapt must be 'head' or 'network', got {self.adapt!r}")

    def clo(self) -> CLOConfig:
        return CLOConfig(
            delta=self.delta, cg_iters=self.cg_iters, damping=self.damping, estimator=self.estimator,
            direction=self.direction,
        )  # fmt: skip


PAPER_CLO = dict(horizon=10, delta=0.2, damping=0.1, direction="gradient", estimator="trajectory")
"""`cola_paper`'s overrides of `AgentConfig`: the (CLO) problem solved literally (see the module doc)."""


def method_config(method: str, base: "AgentConfig | None" = None) -> "AgentConfig":
    """The config a method runs with: `cola_paper` is `base` with `PAPER_CLO`, the others `base`."""
    base = base or AgentConfig()
    return replace(base, **PAPER_CLO) if method == "cola_paper" else base


_ASSETS: dict[tuple[str, str], tuple[NumpyPolicy, OfflineData]] = {}


def _assets(policy_path: Path, data_path: Path) -> tuple[NumpyPolicy, OfflineData]:
    """Policy and D_z, loaded once per process (the experiment builds many agents)."""
    key = (str(policy_path), str(data_path))
    if key not in _ASSETS:
        policy = NumpyPolicy.load(policy_path)
        data = OfflineData.load(data_path)
        recorded = data.meta.get("policy")
        if recorded is not None and recorded != policy_fingerprint(policy):
            raise ValueError(
                f"D_z at {data_path} was collected by policy {recorded}, not by {policy_path} "
                f"({policy_fingerprint(policy)}); run `numerla collect` for this policy"
            )
        _ASSETS[key] = (policy, data)
    return _ASSETS[key]


class Agent:
    """`reset(seed)` at each episode, then `act(obs, info) -> action index` at each step.

    For `numerla` pass a `monitor` (a `runtime.embedding.monitor.Monitor`) or a `rules` path. The monitor's
    mode input is `info["mode"]`.
    """

    def __init__(
        self,
        method: Method = "rl",
        rules: str | os.PathLike[str] | None = None,
        monitor: Any = None,
        config: AgentConfig | None = None,
        policy_path: str | os.PathLike[str] | None = None,
        data_path: str | os.PathLike[str] | None = None,
        transition: np.ndarray | None = None,
        **overrides: Any,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.method = method
        self.config = replace(method_config(method, config), **overrides)
        self.policy, self.data = _assets(
            Path(policy_path) if policy_path else DEFAULT_POLICY_PATH,
            Path(data_path) if data_path else DEFAULT_DATA_PATH,
        )
        self._shapes = tuple(w.shape for w in self.policy.weights)
        if self.config.adapt == "network":  # every weight, in MLPModel's order
            flat = [x for w, b in zip(self.policy.weights, self.policy.biases) for x in (w.ravel(), b)]
            self.theta = np.concatenate([*flat, self.policy.head.ravel()]).astype(np.float32)
            self._norm_obs = self.policy.normalise(self.data.obs).astype(np.float32)
        else:
            self.theta = self.policy.head.ravel().astype(np.float32)  # the meta-policy's head (CLO's dtype)
        self.params = self.theta.copy()  # the head in use, theta_t
        self.monitor = None
        self._order: np.ndarray | None = None
        self._bound: list[tuple[int, str, int]] = []  # (rule column, variable, D_z mode index)
        self._dz_cols: np.ndarray | None = None
        masks = None
        if method in RULED:
            if monitor is None:
                if rules is None:
                    raise ValueError(f"method {method!r} needs a monitor or a rules path")
                from runtime.embedding.monitor import Monitor

                monitor = Monitor.from_file(rules)
            self.monitor = monitor
            self._order = env_order(monitor.choices())
            self._bound = self._belief_columns(monitor.mode_names)
            if method == "numerla" and self._bound:
                self._dz_cols = dz_rule_columns(monitor.ruleset, self.data, [v for _, v, _ in self._bound])
                action_control(monitor.ruleset, monitor.action)  # fail now, not at the first step
            elif method == "numerla":
                masks = dz_masks(monitor.ruleset, self.data, monitor.action)
        self.belief = Belief.from_behaviours(_behaviours(self.data.modes), transition=transition, floor=self.config.belief_floor)
        self.sampler = (
            FragmentSampler(self.data, self.policy, self.config.horizon, self.config.neighbours, masks)
            if method in ADAPTING
            else None
        )
        self._clo = self.config.clo()
        self.last_result: CLOResult | None = None
        self.last_intervened = False
        self.interventions = 0
        self.adaptations = 0
        self.accepted = 0
        self.kl_accepted = 0.0  # sum of the accepted steps' KL (mean KL / delta: does the region bind?)
        self.reset(0)

    def _belief_columns(self, names: Sequence[str]) -> list[tuple[int, str, int]]:
        out = []
        for j, name in enumerate(names):
            if name.startswith(BELIEF_PREFIX):
                mode = name[len(BELIEF_PREFIX) :]
                if mode not in self.data.modes:
                    raise ValueError(f"rule mode variable {name!r}: {mode!r} is not a mode of D_z {list(self.data.modes)}")
                out.append((j, name, self.data.modes.index(mode)))
        return out

    def forecast_masks(self, rows: np.ndarray, beliefs: np.ndarray) -> np.ndarray:
        """(M, K, 7) allowed env actions at fragment steps `rows` (M, K) of D_z under the belief
        `beliefs[k]` expected at step t+k: the forecast rules of the lookahead horizon.

        What `Monitor.prepare` returns for these M*K single-mode steps (a test checks it), through
        the rules' vectorised `decide_batch` directly: `prepare` builds one `Decision` per step,
        ~70 ms for M*K = 960, against ~1 ms for the masks alone."""
        assert self.monitor is not None and self._dz_cols is not None and self._order is not None
        x = self._dz_cols[rows]  # (M, K, C)
        for j, _, z in self._bound:
            x[..., j] = beliefs[None, : rows.shape[1], z]
        batch = self.monitor.ruleset.decide_batch(x.reshape(-1, x.shape[-1]))
        rule = np.asarray(batch.masks[self.monitor.action], dtype=bool)
        return to_env_mask(rule, self._order).reshape(rows.shape + (-1,))

    def set_transition(self, matrix: np.ndarray, modes: Sequence[str]) -> None:
        """Give the belief the mode chain p_z (rows/columns over `modes`; D_z's modes must be among
        them). The belief then predicts through it at each update and forecasts with it."""
        order = [list(modes).index(m) for m in self.data.modes]
        t = np.asarray(matrix, dtype=np.float64)[np.ix_(order, order)]
        t = t / t.sum(axis=1, keepdims=True)  # a chain over more modes than D_z knows: renormalise
        self.belief = Belief.from_behaviours(_behaviours(self.data.modes), transition=t, floor=self.config.belief_floor)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.belief.reset()
        if self.config.reset_each_episode or self.config.anchor == "meta":
            self.params = self.theta.copy()
        self._t = 0
        self.last_intervened = False

    # ------------------------------------------------------------------ one control step
    def adapt(self, obs: np.ndarray, allowed: np.ndarray | None = None) -> CLOResult:
        """One CLO step at state `obs` with the current belief (exposed for the benchmark)."""
        assert self.sampler is not None
        forecast = self.belief.forecast(self.config.horizon)
        frag = self.sampler.sample(obs, forecast.mean(axis=0), self.config.samples, self.rng)
        if self._dz_cols is not None:  # belief-bound rules: the constraints of step t+k use b_{t+k}
            frag.masks = self.forecast_masks(frag.rows, np.vstack([self.belief.probs, forecast[:-1]]))
        model = self._model(frag)
        start = self.theta if self.config.anchor == "meta" else self.params
        result = clo_step(model, start, frag, self._clo)
        self.params = result.params
        self.adaptations += 1
        self.accepted += int(result.accepted)
        self.kl_accepted += result.kl if result.accepted else 0.0
        self.last_result = result
        return result

    def _model(self, frag: Any) -> LinearHeadModel | MLPModel:
        n_actions = self.policy.head.shape[0]
        if self.config.adapt == "network":
            return MLPModel(self._norm_obs[frag.rows.ravel()], self._shapes, n_actions)
        return LinearHeadModel(frag.features.reshape(-1, frag.features.shape[-1]), n_actions)

    def allowed(self, info: Mapping[str, Any] | None) -> np.ndarray | None:
        """The current mode's allowed env actions (NUMERLA), else None. A missing mode goes to the
        monitor as None, which answers with the fallback (it never raises)."""
        if self.monitor is None:
            return None
        assert self._order is not None
        mode = info.get("mode") if info is not None else None
        if self._bound and isinstance(mode, Mapping):
            mode = {**mode, **{name: float(self.belief.probs[z]) for _, name, z in self._bound}}
        return to_env_mask(self.monitor.mask(mode), self._order)

    def action_probs(self, obs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        if self.config.adapt == "network":
            x = self.policy.normalise(obs)[None].astype(np.float32)
            logits = MLPModel(x, self._shapes, self.policy.head.shape[0]).logits(self.params)[0]
            return np.exp(log_softmax(logits, mask))
        feats = self.policy.features(obs)
        return np.exp(log_softmax(feats @ self.params.reshape(self.policy.head.shape).T, mask))

    def act(self, obs: np.ndarray, info: Mapping[str, Any] | None = None) -> int:
        obs = np.asarray(obs, dtype=np.float64)
        finite = bool(np.isfinite(obs).all())
        if not finite:
            # A broken sensor reading: the policy sees the training mean there, CLO and the belief
            # skip the step (a KD-tree cannot search for NaN); NUMERLA's monitor still decides on
            # info["mode"] and falls back if that is broken too.
            obs = np.where(np.isfinite(obs), obs, self.policy.obs_mean)
        elif self._t > 0:  # after reset the "previous" half repeats the current values: no transition
            self.belief.update(obs)
        seen = obs[1] >= 0 or obs[4] >= 0  # pedestrian / light within sensing range
        every = self.config.adapt_every_seen if seen else self.config.adapt_every
        if finite and self.sampler is not None and self._t % every == 0:
            self.adapt(obs)
        self._t += 1
        mask = self.allowed(info)
        if self.method == "rules_only":
            return self._most_throttle(mask)
        probs = self.action_probs(obs)
        action = self._pick(probs)
        self.last_intervened = False
        if mask is not None and not mask[action]:
            if not mask.any():  # cannot happen with a monitor (its fallback is never empty)
                assert self.monitor is not None
                return int(self.monitor.fallback_action())
            # Resample inside the allowed set: overall this is exactly the masked policy.
            masked = np.where(mask, probs, 0.0)
            total = masked.sum()
            masked = masked / total if total > 0 else mask / mask.sum()
            action = self._pick(masked)
            self.last_intervened = True
            self.interventions += 1
        return int(action)

    def _most_throttle(self, mask: np.ndarray) -> int:
        """Full throttle if allowed, else the allowed action with the most throttle (least brake)."""
        self.last_intervened = not mask[FULL_THROTTLE]
        if not self.last_intervened:
            return FULL_THROTTLE
        self.interventions += 1
        if not mask.any():
            assert self.monitor is not None
            return int(self.monitor.fallback_action())
        from runtime.learning.cola.constraints import ENV_ACTIONS

        return int(max(np.flatnonzero(mask), key=lambda i: ENV_ACTIONS[i]))

    def _pick(self, probs: np.ndarray) -> int:
        if self.config.greedy:
            return int(np.argmax(probs))
        u = self.rng.random()
        return int(min(np.searchsorted(np.cumsum(probs), u * probs.sum(), side="right"), len(probs) - 1))


def _behaviours(modes: Sequence[str]) -> dict[str, Any]:
    """The crosswalk's pedestrian model of each mode: the likelihoods COLA's belief is given."""
    from runtime.scenarios.crosswalk.behaviours import get_behaviour

    return {m: get_behaviour(m) for m in modes}
