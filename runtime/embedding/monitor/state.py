"""The monitor's compiled state: everything that depends on the rule version, in one immutable
`_Compiled` (swapped as one reference), and the helpers that build and read it.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from numerla_dsl.float_sets import point_float
from numerla_dsl.ir import Interval, NumericChoice, RulesetIR, SymbolicChoice


if TYPE_CHECKING:
    from numerla_dsl.compiled import Decision, Ruleset


@dataclass(frozen=True)
class _Compiled:
    """Everything that depends on the rule version; immutable, swapped as one reference."""

    ruleset: "Ruleset"
    ir: RulesetIR
    mode_names: tuple[str, ...]
    action: str  # the control that a scalar `filter(mode, action)` is about
    choices: Mapping[str, tuple[Any, ...]]  # discrete control -> values (float or str)
    numeric: Mapping[str, np.ndarray | None]  # discrete control -> float values (None if symbolic)
    fallback_values: Mapping[str, Any]  # control -> fallback value (float or str)
    fallback_index: Mapping[str, int]  # discrete control -> index of its fallback value
    fallback_decision: "Decision"
    nearest: Mapping[str, tuple[tuple[int, ...], ...]] = field(default_factory=dict)
    """discrete control -> for each proposal index, every index by replacement preference"""
    checked: dict[int, "Decision"] = field(default_factory=dict)  # id -> decisions already checked
    clamp: Mapping[str, tuple[int, float, float]] = field(default_factory=dict)  # name -> (column, lo, hi)
    units: Mapping[str, tuple[float, float]] = field(default_factory=dict)  # control -> (scale, offset)


# ---------------------------------------------------------------------- compile-time helpers


def _compile(ruleset: "Ruleset", action: str | None, clamp: Sequence[str] = (),
             units: Mapping[str, tuple[float, float]] | None = None) -> _Compiled:
    ir: RulesetIR = ruleset.ir
    choices: dict[str, tuple[Any, ...]] = {}
    numeric: dict[str, np.ndarray | None] = {}
    fb_values: dict[str, Any] = {}
    fb_index: dict[str, int] = {}
    for c in ir.controls:
        raw = ir.fallback.values[c.name]
        if isinstance(c, NumericChoice):
            vals = tuple(float(v) for v in c.choices)
            choices[c.name] = vals
            numeric[c.name] = np.array(vals, dtype=float)
            fb_values[c.name] = float(raw)
            fb_index[c.name] = vals.index(float(raw))
        elif isinstance(c, SymbolicChoice):
            choices[c.name] = tuple(c.choices)
            numeric[c.name] = None
            fb_values[c.name] = str(raw)
            fb_index[c.name] = c.choices.index(str(raw))
        else:  # the float of the range nearest the value (rounded inwards: float_sets)
            fb_values[c.name] = point_float(Fraction(raw), c.lo, c.hi)
    if action is None:
        actions = [c.name for c in ir.controls if c.role == "action"]
        action = actions[0] if actions else ir.controls[0].name
    elif action not in fb_values:
        raise ValueError(f"ruleset {ir.name!r} has no control {action!r}")
    state = _Compiled(
        ruleset=ruleset,
        ir=ir,
        mode_names=tuple(ruleset.mode_names),
        action=action,
        choices=choices,
        numeric=numeric,
        fallback_values=fb_values,
        fallback_index=fb_index,
        fallback_decision=None,  # type: ignore[arg-type]  (filled below)
    )
    nearest = {}
    for name, vals in choices.items():
        n = len(vals)
        if numeric[name] is None:  # symbolic: the first allowed in declaration order
            nearest[name] = tuple(tuple(range(n)) for _ in range(n))
        else:  # numeric: nearest in value, ties in declaration order
            nearest[name] = tuple(tuple(sorted(range(n), key=lambda j: (abs(vals[j] - vals[i]), j))) for i in range(n))
    state = dataclasses.replace(state, nearest=nearest, clamp=_clamp_table(ir, clamp), units=_units_table(ir, units))
    return dataclasses.replace(state, fallback_decision=_fallback_template(state))


def _clamp_table(ir: RulesetIR, names: Sequence[str]) -> dict[str, tuple[int, float, float]]:
    """name -> (column, lo, hi) with lo / hi the floats nearest inside the declared range."""
    from fractions import Fraction

    out = {}
    for name in names:
        col = next((i for i, v in enumerate(ir.mode) if v.name == name), None)
        if col is None or ir.mode[col].kind != "real":
            real = [v.name for v in ir.mode if v.kind == "real"]
            raise ValueError(f"clamp: {name!r} is not a real mode variable of {ir.name!r} ({', '.join(real)})")
        v = ir.mode[col]
        lo, hi = float(v.lo), float(v.hi)
        if Fraction(lo) < v.lo:
            lo = math.nextafter(lo, math.inf)
        if Fraction(hi) > v.hi:
            hi = math.nextafter(hi, -math.inf)
        out[name] = (col, lo, hi)
    return out


def _units_table(ir: RulesetIR, units: Mapping[str, tuple[float, float]] | None) -> dict[str, tuple[float, float]]:
    out = {}
    for name, pair in (units or {}).items():
        if name not in {c.name for c in ir.controls if isinstance(c, Interval)}:
            raise ValueError(f"units: {name!r} is not an interval control of {ir.name!r}")
        scale, offset = (float(x) for x in pair)
        if not (math.isfinite(scale) and math.isfinite(offset)) or scale == 0:
            raise ValueError(f"units: {name!r} needs a finite non-zero scale and a finite offset, not {pair!r}")
        out[name] = (scale, offset)
    return out


def _saturate(state: _Compiled, mode: Any) -> tuple[Any, tuple[str, ...]]:
    """The mode with the clamped variables' finite out-of-range values moved to the range ends."""
    notes = []
    is_map = isinstance(mode, Mapping)
    if not is_map and not isinstance(mode, (list, tuple, np.ndarray)):
        return mode, ()
    out = dict(mode) if is_map else list(np.asarray(mode).tolist() if isinstance(mode, np.ndarray) else mode)
    for name, (col, lo, hi) in state.clamp.items():
        key: Any = name if is_map else col
        if (is_map and name not in out) or (not is_map and col >= len(out)):
            continue
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            continue
        x = float(v)
        if not math.isfinite(x) or lo <= x <= hi:
            continue  # NaN and infinities stay fail-safe
        y = lo if x < lo else hi
        out[key] = y
        notes.append(f"clamped {name} {x:g} -> {y:g}")
    return (out if notes else mode), tuple(notes)


def _fallback_template(state: _Compiled) -> "Decision":
    """The fallback decision: the allowed set is exactly the fallback value."""
    from numerla_dsl.compiled import Decision

    masks = {name: _one_hot(len(vals), state.fallback_index[name]) for name, vals in state.choices.items()}
    intervals = {
        c.name: (state.fallback_values[c.name], state.fallback_values[c.name])
        for c in state.ir.controls
        if isinstance(c, Interval)
    }
    fields = dict(
        rule=None, index=None, source="fallback", reason=None, reason_code=None,
        out_of_space=False, masks=masks, intervals=intervals,
    )
    try:
        return Decision(**fields)
    except TypeError:  # Decision grew required fields: start from a real fallback decision
        probe = state.ruleset.decide({n: float("nan") for n in state.mode_names})
        return dataclasses.replace(probe, **fields)


def _one_hot(n: int, i: int) -> np.ndarray:
    m = np.zeros(n, dtype=bool)
    m[i] = True
    return m


def _fallback(state: _Compiled, reason: str, code: str) -> "Decision":
    return dataclasses.replace(state.fallback_decision, reason=reason, reason_code=code)


def _checked(state: _Compiled, d: "Decision") -> "Decision":
    """An empty (or unreadable) allowed set becomes the fallback."""
    if d.source == "fallback":
        return d
    for name in state.choices:
        if not np.any(d.masks[name]):
            who = d.rule or d.source
            return _fallback(state, f"{who} allows no value of {name} in this mode", "empty_set")
    for name, (lo, hi) in d.intervals.items():
        lo_open, hi_open = _opens(d, name)
        if not (lo <= hi) or (lo == hi and (lo_open or hi_open)):  # also catches NaN bounds
            who = d.rule or d.source
            return _fallback(state, f"{who} allows an empty interval [{lo}, {hi}] for {name}", "empty_set")
    return d


def _opens(d: "Decision", name: str) -> tuple[bool, bool]:
    opens = getattr(d, "interval_open", None) or {}
    return opens.get(name, (False, False))
