"""The monitor's JSON views: modes and allowed sets as the audit log records them (and replay
compares them).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np



if TYPE_CHECKING:
    from runtime.embedding.monitor.state import _Compiled
    from numerla_dsl.compiled import Decision


def mode_dict(state: _Compiled, mode: Any) -> dict[str, Any]:
    """The mode as {name: value} for logs and novel-mode reports (best effort, never raises)."""
    try:
        if isinstance(mode, Mapping):
            return {str(k): jsonable(v) for k, v in mode.items()}
        vals = list(np.asarray(mode, dtype=object).reshape(-1))
        names = list(state.mode_names) + [f"_{i}" for i in range(len(state.mode_names), len(vals))]
        return {n: jsonable(v) for n, v in zip(names, vals)}
    except Exception:
        return {"_unreadable": repr(mode)[:200]}


def jsonable(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.ndarray):
        return [jsonable(x) for x in v.tolist()]
    if isinstance(v, Mapping):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return repr(v)


def allowed_sets(state: _Compiled, d: "Decision") -> dict[str, Any]:
    """The allowed set in rule-file values: a list of choices, or {"lo": LO, "hi": HI, "lo_open":
    BOOL, "hi_open": BOOL} (an open end excludes its value: `p > 1` is lo 1, lo_open true)."""
    out: dict[str, Any] = {}
    for name, vals in state.choices.items():
        m = d.masks[name]
        out[name] = [vals[i] for i in range(len(vals)) if m[i]]
    for name, (lo, hi) in d.intervals.items():
        lo_open, hi_open = (d.interval_open or {}).get(name, (False, False))
        out[name] = {"lo": float(lo), "hi": float(hi), "lo_open": bool(lo_open), "hi_open": bool(hi_open)}
    return out
