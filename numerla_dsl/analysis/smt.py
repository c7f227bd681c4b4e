"""The symbolic compiler: IR -> Z3 terms, exact.

* A real mode variable is a Z3 `Real` constrained to its closed range; every number is an exact
  rational (`Fraction` -> "p/q" literal), so 1e-30 and 10**40 stay what the file says.
* An enumerated mode variable is a bounded `Int` (its member index, the encoding the compiled
  function uses for vectors), `0 <= e < len(members)`.
* `let`s are already inlined in the IR; `assume`s are compiled like any predicate.
* Each control has one value variable: a numeric choice is a `Real` equal to one of its choices
  (a finite disjunction), a symbolic choice an `Int` index, an interval control a `Real` in its range.
* An allowed set whose bounds move with the mode is a formula over mode *and* control variables:
  a choice `c` is allowed iff every `Member`/`Bound` constraint on its control holds at `c` and the
  mode; the emptiness of a control's set is the conjunction "no choice is allowed" (discrete) or
  "some lower bound exceeds some upper bound" (interval), both quantifier-free and exact.

Predicates are compiled in negation normal form with a *margin*: with `margin > 0` every atom is
strengthened by `margin * (1 + sum |coeff|)` in the direction of its polarity, so a model of the
strengthened formula is an interior point whose float rounding keeps every atom's truth value.
Margin 0 is the exact formula; the margin is only used to retry a witness whose float replay failed.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Iterable, Sequence

import z3

from numerla_dsl.analysis.emptiness import empty_pred
from numerla_dsl.ir import (
    AllowSet,
    And,
    Bound,
    Cmp,
    Const,
    CtlCmp,
    CtlIn,
    EnumIn,
    EnumVar,
    Interval,
    Linear,
    Member,
    Not,
    NumericChoice,
    Or,
    Pred,
    RealVar,
    RulesetIR,
    SymbolicChoice,
)

_NEGATED = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}


def negate_op(op: str) -> str:
    return _NEGATED[op]


class SymbolicCompiler:
    """Compiles the pieces of one `RulesetIR` into terms of one Z3 context."""

    def __init__(self, ir: RulesetIR, ctx: z3.Context | None = None):
        self.ir = ir
        self.ctx = ctx or z3.Context()
        self.reals: dict[str, z3.ArithRef] = {}
        self.enums: dict[str, z3.ArithRef] = {}
        self.enum_members: dict[str, list[str]] = {}
        self.domain: list[z3.BoolRef] = []  # ranges and enum bounds
        for v in ir.mode:
            if isinstance(v, RealVar):
                x = z3.Real(v.name, self.ctx)
                self.reals[v.name] = x
                self.domain += [x >= self.num(v.lo), x <= self.num(v.hi)]
            else:
                e = z3.Int(v.name, self.ctx)
                self.enums[v.name] = e
                self.enum_members[v.name] = list(v.members)
                self.domain += [e >= 0, e < len(v.members)]
        self.controls = {c.name: c for c in ir.controls}
        self.control_vars: dict[str, z3.ArithRef] = {}
        self.control_domain: list[z3.BoolRef] = []
        for c in ir.controls:
            if isinstance(c, NumericChoice):
                a = z3.Real(f"{c.name}!value", self.ctx)
                self.control_domain.append(self._any([a == self.num(q) for q in c.choices]))
            elif isinstance(c, SymbolicChoice):
                a = z3.Int(f"{c.name}!index", self.ctx)
                self.control_domain += [a >= 0, a < len(c.choices)]
            else:
                a = z3.Real(f"{c.name}!value", self.ctx)
                self.control_domain += [a >= self.num(c.lo), a <= self.num(c.hi)]
            self.control_vars[c.name] = a

    # --- terms -----------------------------------------------------------------------------

    def num(self, q: Fraction | int) -> z3.ArithRef:
        q = Fraction(q)
        return z3.RealVal(f"{q.numerator}/{q.denominator}", self.ctx)

    def linear(self, lin: Linear) -> z3.ArithRef:
        terms: list[z3.ArithRef] = []
        for name, c in lin.coeffs.items():
            if c == 0:
                continue
            x = self.reals[name]
            terms.append(x if c == 1 else self.num(c) * x)
        if lin.const != 0 or not terms:
            terms.append(self.num(lin.const))
        return terms[0] if len(terms) == 1 else z3.Sum(terms)

    def _true(self) -> z3.BoolRef:
        return z3.BoolVal(True, self.ctx)

    def _false(self) -> z3.BoolRef:
        return z3.BoolVal(False, self.ctx)

    def _all(self, xs: Sequence[z3.BoolRef]) -> z3.BoolRef:
        xs = list(xs)
        if not xs:
            return self._true()
        return xs[0] if len(xs) == 1 else z3.And(xs)

    def _any(self, xs: Sequence[z3.BoolRef]) -> z3.BoolRef:
        xs = list(xs)
        if not xs:
            return self._false()
        return xs[0] if len(xs) == 1 else z3.Or(xs)

    def atom(self, expr: z3.ArithRef, norm: Fraction, op: str, margin: Fraction) -> z3.BoolRef:
        """`expr OP 0`, strengthened by `margin * (1 + norm)` when margin > 0."""
        if margin == 0:
            zero = self.num(0)
            return {
                "<": lambda: expr < zero,
                "<=": lambda: expr <= zero,
                ">": lambda: expr > zero,
                ">=": lambda: expr >= zero,
                "==": lambda: expr == zero,
                "!=": lambda: expr != zero,
            }[op]()
        m = self.num(margin * (1 + norm))
        if op in ("<", "<="):
            return expr + m <= 0
        if op in (">", ">="):
            return expr - m >= 0
        if op == "==":
            return expr == 0  # an equality has no interior; it is kept exact
        return z3.Or(expr - m >= 0, expr + m <= 0)

    @staticmethod
    def _norm(lin: Linear) -> Fraction:
        return sum((abs(c) for c in lin.coeffs.values()), Fraction(0)) + abs(lin.const)

    def cmp(self, lin: Linear, op: str, margin: Fraction = Fraction(0)) -> z3.BoolRef:
        return self.atom(self.linear(lin), self._norm(lin), op, margin)

    def enum_in(self, var: str, members: Iterable[str]) -> z3.BoolRef:
        e = self.enums[var]
        names = self.enum_members[var]
        wanted = sorted({names.index(m) for m in members if m in names})
        if len(wanted) == len(names):
            return self._true()
        return self._any([e == k for k in wanted])

    # --- predicates ---------------------------------------------------------------------------

    def pred(self, p: Pred, positive: bool = True, margin: Fraction = Fraction(0)) -> z3.BoolRef:
        """The predicate (or its negation when `positive` is False), in negation normal form."""
        if isinstance(p, Const):
            return z3.BoolVal(p.value == positive, self.ctx)
        if isinstance(p, Cmp):
            return self.cmp(p.expr, p.op if positive else negate_op(p.op), margin)
        if isinstance(p, EnumIn):
            if positive:
                return self.enum_in(p.var, p.members)
            rest = [m for m in self.enum_members[p.var] if m not in p.members]
            return self.enum_in(p.var, rest)
        if isinstance(p, And):
            parts = [self.pred(a, positive, margin) for a in p.args]
            return self._all(parts) if positive else self._any(parts)
        if isinstance(p, Or):
            parts = [self.pred(a, positive, margin) for a in p.args]
            return self._any(parts) if positive else self._all(parts)
        if isinstance(p, Not):
            return self.pred(p.arg, not positive, margin)
        if isinstance(p, CtlCmp):
            return self.control_cmp(p.control, p.op if positive else negate_op(p.op), p.bound, margin)
        if isinstance(p, CtlIn):
            inside = self.control_in(p.control, p.values)
            return inside if positive else z3.Not(inside)
        raise TypeError(f"unknown predicate node {type(p).__name__}")

    # --- controls and allowed sets ----------------------------------------------------------

    def control_cmp(self, control: str, op: str, bound: Linear, margin: Fraction) -> z3.BoolRef:
        """`control OP bound(mode)` on the control's value variable."""
        a = self.control_vars[control]
        if isinstance(self.controls[control], SymbolicChoice):
            raise TypeError(f"a comparison on the symbolic control {control!r}")
        return self.atom(a - self.linear(bound), self._norm(bound) + 1, op, margin)

    def control_in(self, control: str, values: Sequence[Fraction | str]) -> z3.BoolRef:
        c = self.controls[control]
        a = self.control_vars[control]
        if isinstance(c, SymbolicChoice):
            return self._any([a == c.choices.index(v) for v in values if v in c.choices])
        return self._any([a == self.num(Fraction(v)) for v in values if not isinstance(v, str)])

    def allows(self, allow: AllowSet, margin: Fraction = Fraction(0)) -> z3.BoolRef:
        """The control values (value variables) lie in the allowed set at the mode."""
        parts: list[z3.BoolRef] = []
        for k in allow.constraints:
            if isinstance(k, Member):
                parts.append(self.control_in(k.control, k.values))
            else:
                parts.append(self.control_cmp(k.control, k.op, k.bound, margin))
        return self._all(parts)

    def fallback_allows(self) -> z3.BoolRef:
        """The fallback's allowed set: exactly the fallback value of every control."""
        parts = []
        for name, v in self.ir.fallback.values.items():
            if name in self.control_vars:
                parts.append(self.control_in(name, [v]))
        return self._all(parts)

    def empty(self, allow: AllowSet, margin: Fraction = Fraction(0)) -> z3.BoolRef:
        """At the mode, some control's allowed set is empty (so the rule allows nothing)."""
        return self.pred(empty_pred(self.ir, allow), True, margin)

    # --- models ---------------------------------------------------------------------------------

    def mode_of(self, model: z3.ModelRef) -> dict[str, Fraction | str]:
        """The mode a model gives, reals as exact rationals, enumerations as member names."""
        out: dict[str, Fraction | str] = {}
        for v in self.ir.mode:
            if isinstance(v, RealVar):
                out[v.name] = rational(model.eval(self.reals[v.name], model_completion=True))
            else:
                assert isinstance(v, EnumVar)
                k = model.eval(self.enums[v.name], model_completion=True).as_long()
                out[v.name] = v.members[k]
        return out

    def action_of(self, model: z3.ModelRef, controls: Iterable[str]) -> dict[str, Fraction | str]:
        out: dict[str, Fraction | str] = {}
        for name in controls:
            c = self.controls[name]
            val = model.eval(self.control_vars[name], model_completion=True)
            if isinstance(c, SymbolicChoice):
                out[name] = c.choices[val.as_long()]
            else:
                out[name] = rational(val)
        return out


def rational(val: z3.ExprRef) -> Fraction:
    """The exact value of a Z3 rational numeral."""
    if z3.is_int_value(val):
        return Fraction(val.as_long())
    if z3.is_rational_value(val):
        return Fraction(val.numerator_as_long(), val.denominator_as_long())
    raise ValueError(f"not a rational numeral: {val}")


def controls_in(p: Pred) -> list[str]:
    """The controls a requirement constraint mentions, in order of appearance."""
    found: list[str] = []

    def walk(q: Pred) -> None:
        if isinstance(q, (CtlCmp, CtlIn)):
            if q.control not in found:
                found.append(q.control)
        elif isinstance(q, (And, Or)):
            for a in q.args:
                walk(a)
        elif isinstance(q, Not):
            walk(q.arg)

    walk(p)
    return found


__all__ = ["SymbolicCompiler", "rational", "controls_in", "negate_op", "Interval"]
