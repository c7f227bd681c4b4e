"""Partial evaluation of the safety model's terms: exact where the values are known, Z3 where not.

`numerla conform` knows the mode and the action of every observed transition; only the inputs are
unknown. Evaluating the updates with exact rationals wherever they do not depend on an input leaves
a few small residual constraints (the pedestrian's pace, the light), which the solver decides in
microseconds, where the whole transition with pinned values took milliseconds (the nonlinear
terms of the car alone). A value is a `Fraction` / `int` (known) or a Z3 term (residual); the
semantics are those of `verify.evaluate` (the differential test checks the two against each other).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any, Mapping, Union

import z3

from numerla_dsl import dynamics_ir as D
from numerla_dsl.ir import COMPARE

Known = Union[Fraction, int]
Value = Union[Known, z3.ExprRef]


def _known(v: Any) -> bool:
    return not isinstance(v, z3.ExprRef)


def _lift(v: Value, ctx: z3.Context, integer: bool = False) -> z3.ExprRef:
    if not _known(v):
        return v  # type: ignore[return-value]
    if integer or (isinstance(v, int) and not isinstance(v, Fraction)):
        return z3.IntVal(int(v), ctx)
    q = Fraction(v)
    return z3.RealVal(f"{q.numerator}/{q.denominator}", ctx)


class Partial:
    """`term` / `cond` memoise on the node's identity for one `env` (the lowering inlines a
    definition as one shared node, so the DAG is evaluated once, not as the tree it unfolds to);
    call `forget` before evaluating under another env."""

    def __init__(self, ctx: z3.Context):
        self.ctx = ctx
        self._memo: dict[int, tuple[object, object]] = {}

    def forget(self) -> None:
        self._memo.clear()

    def term(self, t: D.Term, env: Mapping[str, Value]) -> Value:
        hit = self._memo.get(id(t))
        if hit is not None and hit[0] is t:
            return hit[1]  # type: ignore[return-value]
        value = self._term(t, env)
        self._memo[id(t)] = (t, value)
        return value

    def _term(self, t: D.Term, env: Mapping[str, Value]) -> Value:
        if isinstance(t, D.Num):
            return t.value
        if isinstance(t, D.EnumConst):
            return t.index
        if isinstance(t, D.Var):
            return env[t.name]
        if isinstance(t, (D.Add, D.Mul)):
            values = [self.term(a, env) for a in t.args]
            if all(_known(v) for v in values):
                out = Fraction(0 if isinstance(t, D.Add) else 1)
                for v in values:
                    out = out + Fraction(v) if isinstance(t, D.Add) else out * Fraction(v)
                return out
            lifted = [_lift(v, self.ctx) for v in values]
            return z3.Sum(lifted) if isinstance(t, D.Add) else z3.Product(lifted)
        if isinstance(t, D.Ite):
            c = self.cond(t.cond, env)
            if c is True:
                return self.term(t.then, env)
            if c is False:
                return self.term(t.other, env)
            a, b = self.term(t.then, env), self.term(t.other, env)
            integer = isinstance(a, int) or isinstance(b, int) or (not _known(a) and z3.is_int(a)) or (not _known(b) and z3.is_int(b))
            return z3.If(c, _lift(a, self.ctx, integer), _lift(b, self.ctx, integer))
        raise TypeError(f"unknown term {type(t).__name__}")

    def cond(self, c: D.Cond, env: Mapping[str, Value]) -> bool | z3.BoolRef:
        hit = self._memo.get(id(c))
        if hit is not None and hit[0] is c:
            return hit[1]  # type: ignore[return-value]
        value = self._cond(c, env)
        self._memo[id(c)] = (c, value)
        return value

    def _cond(self, c: D.Cond, env: Mapping[str, Value]) -> bool | z3.BoolRef:
        if isinstance(c, D.Bool):
            return c.value
        if isinstance(c, D.Compare):
            a, b = self.term(c.left, env), self.term(c.right, env)
            if _known(a) and _known(b):
                return COMPARE[c.op](Fraction(a), Fraction(b))
            x, y = _lift(a, self.ctx), _lift(b, self.ctx)
            return {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y, "==": x == y, "!=": x != y}[c.op]
        if isinstance(c, D.EnumIs):
            v = self.term(c.term, env)
            if _known(v):
                return int(v) in c.indices
            return z3.Or([v == k for k in c.indices]) if c.indices else False
        if isinstance(c, (D.All, D.Any_)):
            parts = [self.cond(a, env) for a in c.args]
            unit, zero = (True, False) if isinstance(c, D.All) else (False, True)
            if any(p is zero for p in parts):
                return zero
            rest = [p for p in parts if p is not unit]
            if not rest:
                return unit
            return z3.And(rest) if isinstance(c, D.All) else z3.Or(rest)
        if isinstance(c, D.Neg):
            inner = self.cond(c.arg, env)
            return (not inner) if isinstance(inner, bool) else z3.Not(inner)
        raise TypeError(f"unknown condition {type(c).__name__}")
