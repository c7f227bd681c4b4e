"""Modes for the random rule files of `tests.strategies.rulesets`, and the comparison of two decisions.

`modes(gen)` draws modes for a generated file, biased to the places where bugs live: exactly on
guard thresholds and range ends (and one ulp either side), near the zero set of multi-variable
comparisons, and outside the mode space (NaN, inf, out of range, unknown members, missing
fields). `assert_same_decision` is the differential tests' equality of two `Decision`s.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from hypothesis import strategies as st

from numerla_dsl import ir as I

if TYPE_CHECKING:
    from tests.strategies.rulesets import GeneratedRuleset

# ----------------------------------------------------------------------------------------------
# Modes
# ----------------------------------------------------------------------------------------------

MISSING = object()  # marks a field to leave out of the mapping


def _around(x: float) -> list[float]:
    return [x, math.nextafter(x, math.inf), math.nextafter(x, -math.inf)]


def _real_values(var: I.RealVar, thresholds: list[Fraction], out_of_space: bool) -> st.SearchStrategy[Any]:
    lo, hi = float(var.lo), float(var.hi)
    inside = [v for t in thresholds for v in _around(float(t)) if var.lo <= Fraction(v) <= var.hi]
    ends = [lo, hi, math.nextafter(lo, math.inf), math.nextafter(hi, -math.inf)]
    options = [st.floats(lo, hi), st.sampled_from(ends)]
    if math.ceil(lo) <= math.floor(hi):  # a Python int is converted to float64 first
        options.append(st.integers(math.ceil(lo), math.floor(hi)))
    if inside:
        options += [st.sampled_from(inside)] * 2
    valid = st.one_of(*options)
    if not out_of_space:
        return valid
    bad = st.sampled_from(
        [math.nan, math.inf, -math.inf, math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf), hi + 1.0, lo - 7.5, MISSING]
    )
    return bad


def _enum_values(var: I.EnumVar, out_of_space: bool) -> st.SearchStrategy[Any]:
    n = len(var.members)
    valid = st.one_of(st.sampled_from(var.members), st.integers(0, n - 1), st.integers(0, n - 1).map(float))
    if not out_of_space:
        return valid
    bad = st.sampled_from(["no_such_member", n, -1, 0.5, math.nan, math.inf, MISSING])
    return bad


@st.composite
def modes(draw: Any, gen: GeneratedRuleset, out_of_space: bool = True) -> dict[str, Any]:
    """A mode for `gen` as a mapping (member names, or indices as int or float, for enums).

    With `out_of_space`, about one mode in four has one or two bad fields (NaN, inf, out of range,
    unknown member, missing).
    """
    names = [v.name for v in gen.ir.mode]
    bad: set[str] = set()
    if out_of_space and draw(st.integers(0, 3)) == 3:
        bad = set(draw(st.lists(st.sampled_from(names), min_size=1, max_size=2, unique=True)))
    m: dict[str, Any] = {}
    for var in gen.ir.mode:
        if isinstance(var, I.RealVar):
            v = draw(_real_values(var, gen.thresholds.get(var.name, []), var.name in bad))
        else:
            v = draw(_enum_values(var, var.name in bad))
        if v is not MISSING:
            m[var.name] = v
    # Sometimes move one variable onto the zero set of a multi-variable comparison (a near-tie).
    if gen.forms and draw(st.integers(0, 2)) == 0:
        form = draw(st.sampled_from(gen.forms))
        names = sorted(form.coeffs)
        target = draw(st.sampled_from(names))
        others = [n for n in names if n != target]
        if all(isinstance(m.get(n), float) and math.isfinite(m[n]) for n in others):
            rest = form.const + sum(form.coeffs[n] * Fraction(m[n]) for n in others)
            x = float(-rest / form.coeffs[target])
            var = gen.ir.mode_var(target)
            if var.lo <= Fraction(x) <= var.hi:
                m[target] = draw(st.sampled_from(_around(x)))
    return m


def as_vector(ir: I.RulesetIR, mode: dict[str, Any]) -> list[float] | None:
    """The mode as a float vector in declaration order (enum members as indices); None if a field
    is missing or an unknown member name cannot be written as a number."""
    out: list[float] = []
    for var in ir.mode:
        if var.name not in mode:
            return None
        v = mode[var.name]
        if isinstance(var, I.EnumVar) and isinstance(v, str):
            if v not in var.members:
                return None
            v = var.members.index(v)
        out.append(float(v))
    return out


def assert_same_decision(a: Any, b: Any, where: str = "") -> None:
    """Two `Decision`s agree: the same rule, source, reason and masks; intervals to a few ulps.

    Interval endpoints that move with the mode are floats near an exact rational (see
    numerla_dsl.compiled), so they are compared with a tolerance; everything else (including
    which ends are open) exactly.
    """
    import numpy as np

    ctx = f" ({where})" if where else ""
    assert (a.rule, a.index, a.source, a.reason_code, a.out_of_space) == (
        b.rule,
        b.index,
        b.source,
        b.reason_code,
        b.out_of_space,
    ), f"{a} != {b}{ctx}"
    assert a.reason == b.reason, f"{a.reason!r} != {b.reason!r}{ctx}"
    assert a.masks.keys() == b.masks.keys(), ctx
    for k in a.masks:
        assert np.array_equal(a.masks[k], b.masks[k]), f"mask {k}: {a.masks[k]} != {b.masks[k]}{ctx}"
    assert a.intervals.keys() == b.intervals.keys(), ctx
    for k in a.intervals:
        for x, y in zip(a.intervals[k], b.intervals[k]):
            assert math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-12), f"interval {k}: {a.intervals[k]} != {b.intervals[k]}{ctx}"
        assert a.interval_open.get(k) == b.interval_open.get(k), f"open ends {k}: {a.interval_open.get(k)} != {b.interval_open.get(k)}{ctx}"
