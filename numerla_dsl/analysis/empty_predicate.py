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
        return Const(value=True)
    if not parts:
        return Const(value=False)
    return parts[0] if len(parts) == 1 else Or(args=parts)


def _all(parts: list[Pred]) -> Pred:
    parts = [p for p in parts if not (isinstance(p, Const) and p.value)]
    if any(isinstance(p, Const) and not p.value for p in parts):
        return Const(value=False)
    if not parts:
        return Const(value=True)
    return parts[0] if len(parts) == 1 else And(args=parts)


def _cmp(lin: Expr, op: str) -> Pred:
    value = constant_value(lin)
    if value is not None:
        return Const(value=COMPARE[op](value, 0))
    return Cmp(expr=lin, op=op)


def choice_fails(value: Fraction, constraints: Sequence[Member | Bound]) -> Pred:
    """At the mode, the numeric choice `value` fails one of `constraints`."""
    parts: list[Pred] = []
    for k in constraints:
        if isinstance(k, Member):
            if not any(not isinstance(v, str) and Fraction(v) == value for v in k.values):
                return Const(value=True)
            continue
        parts.append(_cmp(_sub(Linear(const=value), k.bound), NEGATED[k.op]))
    return _any(parts)


def control_empty(ir: RulesetIR, control: str, constraints: Sequence[Member | Bound]) -> Pred:
    c = ir.control(control)
    if isinstance(c, SymbolicChoice):
        allowed = set(c.choices)
        for k in constraints:
            if isinstance(k, Member):
                allowed &= set(k.values)
        return Const(value=not allowed)
    members = [k for k in constraints if isinstance(k, Member)]
    if isinstance(c, NumericChoice) or members:
        if isinstance(c, NumericChoice):
            candidates = list(c.choices)
        else:  # an interval restricted to listed values: those values inside its range
            candidates = [Fraction(v) for v in members[0].values if not isinstance(v, str)]
            candidates = [v for v in candidates if c.lo <= v <= c.hi]
        return _all([choice_fails(v, constraints) for v in candidates])
    lowers: list[tuple[Expr, bool]] = [(Linear(const=c.lo), False)]
    uppers: list[tuple[Expr, bool]] = [(Linear(const=c.hi), False)]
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
            guard = [f.when if bits >> i & 1 else Not(arg=f.when) for i, f in enumerate(mine)]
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


def narrow_pred(ir: RulesetIR, allow: AllowSet) -> Pred:
    """At the mode, some interval control's set is narrower than `float_width` (possibly holding no
    float): some lower bound lies within that width below some upper bound. Own constraints only
    (the forbids' are replayed by the witness check)."""
    parts: list[Pred] = []
    for name, ks in by_control(allow).items():
        c = ir.control(name)
        if isinstance(c, (NumericChoice, SymbolicChoice)) or any(isinstance(k, Member) for k in ks):
            continue
        w = float_width(ir, name)
        lowers: list[Expr] = [Linear(const=c.lo)] + [k.bound for k in ks if isinstance(k, Bound) and k.op in (">", ">=", "==")]
        uppers: list[Expr] = [Linear(const=c.hi)] + [k.bound for k in ks if isinstance(k, Bound) and k.op in ("<", "<=", "==")]
        for lo in lowers:
            for hi in uppers:
                parts.append(_cmp(_sub(_sub(hi, lo), Linear(const=w)), "<"))
    return _any(parts)
