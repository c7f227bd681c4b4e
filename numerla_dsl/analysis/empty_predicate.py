"""The emptiness of an allowed set, as a predicate over the mode (IR, quantifier-free, exact).

An allowed set is a product of per-control sets, so it is empty iff some control's set is:
* a discrete control: every choice fails one of its constraints at the mode (a `Member` fails or
  passes outright; a `Bound` `c OP bound(mode)` becomes the comparison `c - bound(mode) OP 0`);
* an interval control cut by bounds: some lower bound (its range's `lo`, `>`, `>=`, `==`) lies above
  some upper bound (`hi`, `<`, `<=`, `==`), or meets it while one of the two is strict.

Being IR, the one predicate serves the solver (`smt`), the interval prefilter (`bounds.truth`) and
the exact point evaluation (`numerla_dsl.interpreter.holds`).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Sequence

from numerla_dsl.nonlinear import constant_value, sub
from numerla_dsl.nonlinear import text as expr_text
from numerla_dsl.ir import (
    COMPARE,
    Interval,
    NEGATED,
    AllowSet,
    And,
    Bound,
    Cmp,
    Const,
    Expr,
    Linear,
    Member,
    Not,
    NumericChoice,
    Or,
    Pred,
    RulesetIR,
    SymbolicChoice,
)



_sub = sub  # a - b over `Expr` (a `Linear` when both are)


def _any(parts: list[Pred]) -> Pred:
    parts = [p for p in parts if not (isinstance(p, Const) and not p.value)]
    if any(isinstance(p, Const) and p.value for p in parts):
        return Const.trusted(value=True)
    if not parts:
        return Const.trusted(value=False)
    return parts[0] if len(parts) == 1 else Or.trusted(args=parts)


def _all(parts: list[Pred]) -> Pred:
    parts = [p for p in parts if not (isinstance(p, Const) and p.value)]
    if any(isinstance(p, Const) and not p.value for p in parts):
        return Const.trusted(value=False)
    if not parts:
        return Const.trusted(value=True)
    return parts[0] if len(parts) == 1 else And.trusted(args=parts)


def _cmp(lin: Expr, op: str) -> Pred:
    value = constant_value(lin)
    if value is not None:
        return Const.trusted(value=COMPARE[op](value, 0))
    return Cmp.trusted(expr=lin, op=op)


def choice_fails(value: Fraction, constraints: Sequence[Member | Bound]) -> Pred:
    """At the mode, the numeric choice `value` fails one of `constraints`."""
    parts: list[Pred] = []
    for k in constraints:
        if isinstance(k, Member):
            if not any(not isinstance(v, str) and Fraction(v) == value for v in k.values):
                return Const.trusted(value=True)
            continue
        parts.append(_cmp(_sub(Linear.trusted(const=value), k.bound), NEGATED[k.op]))
    return _any(parts)


def control_empty(ir: RulesetIR, control: str, constraints: Sequence[Member | Bound]) -> Pred:
    c = ir.control(control)
    if isinstance(c, SymbolicChoice):
        allowed = set(c.choices)
        for k in constraints:
            if isinstance(k, Member):
                allowed &= set(k.values)
        return Const.trusted(value=not allowed)
    members = [k for k in constraints if isinstance(k, Member)]
    if isinstance(c, NumericChoice) or members:
        if isinstance(c, NumericChoice):
            candidates = list(c.choices)
        else:  # an interval restricted to listed values: those values inside its range
            candidates = [Fraction(v) for v in members[0].values if not isinstance(v, str)]
            candidates = [v for v in candidates if c.lo <= v <= c.hi]
        return _all([choice_fails(v, constraints) for v in candidates])
    lowers: list[tuple[Expr, bool]] = [(Linear.trusted(const=c.lo), False)]
    uppers: list[tuple[Expr, bool]] = [(Linear.trusted(const=c.hi), False)]
    for k in constraints:
        assert isinstance(k, Bound)
        if k.op in (">", ">=", "=="):
            lowers.append((k.bound, k.op == ">"))
        if k.op in ("<", "<=", "=="):
            uppers.append((k.bound, k.op == "<"))
    parts: list[Pred] = []
    for lo, lo_strict in lowers:
        for hi, hi_strict in uppers:
            parts.append(_cmp(_sub(lo, hi), ">=" if (lo_strict or hi_strict) else ">"))
    return _any(parts)


def allow_key(allow: AllowSet) -> tuple:
    """A hashable key equal for allowed sets with the same constraints (text and spans aside)."""
    return tuple(
        (k.control, tuple(k.values)) if isinstance(k, Member) else
        (k.control, k.op, expr_text(k.bound))
        for k in allow.constraints
    )


def by_control(allow: AllowSet) -> dict[str, list[Member | Bound]]:
    out: dict[str, list[Member | Bound]] = {}
    for k in allow.constraints:
        out.setdefault(k.control, []).append(k)
    return out


def empty_pred(ir: RulesetIR, allow: AllowSet) -> Pred:
    """At the mode, some control's allowed set is empty (with the file's forbids in force: SSC104
    is checked on the intersection)."""
    return _any(list(empty_controls(ir, allow).values()))


def empty_controls(ir: RulesetIR, allow: AllowSet) -> dict[str, Pred]:
    """Each constrained control with the predicate "its set is empty at the mode"."""
    if not ir.forbids:
        return {name: control_empty(ir, name, ks) for name, ks in by_control(allow).items()}
    return forbid_empty_controls(ir, allow)


def forbid_empty_controls(ir: RulesetIR, allow: AllowSet) -> dict[str, Pred]:
    """(v2) `empty_controls` of the set intersected with each forbid where its condition holds:
    every combination of the forbids that constrain a control (2^n for n such forbids; a file
    has a few), each guarded by which of them hold."""
    out: dict[str, Pred] = {}
    own = by_control(allow)
    names = list(dict.fromkeys([*own, *(k.control for f in ir.forbids for k in f.allow.constraints)]))
    for name in names:
        mine = [f for f in ir.forbids if any(k.control == name for k in f.allow.constraints)]
        cases: list[Pred] = []
        for bits in range(1 << len(mine)):
            on = [f for i, f in enumerate(mine) if bits >> i & 1]
            cons = [*own.get(name, []), *(k for f in on for k in f.allow.constraints if k.control == name)]
            guard = [f.when if bits >> i & 1 else Not.trusted(arg=f.when) for i, f in enumerate(mine)]
            cases.append(_all([*guard, control_empty(ir, name, cons)]))
        out[name] = _any(cases)
    return out


def float_width(ir: RulesetIR, control: str) -> Fraction:
    """A width below which an interval of `control` may hold no float: four units in the last place
    at the largest magnitude of its range (an interval at least that wide always holds one)."""
    import math

    c = ir.control(control)
    big = max(abs(float(c.lo)), abs(float(c.hi)), 1.0)  # (an interval control's range: see ir.Interval)
    return Fraction(4 * math.ulp(big))


def _interval_sides(control: str, constraints: Sequence[Member | Bound], guard: Pred | None
                    ) -> tuple[list[tuple[Expr, Pred | None, bool]], list[tuple[Expr, Pred | None, bool]]]:
    """The lower and upper bounds that `constraints` put on the interval control `control`, each
    with the condition under which it is in force (None: always) and whether the end is closed
    (`>=`, `<=`, `==`). A `Member` on an interval is the point it names (`ir_check`: exactly one
    value), closed on both sides."""
    lowers: list[tuple[Expr, Pred | None, bool]] = []
    uppers: list[tuple[Expr, Pred | None, bool]] = []
    for k in constraints:
        if k.control != control:
            continue
        if isinstance(k, Member):
            point = Linear.trusted(const=Fraction(k.values[0]))
            lowers.append((point, guard, True))
            uppers.append((point, guard, True))
            continue
        if k.op in (">", ">=", "=="):
            lowers.append((k.bound, guard, k.op != ">"))
        if k.op in ("<", "<=", "=="):
            uppers.append((k.bound, guard, k.op != "<"))
    return lowers, uppers


def _narrow_pairs(ir: RulesetIR, allow: AllowSet, skip_float_ends: bool) -> Pred:
    """Some interval control's (lower, upper) pair in force lies less than `float_width` apart
    (`narrow_pred`); with `skip_float_ends`, only the pairs where neither end is a closed end at
    a float constant (`no_float_pred`)."""
    parts: list[Pred] = []
    for c in ir.controls:
        if not isinstance(c, Interval):
            continue
        lowers, uppers = _interval_sides(c.name, allow.constraints, None)
        lowers.insert(0, (Linear.trusted(const=c.lo), None, True))  # the declared range is closed
        uppers.insert(0, (Linear.trusted(const=c.hi), None, True))
        for f in ir.forbids:
            more_lo, more_hi = _interval_sides(c.name, f.allow.constraints, f.when)
            lowers += more_lo
            uppers += more_hi
        if skip_float_ends:
            lowers = [x for x in lowers if not _closed_float(x)]
            uppers = [x for x in uppers if not _closed_float(x)]
        w = Linear.trusted(const=float_width(ir, c.name))
        for lo, lo_when, _ in lowers:
            for hi, hi_when, _ in uppers:
                when = [g for g in (lo_when, hi_when) if g is not None]
                parts.append(_all([*when, _cmp(_sub(_sub(hi, lo), w), "<")]))
    return _any(parts)


def _closed_float(side: tuple[Expr, Pred | None, bool]) -> bool:
    """A closed end at a constant that is exactly a float (`p >= 0`, the declared range's 15)."""
    bound, _, closed = side
    value = constant_value(bound) if closed else None
    if value is None:
        return False
    try:
        return Fraction(float(value)) == value
    except OverflowError:
        return False


def narrow_pred(ir: RulesetIR, allow: AllowSet) -> Pred:
    """At the mode, some interval control's set is narrower than `float_width` (possibly holding no
    float): some lower bound lies within that width below some upper bound.

    Every interval control counts, constrained or not: its declared range alone may hold no float
    (`param p : real [2.64, 2.64]` under `allow *`). So do the forbids' bounds, each where its
    condition holds (a forbid may narrow a set that the rule leaves wide). The predicate is an
    over-approximation of "the set holds no float" (an interval at least `float_width` wide holds
    one), which is why a witness counts only once replayed."""
    return _narrow_pairs(ir, allow, False)


def no_float_pred(ir: RulesetIR, allow: AllowSet) -> Pred:
    """A weaker over-approximation of "some interval control's set is not empty and holds no
    float" than `narrow_pred` (which it implies): only the pairs of bounds where neither end is a
    closed end at a float constant (the declared range's `[0, 15]`, `p >= 2.5`).

    Why that is sound: where the set is not empty and holds no float, its tightest lower and upper
    bounds in force are less than `float_width` apart; if a tightest end can be taken closed at a
    float constant, that float lies in the (non-empty) set, so the tightest ends can be taken open
    or off the floats, which is one of the pairs kept. A set like `p <= v + 1` over `[0, 15]` has
    no such pair: it always holds 0 where it is not empty. False on a box (`bounds.truth`) means
    no mode there can show SSC104's no-float fallback, so the solver is not asked."""
    return _narrow_pairs(ir, allow, True)
