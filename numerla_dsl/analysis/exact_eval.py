"""Exact evaluation of IR predicates and allowed sets at one rational point.

Used to confirm a candidate witness without the solver (the interval prefilter's center points) and to
check that a replayed counterexample really breaks a requirement. Reals are Fractions, so the verdict
is exact for the point given (a float is an exact rational too).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Mapping

from numerla_dsl.nonlinear import exact
from numerla_dsl.ir import (
    COMPARE,
    AllowSet,
    And,
    Cmp,
    Const,
    CtlCmp,
    CtlIn,
    EnumIn,
    Expr,
    Linear,
    Member,
    Not,
    Or,
    Pred,
)

Point = Mapping[str, "Fraction | str"]


def value(lin: Expr, point: Point) -> Fraction:
    if not isinstance(lin, Linear):
        return exact(lin, point)  # type: ignore[arg-type]
    total = lin.const
    for n, c in lin.coeffs.items():
        total += c * point[n]  # type: ignore[operator]
    return total


def compare(v: Fraction, op: str) -> bool:
    """`v OP 0`."""
    return COMPARE[op](v, 0)


def _control_value(controls: Point, name: str) -> Fraction | str:
    if name not in controls:
        raise KeyError(f"no value for control {name!r}")
    return controls[name]


def holds(p: Pred, mode: Point, controls: Point | None = None) -> bool:
    if isinstance(p, Const):
        return p.value
    if isinstance(p, Cmp):
        return compare(value(p.expr, mode), p.op)
    if isinstance(p, EnumIn):
        return mode[p.var] in p.members
    if isinstance(p, And):
        return all(holds(a, mode, controls) for a in p.args)
    if isinstance(p, Or):
        return any(holds(a, mode, controls) for a in p.args)
    if isinstance(p, Not):
        return not holds(p.arg, mode, controls)
    if isinstance(p, CtlCmp):
        a = _control_value(controls or {}, p.control)
        return compare(Fraction(a) - value(p.bound, mode), p.op)  # type: ignore[arg-type]
    if isinstance(p, CtlIn):
        a = _control_value(controls or {}, p.control)
        return any(_same(a, v) for v in p.values)
    raise TypeError(type(p).__name__)


def _same(a: Fraction | str, b: Fraction | str) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return Fraction(a) == Fraction(b)


def allowed(allow: AllowSet, mode: Point, controls: Point) -> bool:
    """The control values given (only the constrained ones are looked at) lie in the allowed set."""
    for k in allow.constraints:
        if k.control not in controls:
            continue
        a = controls[k.control]
        if isinstance(k, Member):
            if not any(_same(a, v) for v in k.values):
                return False
        elif not compare(Fraction(a) - value(k.bound, mode), k.op):  # type: ignore[arg-type]
            return False
    return True
