"""The replacement policy: which allowed action replaces a disallowed one (see the package doc).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np


from numerla_dsl.float_sets import affine_interval
from runtime.embedding.monitor.state import _Compiled, _opens

if TYPE_CHECKING:
    from numerla_dsl.compiled import Decision


# ---------------------------------------------------------------------- filtering


def _filter_one(state: _Compiled, d: "Decision", name: str, action: Any, probs: Any) -> tuple[Any, bool, Any, Any]:
    """(applied, proposal allowed?, proposed value, applied value) for one control."""
    if name not in state.choices:  # interval: clip (in rule units; env units through `units`)
        lo, hi = d.intervals[name]
        lo_open, hi_open = _opens(d, name)
        if lo_open:  # a strict end: the nearest float inside
            lo = math.nextafter(lo, math.inf)
        if hi_open:
            hi = math.nextafter(hi, -math.inf)
        try:
            raw = float(np.asarray(action, dtype=float).reshape(-1)[0])
        except Exception:  # not a number: replaced like a NaN, by the fallback clipped into the set
            raw = math.nan
        if name in state.units:
            return _filter_env(state.units[name], lo, hi, raw, state.fallback_values[name])
        if math.isnan(raw):
            y = min(max(state.fallback_values[name], lo), hi)
            return y, False, raw, y
        y = min(max(raw, lo), hi)
        return y, y == raw, raw, y
    vals = state.choices[name]
    mask = d.masks[name]
    idx = action if type(action) is int and 0 <= action < len(vals) else action_index(action, len(vals))
    if idx is not None and mask[idx]:
        return idx, True, vals[idx], vals[idx]
    choice = _preferred(np.asarray(mask, dtype=bool), probs) if probs is not None else None
    if choice is None:
        allowed = mask.tolist()
        if idx is None:  # an invalid proposal has no value to be near; take the fallback if allowed
            fb = state.fallback_index[name]
            choice = fb if allowed[fb] else allowed.index(True)
        else:  # precomputed: choices by distance in value (symbolic: declaration order)
            choice = next(j for j in state.nearest[name][idx] if allowed[j])
    return choice, False, (vals[idx] if idx is not None else action), vals[choice]


def _filter_env(units: tuple[float, float], lo: float, hi: float, raw: float, fallback: float) -> tuple[Any, bool, Any, Any]:
    """`_filter_one` for a control in env units (env = scale * rule + offset): a proposal is allowed
    iff it lies in the env image of [lo, hi] rounded inwards (`float_sets.affine_interval`, so its
    exact rule value is inside); a clipped or replaced value is clamped into that image too
    (`scale * y + offset` in floats may round out of it)."""
    scale, offset = units
    env = affine_interval(lo, hi, False, False, scale, offset)
    x = (raw - offset) / scale
    if env is None:  # the image holds no float: the nearest there is (a point set only)
        y = min(max(fallback if math.isnan(x) else x, lo), hi)
        return scale * y + offset, False, x, y
    elo, ehi = env[0], env[1]
    if not math.isnan(raw) and elo <= raw <= ehi:
        return raw, True, x, min(max(x, lo), hi)
    y = min(max(fallback if math.isnan(x) else x, lo), hi)
    return min(max(scale * y + offset, elo), ehi), False, x, y


def action_index(action: Any, n: int) -> int | None:
    """The choice index of a proposal (an int, a numpy integer, an integral float, a 1-element
    array), or None if it is not a valid index."""
    try:
        arr = np.asarray(action)
        if arr.size != 1 or arr.dtype.kind not in "iuf":
            return None
        x = arr.reshape(-1)[0].item()
        if isinstance(x, float) and not (math.isfinite(x) and x == int(x)):
            return None
        i = int(x)
    except Exception:
        return None
    return i if 0 <= i < n else None


def _preferred(mask: np.ndarray, probs: Any) -> int | None:
    try:
        p = np.asarray(probs, dtype=float).reshape(-1)
    except Exception:
        return None
    if p.shape[0] != mask.shape[0]:
        return None
    score = np.where(mask & ~np.isnan(p), p, -np.inf)
    if not np.any(score > -np.inf):
        return None
    return int(np.argmax(score))


def _filter_mapping(state: _Compiled, d: "Decision", action: Mapping[str, Any]) -> tuple[dict, bool, dict, dict]:
    applied: dict[str, Any] = {}
    allowed = True
    for name, value in action.items():
        if name not in state.fallback_values:
            raise ValueError(f"ruleset {state.ir.name!r} has no control {name!r}")
        # discrete controls are given by value here (a choice or symbol); an unknown value is
        # an invalid proposal and is replaced like one
        proposal = _index_of(state.choices[name], value) if name in state.choices else value
        _, ok, _, av = _filter_one(state, d, name, proposal, None)
        applied[name] = av
        allowed = allowed and ok
    return applied, allowed, dict(action), dict(applied)


def _index_of(values: tuple[Any, ...], value: Any) -> int:
    for i, v in enumerate(values):
        if isinstance(v, str) and v == value:
            return i
        if not isinstance(v, str) and not isinstance(value, str):
            try:
                if float(value) == v:
                    return i
            except (TypeError, ValueError):
                return -1
    return -1
