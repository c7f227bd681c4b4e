"""The crosswalk's side of SSCA: simulator snapshots, the action map, and the rollout behaviour.

The rule file names throttle *values*; the environment takes an *index* into
`runtime.scenarios.crosswalk.env.ACTIONS`. Everything here maps by value, so a rule file may list the choices
in any order.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS
from runtime.scenarios.crosswalk.env import ACTIONS
from runtime.synthesis.ssca.allowed_set import RolloutSpec

if TYPE_CHECKING:
    from numerla_dsl.compiled import Decision, Ruleset

#: env action indices, fastest (highest throttle) first: the preference of a speed-seeking policy
FASTEST_FIRST: tuple[int, ...] = tuple(sorted(range(len(ACTIONS)), key=lambda i: -ACTIONS[i]))


def snapshot(env: Any) -> Any:
    """A copy of the unwrapped crosswalk env, for lookahead rollouts.

    Behaviours are immutable and hold a `mappingproxy` (which `deepcopy` cannot copy), so the copy
    shares them: they are pre-entered in the deepcopy memo.
    """
    base = getattr(env, "unwrapped", env)
    memo = {id(b): b for b in BEHAVIOURS.values()}
    return copy.deepcopy(base, memo)


def step_info(info: Mapping[str, Any]) -> tuple[dict[str, Any], bool]:
    return dict(info["mode"]), bool(info["collision"])


class ActionMap:
    """Between the rule file's throttle choices and the environment's action indices."""

    def __init__(self, ruleset: "Ruleset", control: str = "throttle") -> None:
        from numerla_dsl.ir import NumericChoice

        c = ruleset.ir.control(control)
        if not isinstance(c, NumericChoice):
            raise ValueError(f"{control!r} must be a discrete numeric action")
        self.control = control
        values = [float(v) for v in c.choices]
        missing = sorted(set(ACTIONS) - set(values))
        if missing:
            raise ValueError(f"the rule file's {control!r} lacks the env's throttle values {missing}")
        self.rule_to_env = np.array([ACTIONS.index(v) if v in ACTIONS else -1 for v in values])
        self.env_to_rule = np.array([values.index(a) for a in ACTIONS])
        self.fallback_env = ACTIONS.index(float(ruleset.ir.fallback.values[control]))

    def env_mask(self, decision: "Decision") -> np.ndarray:
        rule_mask = np.asarray(decision.masks[self.control], dtype=bool)
        return rule_mask[self.env_to_rule]

    @staticmethod
    def values(indices: tuple[int, ...] | list[int]) -> list[float]:
        return [ACTIONS[i] for i in indices]


def fastest_allowed(mask: np.ndarray) -> int:
    """The speed-seeking task policy behind the shield: the highest throttle the rules allow."""
    for a in FASTEST_FIRST:
        if mask[a]:
            return a
    raise RuntimeError("no action allowed")


def rollout_spec(base: "Ruleset", in_partition: Callable[[Mapping[str, Any]], bool]) -> RolloutSpec:
    """Rollouts act from the candidate set inside the partition and, elsewhere, as the
    speed-seeking policy under the base rules (which give the fallback out of their mode space)."""
    amap = ActionMap(base)

    def base_mask(mode: Mapping[str, Any]) -> np.ndarray:
        return amap.env_mask(base.decide(mode))

    return RolloutSpec(
        in_partition=in_partition,
        base_mask=base_mask,
        step_info=step_info,
        preference=FASTEST_FIRST,
        copy_env=snapshot,
    )
