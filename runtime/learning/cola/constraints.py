"""The rules' allowed sets in the environment's action order, for one mode or for all of D_z.

A rule file lists the throttle choices in any order (`action throttle : {1.0, 0.5, ...}`); the env
indexes them as the paper's table (`runtime.scenarios.crosswalk.env.ACTIONS`). Matching is by value. An env
action that the rule file does not declare is never allowed.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from runtime.learning.cola.offline_data import LIGHT_CODES, OfflineData

ENV_ACTIONS: tuple[float, ...] = (0.0, 1.0, 0.5, 0.25, -1.0, -0.5, -0.25)  # = runtime.scenarios.crosswalk.env.ACTIONS


def env_order(choices: Sequence[Any], env_actions: Sequence[float] = ENV_ACTIONS) -> np.ndarray:
    """For each env action, the index of the rule choice with its value, or -1 if undeclared."""
    values = [float(c) for c in choices]
    out = np.full(len(env_actions), -1, dtype=np.int64)
    for i, a in enumerate(env_actions):
        for j, v in enumerate(values):
            if abs(v - a) < 1e-9:
                out[i] = j
                break
    return out


def to_env_mask(rule_mask: np.ndarray, order: np.ndarray) -> np.ndarray:
    """(..., n_choices) rule-order mask -> (..., n_env_actions) env-order mask."""
    padded = np.concatenate([rule_mask, np.zeros(rule_mask.shape[:-1] + (1,), dtype=bool)], axis=-1)
    return padded[..., order]  # order -1 picks the padding column (False)


def dz_rule_columns(ruleset: Any, data: OfflineData, bound: Sequence[str] = ()) -> np.ndarray:
    """(N, n_mode_vars) the rule file's mode input at every D_z transition, as `decide_batch` rows.

    The columns named in `bound` (mode variables the agent binds to belief quantities, which D_z
    does not store) are NaN, for the caller to fill."""
    from numerla_dsl.ir import EnumVar

    enums = {v.name: v for v in ruleset.ir.mode if isinstance(v, EnumVar)}
    code_to_name = {code: name for name, code in LIGHT_CODES.items()}
    cols = []
    for name in ruleset.mode_names:
        if name in bound:
            cols.append(np.full(len(data.rule_mode), np.nan))
            continue
        if name not in data.mode_columns:
            raise ValueError(f"rule mode variable {name!r} is not among D_z's columns {list(data.mode_columns)}")
        col = data.rule_mode[:, data.mode_columns.index(name)].astype(np.float64)
        if name in enums:  # D_z keeps light codes; a batch wants the member index
            members = enums[name].members
            lookup = {c: float(members.index(n)) if n in members else np.nan for c, n in code_to_name.items()}
            col = np.array([lookup.get(float(v), np.nan) for v in col])
        cols.append(col)
    return np.stack(cols, axis=1)


def action_control(ruleset: Any, action: str | None = None) -> Any:
    """The rule file's numeric discrete action control (`action` by name, or the first)."""
    from numerla_dsl.ir import NumericChoice

    controls = [c for c in ruleset.ir.controls if isinstance(c, NumericChoice) and c.role == "action"]
    control = next((c for c in controls if action is None or c.name == action), None)
    if control is None:
        raise ValueError(f"ruleset {ruleset.ir.name!r} has no numeric discrete action {action or ''}".strip())
    return control


def dz_masks(ruleset: Any, data: OfflineData, action: str | None = None) -> np.ndarray:
    """(N, 7) allowed env actions at every D_z transition, by one vectorised `decide_batch`."""
    control = action_control(ruleset, action)
    batch = ruleset.decide_batch(dz_rule_columns(ruleset, data))
    return to_env_mask(np.asarray(batch.masks[control.name], dtype=bool), env_order(control.choices))
