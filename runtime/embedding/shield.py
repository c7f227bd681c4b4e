"""`SafetyShield`: a gymnasium wrapper that restricts every action to the rule file's allowed set.

The shield decides once per step, right after `reset` / `step` returned the observation the agent
acts on, so `action_masks()` (for sb3-contrib's MaskablePPO) and the next `step` use the same
decision. The mode comes from `features(obs, info)`; by default it is `info["mode"]` (the crosswalk
env provides it, in `reset`'s info too). A feature function that fails applies the fallback.

Per step, `info` gets:

* `info["shield"]`: `{"rule", "source", "reason", "intervened", "proposed", "applied", "allowed",
  "active"}` (`proposed` / `applied` are env action indices);
* flat keys for SB3's `Monitor(info_keywords=("shield_intervened", "cost"))`:
  `shield_intervened` (1.0 if the executed action differs from the proposal, else 0.0) and
  `cost`: the env's own `info["cost"]` when it reports one (the crosswalk: a collision), else
  highway-env's `info["crashed"]` as 0/1, else 0.0; plus `shield_violation` (1.0 when the
  proposal was outside the allowed set, whether or not the shield was active).

`active` chooses when the shield enforces: "train", "eval", "both" (default) or "none"; `train()`
and `eval()` switch the phase. An inactive shield still reports what it would have done
(`shield_violation`) but executes the proposal unchanged and masks nothing.

`action_values` maps env action indices to rule-file choices when their orders differ (for the
crosswalk: `runtime.scenarios.crosswalk.env.ACTIONS`); by default env index i is the rule file's choice i.
For a Box action space (a continuous control), the monitor's `units` map env values to rule-file
units and back (`Monitor(..., units={"accel": (0.2, 0.0)})` for highway-env's ContinuousAction).

Without a feature binding on an env whose info has no "mode" (highway-env's own envs), every
step falls back and the monitor warns once, naming the fix (`features=HighwayFeatures(env)`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from runtime.embedding.monitor import Assessment, FilterRecord, Monitor

ShieldPhase = Literal["train", "eval", "both", "none"]
ShieldFeatures = Callable[[Any, dict[str, Any]], Any]


class InfoMode:
    """The default feature binding: the env reports its mode in `info["mode"]`.

    A dict with as many entries as the rule file has mode variables is passed on as it is (a
    wrong name then makes the compiled function fall back, never decide wrongly); a larger one
    is cut down to the rule file's variables, so an env may report more than a rule file reads."""

    def __init__(self, monitor: Monitor) -> None:
        self.monitor = monitor

    def __call__(self, obs: Any, info: dict[str, Any]) -> dict[str, Any]:
        if "mode" not in info:  # the env does not report its mode: say how to bind one
            raise LookupError(
                "the env's info has no 'mode'; bind the mode with SafetyShield(env, monitor, features=...), "
                "for highway-env features=HighwayFeatures(env) (runtime.embedding.highway_features)"
            )
        mode = info["mode"]
        names = self.monitor.mode_names
        if len(mode) == len(names):
            return mode
        return {k: mode[k] for k in names if k in mode}


class SafetyShield(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Enforce a `Monitor` on a Discrete (or 1-D Box) action space. See the module docstring."""

    def __init__(
        self,
        env: gym.Env,
        monitor: Monitor,
        features: ShieldFeatures | None = None,
        active: ShieldPhase = "both",
        action_values: Sequence[Any] | None = None,
        training: bool = True,
    ) -> None:
        # RecordConstructorArgs would deep-copy the monitor (and its open audit log); the spec
        # should re-create the shield around the same monitor, so record the arguments as they are.
        self._saved_kwargs = dict(
            monitor=monitor, features=features, active=active, action_values=action_values, training=training
        )
        gym.Wrapper.__init__(self, env)
        if active not in ("train", "eval", "both", "none"):
            raise ValueError(f"active must be train, eval, both or none, not {active!r}")
        self.monitor = monitor
        self.features: ShieldFeatures = features or InfoMode(monitor)
        self._active: ShieldPhase = active
        self._training = training
        self._enforcing = self._compute_enforcing()
        self._discrete = isinstance(env.action_space, gym.spaces.Discrete)
        self._to_rule, self._to_env = self._index_maps(action_values)
        # plain lists for the per-step look-ups (numpy scalar indexing is slower)
        self._to_rule_list = None if self._to_rule is None else [int(i) for i in self._to_rule]
        self._to_env_list = None if self._to_env is None else [int(i) for i in self._to_env]
        self._pending: Assessment | None = None
        self.last_record: FilterRecord | None = None

    # ------------------------------------------------------------------ phase switch

    def train(self, training: bool = True) -> "SafetyShield":
        self.training = training
        return self

    def eval(self) -> "SafetyShield":
        return self.train(False)

    @property
    def active(self) -> ShieldPhase:
        return self._active

    @active.setter
    def active(self, value: ShieldPhase) -> None:
        if value not in ("train", "eval", "both", "none"):
            raise ValueError(f"active must be train, eval, both or none, not {value!r}")
        self._active = value
        self._enforcing = self._compute_enforcing()

    @property
    def training(self) -> bool:
        return self._training

    @training.setter
    def training(self, value: bool) -> None:
        self._training = bool(value)
        self._enforcing = self._compute_enforcing()

    @property
    def enforcing(self) -> bool:
        return self._enforcing

    def _compute_enforcing(self) -> bool:
        active = self._active
        return active == "both" or (active != "none" and active == ("train" if self._training else "eval"))

    # ------------------------------------------------------------------ gymnasium API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._pending = self.monitor.assess_from(self.features, obs, info)
        return obs, info

    def step(self, action: Any):
        pending = self._pending
        if pending is None:  # step before reset: let the env raise its own error
            return self.env.step(action)
        to_rule = self._to_rule_list
        if type(action) is int and (to_rule is None or 0 <= action < len(to_rule)):  # the usual case
            rule_action = action if to_rule is None else to_rule[action]
        else:
            rule_action = self._rule_action(action)
        enforcing = self._enforcing
        applied_rule, rec = self.monitor.enforce(pending, rule_action, dry_run=not enforcing)
        self.last_record = rec
        if not enforcing:
            executed = action
        elif type(applied_rule) is int and self._discrete:
            executed = applied_rule if self._to_env_list is None else self._to_env_list[applied_rule]
        else:
            executed = self._env_action(applied_rule, action)
        obs, reward, terminated, truncated, info = self.env.step(executed)
        d = pending.decision
        intervened = enforcing and rec.intervened
        info["shield"] = {
            "rule": d.rule,
            "source": d.source,
            "reason": d.reason,
            "intervened": intervened,
            "proposed": action if type(action) is int else _plain(action),
            "applied": executed if type(executed) is int else _plain(executed),
            "allowed": rec.allowed,
            "active": enforcing,
        }
        info["shield_intervened"] = 1.0 if intervened else 0.0
        info["shield_violation"] = 0.0 if rec.allowed else 1.0
        cost = info.get("cost")
        info["cost"] = cost if type(cost) is float else _cost(info)
        self._pending = self.monitor.assess_from(self.features, obs, info)
        return obs, reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """Allowed env actions for the current observation (all True when not enforcing)."""
        if not self._discrete:
            raise TypeError("action_masks() needs a Discrete action space")
        n = int(self.env.action_space.n)
        if not self.enforcing or self._pending is None:
            return np.ones(n, dtype=bool)
        try:
            mask = np.asarray(self._pending.decision.masks[self.monitor.action], dtype=bool)
            return mask[self._to_rule] if self._to_rule is not None else mask.copy()
        except Exception:  # never raise into the loop: mask to the fallback action
            out = np.zeros(n, dtype=bool)
            out[self._env_action(self.monitor.fallback_action(), 0)] = True
            return out

    # ------------------------------------------------------------------ index maps

    def _index_maps(self, action_values: Sequence[Any] | None) -> tuple[np.ndarray | None, np.ndarray | None]:
        if not self._discrete:
            return None, None
        n = int(self.env.action_space.n)
        try:
            choices = self.monitor.choices()
        except KeyError:
            raise ValueError(
                f"the env's actions are discrete but control {self.monitor.action!r} is an interval; "
                "build the Monitor with action=<a discrete control>"
            ) from None
        if len(choices) != n:
            raise ValueError(
                f"the env has {n} actions but control {self.monitor.action!r} has {len(choices)} choices"
            )
        if action_values is None:
            return None, None
        to_rule = []
        for v in action_values:
            matches = [i for i, c in enumerate(choices) if c == v or (not isinstance(c, str) and not isinstance(v, str) and float(c) == float(v))]
            if not matches:
                raise ValueError(f"action value {v!r} is not a choice of {self.monitor.action!r}: {choices}")
            to_rule.append(matches[0])
        if sorted(to_rule) != list(range(n)):
            raise ValueError("action_values must map the env's actions one-to-one onto the choices")
        to_rule_arr = np.array(to_rule, dtype=int)
        return to_rule_arr, np.argsort(to_rule_arr)

    def _rule_action(self, action: Any) -> Any:
        if type(action) is int and self._to_rule_list is None:
            return action
        if not self._discrete:
            return action
        from runtime.embedding.monitor.policy import action_index

        n = int(self.env.action_space.n)
        i = action_index(action, n)
        if i is None:
            return -1  # not an env action (1.5, "x", [1, 2]): the monitor replaces it
        return i if self._to_rule_list is None else self._to_rule_list[i]

    def _env_action(self, rule_action: Any, like: Any) -> Any:
        if type(rule_action) is int and self._discrete:
            return rule_action if self._to_env_list is None else self._to_env_list[rule_action]
        if not self._discrete:
            return np.asarray([rule_action], dtype=self.env.action_space.dtype).reshape(self.env.action_space.shape)
        i = int(rule_action)
        return int(self._to_env[i]) if self._to_env is not None else i


def _cost(info: dict[str, Any]) -> float:
    if "cost" in info:
        try:
            return float(info["cost"])
        except (TypeError, ValueError):
            return 0.0
    return 1.0 if info.get("crashed") else 0.0


def _plain(a: Any) -> Any:
    arr = np.asarray(a)
    return arr.item() if arr.size == 1 else arr.tolist()

