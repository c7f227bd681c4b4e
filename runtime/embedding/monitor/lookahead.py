"""Lookahead (`Monitor.prepare`): the allowed sets of forecast steps, a distribution's steps by
intersection over its likely modes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np


from numerla_dsl.float_sets import ends_empty
from runtime.embedding.monitor.state import _Compiled, _checked, _fallback, _opens

if TYPE_CHECKING:
    from numerla_dsl.compiled import Decision


# ---------------------------------------------------------------------- lookahead


class _BadStep:
    """A forecast step that could not be read; decides as the fallback."""

    def __init__(self, why: str) -> None:
        self.why = why


def _is_distribution(item: Any) -> bool:
    if isinstance(item, (Mapping, str, bytes, np.ndarray)) or not isinstance(item, Sequence) or not item:
        return False
    return all(
        isinstance(p, (tuple, list))
        and len(p) == 2
        and isinstance(p[1], (Mapping, Sequence, np.ndarray))
        and not isinstance(p[1], (str, bytes))
        for p in item
    )


def _support(item: Any, eps: float) -> list[tuple[float, Any]]:
    """[(normalised weight, mode)] with weight >= eps, most probable first."""
    if not _is_distribution(item):
        return [(1.0, item)]
    pairs = [(float(w), m) for w, m in item]
    if any(not math.isfinite(w) or w < 0 for w, _ in pairs):
        raise ValueError("weights must be finite and non-negative")
    total = sum(w for w, _ in pairs)
    if total <= 0:
        raise ValueError("weights sum to zero")
    pairs = sorted(((w / total, m) for w, m in pairs), key=lambda p: -p[0])  # stable: ties keep order
    kept = [p for p in pairs if p[0] >= eps]
    return kept or pairs[:1]


_CHECKED_CACHE = 1024  # static decisions of one rule file are few; moving ones are not cached
_BATCH_MIN = 16  # below this many modes the generated single-mode path is faster than a batch


def _decide_many(state: _Compiled, modes: list[Any]) -> list["Decision"]:
    """Decide every mode; through `decide_batch` when there are many, else one by one."""
    if len(modes) >= _BATCH_MIN:
        try:
            return _decide_batch(state, modes)
        except Exception:
            pass  # an encoding the batch path does not take: the scalar path decides (and explains)
    return [_decide_one(state, m) for m in modes]


def _decide_one(state: _Compiled, m: Any) -> "Decision":
    if isinstance(m, _BadStep):
        return _fallback(state, m.why, "error")
    try:
        return _checked(state, state.ruleset.decide(m))
    except Exception as exc:
        return _fallback(state, f"internal error: {type(exc).__name__}: {exc}", "error")


def _decide_batch(state: _Compiled, modes: list[Any]) -> list["Decision"]:
    ir = state.ir
    X = np.array([_encode(state, m) for m in modes], dtype=float).reshape(len(modes), len(state.mode_names))
    batch = state.ruleset.decide_batch(X)
    names = [r.name for r in ir.rules]
    template = state.fallback_decision
    out: list[Decision] = []
    for i, m in enumerate(modes):
        k = int(batch.rule_index[i])
        if k == -2:  # a fallback: the scalar path gives the exact reason text
            out.append(_decide_one(state, m))
            continue
        masks = {name: batch.masks[name][i] for name in batch.masks}
        intervals = {name: (float(v[i, 0]), float(v[i, 1])) for name, v in batch.intervals.items()}
        opens = {name: (bool(v[i, 0]), bool(v[i, 1])) for name, v in batch.interval_open.items()}
        d = dataclasses.replace(
            template,
            rule=names[k] if k >= 0 else None,
            index=k if k >= 0 else None,
            source="rule" if k >= 0 else "otherwise",
            masks=masks,
            intervals=intervals,
            **({"interval_open": opens} if hasattr(template, "interval_open") else {}),
        )
        out.append(_checked(state, d))
    return out


def _encode(state: _Compiled, m: Any) -> list[float]:
    """A mode as a batch row (enumeration members as their index); anything odd raises."""
    if isinstance(m, _BadStep):
        raise ValueError(m.why)
    if not isinstance(m, Mapping):
        if any(isinstance(x, (bool, np.bool_)) for x in m):
            raise ValueError("a bool")  # the scalar path gives the "error" fallback
        row = [float(x) for x in m]
        if len(row) != len(state.mode_names):
            raise ValueError("wrong length")
        return row
    if set(m) - set(state.mode_names):
        raise ValueError("unknown mode variable")
    row = []
    for var in state.ir.mode:
        value = m.get(var.name, math.nan)
        if isinstance(value, (bool, np.bool_)):
            raise ValueError("a bool")
        if isinstance(value, str):
            if var.kind != "enum" or value not in var.members:
                raise ValueError("not a member")
            value = var.members.index(value)
        row.append(float(value))
    return row


def _intersect(state: _Compiled, ds: list["Decision"]) -> "Decision":
    """The exact intersection of the allowed sets of a distribution's modes (ds[0] is the most
    probable mode's decision, whose rule and source it keeps); the fallback where it is empty."""
    top = ds[0]
    masks = {}
    for name in state.choices:
        m = np.logical_and.reduce([np.asarray(d.masks[name], dtype=bool) for d in ds])
        if not m.any():
            return _no_common(state, ds, name)
        masks[name] = m
    intervals, opens = {}, {}
    for name in top.intervals:
        lo, lo_open = max(((float(d.intervals[name][0]), _opens(d, name)[0]) for d in ds), key=lambda e: (e[0], e[1]))
        hi, hi_open = min(((float(d.intervals[name][1]), _opens(d, name)[1]) for d in ds), key=lambda e: (e[0], not e[1]))
        if ends_empty(lo, hi, lo_open, hi_open):
            return _no_common(state, ds, name)
        intervals[name], opens[name] = (lo, hi), (lo_open, hi_open)
    return dataclasses.replace(
        top, masks=masks, intervals=intervals, interval_open=opens, out_of_space=any(d.out_of_space for d in ds)
    )


def _no_common(state: _Compiled, ds: list["Decision"], control: str) -> "Decision":
    who = ", ".join(dict.fromkeys(d.rule or d.source for d in ds))
    d = _fallback(state, f"the forecast's likely modes ({who}) allow no common value of {control}", "empty_set")
    return dataclasses.replace(d, out_of_space=any(x.out_of_space for x in ds))
