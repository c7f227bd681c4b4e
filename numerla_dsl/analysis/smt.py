"""The symbolic compiler: IR -> Z3 formulas (as SMT-LIB 2 text), exact.

* A real mode variable is a Z3 `Real` constrained to its closed range; every number is an exact
  rational (`Fraction` -> `(/ p.0 q.0)`), so 1e-30 and 10**40 stay what the file says.
* An enumerated mode variable is a bounded `Int` (its member index, the encoding the compiled
  function uses for vectors), `0 <= e < len(members)`.
* `let`s are already inlined in the IR; `assume`s are compiled like any predicate.
* Each control has one value variable: a numeric choice is a `Real` equal to one of its choices
  (a finite disjunction), a symbolic choice an `Int` index, an interval control a `Real` in its range.
* An allowed set whose bounds move with the mode is a formula over mode *and* control variables:
  a choice `c` is allowed iff every `Member`/`Bound` constraint on its control holds at `c` and the
  mode; the emptiness of a set is the mode predicate of `empty_predicate.empty_pred` (exact, quantifier-free).

Why text: building terms through the Python API costs ~0.3 ms per comparison (wrapper objects,
reference counting); SMT-LIB text is built at string speed and parsed by Z3 in C++, in one batch per
query. Every symbol is quoted (`|name|`), so no identifier of a rule file can clash with SMT-LIB.

Predicates are compiled in negation normal form with a *margin*: with `margin > 0` every atom is
strengthened by `margin * (1 + sum |coeff|)` in the direction of its polarity, so a model of the
strengthened formula is an interior point whose float rounding keeps every atom's truth value.
Margin 0 is the exact formula; the margin is only used to retry a witness whose float replay failed.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Iterable, Sequence

import z3

from numerla_dsl.analysis.empty_predicate import empty_pred
from numerla_dsl.float_sets import fallback_point
from numerla_dsl.nonlinear import constant_value
from numerla_dsl.nonlinear import norm as expr_norm
from numerla_dsl.nonlinear import smt as poly_smt
from numerla_dsl.ir import (
    NEGATED,
    AllowSet,
    And,
    Bound,
    Cmp,
    Const,
    CtlCmp,
    CtlIn,
    EnumIn,
    EnumVar,
    Linear,
    Member,
    Not,
    NumericChoice,
    Or,
    Poly,
    Pred,
    RealVar,
    RulesetIR,
    SymbolicChoice,
)

def negate_op(op: str) -> str:
    return NEGATED[op]


class SymbolicCompiler:
    """Compiles the pieces of one `RulesetIR` into SMT-LIB formulas over one Z3 context."""

    def __init__(self, ir: RulesetIR, ctx: z3.Context | None = None):
        self.ir = ir
        self.ctx = ctx or z3.Context()
        self._consts: dict[tuple[str, str], z3.ArithRef] = {}
        self.enum_members: dict[str, list[str]] = {}
        decls: list[str] = []
        self.domain: list[str] = []  # ranges and enum bounds
        for v in ir.mode:
            x = sym(v.name)
            if isinstance(v, RealVar):
                decls.append(f"(declare-const {x} Real)")
                self.domain += [f"(>= {x} {num(v.lo)})", f"(<= {x} {num(v.hi)})"]
            else:
                self.enum_members[v.name] = list(v.members)
                decls.append(f"(declare-const {x} Int)")
                self.domain += [f"(>= {x} 0)", f"(< {x} {len(v.members)})"]
        self.controls = {c.name: c for c in ir.controls}
        self.control_domain: list[str] = []
        for c in ir.controls:
            a = control_sym(c.name)
            if isinstance(c, NumericChoice):
                decls.append(f"(declare-const {a} Real)")
                self.control_domain.append(_any([f"(= {a} {num(q)})" for q in c.choices]))
            elif isinstance(c, SymbolicChoice):
                decls.append(f"(declare-const {a} Int)")
                self.control_domain += [f"(>= {a} 0)", f"(< {a} {len(c.choices)})"]
            else:
                decls.append(f"(declare-const {a} Real)")
                self.control_domain += [f"(>= {a} {num(c.lo)})", f"(<= {a} {num(c.hi)})"]
        self.declarations = "".join(decls)

    # --- terms -----------------------------------------------------------------------------

    def linear(self, lin: "Linear | Poly") -> str:
        if isinstance(lin, Poly):  # (v2) nonlinear real arithmetic; calls as `ite`
            return poly_smt(lin, sym, num)
        terms: list[str] = []
        for name, c in lin.coeffs.items():
            if c == 0:
                continue
            terms.append(sym(name) if c == 1 else f"(* {num(c)} {sym(name)})")
        if lin.const != 0 or not terms:
            terms.append(num(lin.const))
        return terms[0] if len(terms) == 1 else f"(+ {' '.join(terms)})"

    @staticmethod
    def atom(expr: str, norm: Fraction, op: str, margin: Fraction) -> str:
        """`expr OP 0`, strengthened by `margin * (1 + norm)` when margin > 0."""
        if margin == 0:
            if op == "!=":
                return f"(not (= {expr} 0.0))"
            return f"({'=' if op == '==' else op} {expr} 0.0)"
        m = num(margin * (1 + norm))
        if op in ("<", "<="):
            return f"(<= (+ {expr} {m}) 0.0)"
        if op in (">", ">="):
            return f"(>= (- {expr} {m}) 0.0)"
        if op == "==":
            return f"(= {expr} 0.0)"  # an equality has no interior; it is kept exact
        return f"(or (>= (- {expr} {m}) 0.0) (<= (+ {expr} {m}) 0.0))"

    @staticmethod
    def _norm(lin: "Linear | Poly") -> Fraction:
        return expr_norm(lin)

    def cmp(self, lin: Linear, op: str, margin: Fraction = Fraction(0)) -> str:
        return self.atom(self.linear(lin), self._norm(lin) if margin else Fraction(0), op, margin)

    def enum_in(self, var: str, members: Iterable[str]) -> str:
        names = self.enum_members[var]
        wanted = sorted({names.index(m) for m in members if m in names})
        if len(wanted) == len(names):
            return "true"
        return _any([f"(= {sym(var)} {k})" for k in wanted])

    # --- predicates ---------------------------------------------------------------------------

    def pred(self, p: Pred, positive: bool = True, margin: Fraction = Fraction(0)) -> str:
        """The predicate (or its negation when `positive` is False), in negation normal form."""
        if isinstance(p, Const):
            return "true" if p.value == positive else "false"
        if isinstance(p, Cmp):
            return self.cmp(p.expr, p.op if positive else negate_op(p.op), margin)
        if isinstance(p, EnumIn):
            if positive:
                return self.enum_in(p.var, p.members)
            return self.enum_in(p.var, [m for m in self.enum_members[p.var] if m not in p.members])
        if isinstance(p, And):
            parts = [self.pred(a, positive, margin) for a in p.args]
            return _all(parts) if positive else _any(parts)
        if isinstance(p, Or):
            parts = [self.pred(a, positive, margin) for a in p.args]
            return _any(parts) if positive else _all(parts)
        if isinstance(p, Not):
            return self.pred(p.arg, not positive, margin)
        if isinstance(p, CtlCmp):
            return self.control_cmp(p.control, p.op if positive else negate_op(p.op), p.bound, margin)
        if isinstance(p, CtlIn):
            inside = self.control_in(p.control, p.values)
            return inside if positive else f"(not {inside})"
        raise TypeError(f"unknown predicate node {type(p).__name__}")

    # --- controls and allowed sets ----------------------------------------------------------

    def control_cmp(self, control: str, op: str, bound: Linear, margin: Fraction) -> str:
        """`control OP bound(mode)` on the control's value variable."""
        c = self.controls[control]
        if isinstance(c, SymbolicChoice):
            raise TypeError(f"a comparison on the symbolic control {control!r}")
        if isinstance(c, NumericChoice) and constant_value(bound) is not None:
            margin = Fraction(0)  # a choice against a constant is exact: no interior to ask for
        expr = f"(- {control_sym(control)} {self.linear(bound)})"
        return self.atom(expr, self._norm(bound) + 1, op, margin)

    def control_in(self, control: str, values: Sequence[Fraction | str]) -> str:
        c = self.controls[control]
        a = control_sym(control)
        if isinstance(c, SymbolicChoice):
            return _any([f"(= {a} {c.choices.index(v)})" for v in values if v in c.choices])
        return _any([f"(= {a} {num(Fraction(v))})" for v in values if not isinstance(v, str)])

    def allows(self, allow: AllowSet, margin: Fraction = Fraction(0)) -> str:
        """The control values (value variables) lie in the allowed set at the mode, with every
        forbid whose condition holds (v2) in force."""
        plain = self._allows(allow, margin)
        if not self.ir.forbids:
            return plain
        return _all([plain, *(f"(or {self.pred(f.when, False)} {self._allows(f.allow, margin)})" for f in self.ir.forbids)])

    def _allows(self, allow: AllowSet, margin: Fraction) -> str:
        parts: list[str] = []
        for k in allow.constraints:
            if isinstance(k, Member):
                parts.append(self.control_in(k.control, k.values))
            else:
                parts.append(self.control_cmp(k.control, k.op, k.bound, margin))
        return _all(parts)

    def fallback_allows(self) -> str:
        """The fallback's allowed set: exactly the fallback value of every control."""
        return _all([self.control_in(n, [fallback_point(self.ir.control(n), v)])
                     for n, v in self.ir.fallback.values.items() if n in self.controls])

    def empty(self, allow: AllowSet, margin: Fraction = Fraction(0)) -> str:
        """At the mode, some control's allowed set is empty (so the rule allows nothing)."""
        return self.pred(empty_pred(self.ir, allow), True, margin)

    def ranges(self, margin: Fraction) -> list[str]:
        """The real variables' ranges shrunk by `margin * (1 + |bound|)` (interior witnesses: the float
        of a decimal endpoint may fall outside the exact range)."""
        out = []
        for v in self.ir.mode:
            if isinstance(v, RealVar):
                x = sym(v.name)
                out.append(f"(>= {x} {num(v.lo + margin * (1 + abs(v.lo)))})")
                out.append(f"(<= {x} {num(v.hi - margin * (1 + abs(v.hi)))})")
        return out

    def script(self, formulas: Iterable[str]) -> str:
        """An SMT-LIB script asserting `formulas` (with the declarations it needs)."""
        return self.declarations + "".join(f"(assert {f})" for f in formulas)

    # --- models ---------------------------------------------------------------------------------

    def _const(self, name: str, sort: str) -> z3.ArithRef:
        """The Z3 constant `name` (built once: `z3.Real` costs about as much as a model lookup)."""
        key = (name, sort)
        got = self._consts.get(key)
        if got is None:
            got = self._consts[key] = (z3.Real if sort == "Real" else z3.Int)(name, self.ctx)
        return got

    def mode_of(self, model: z3.ModelRef) -> dict[str, Fraction | str]:
        """The mode a model gives, reals as exact rationals, enumerations as member names."""
        out: dict[str, Fraction | str] = {}
        for v in self.ir.mode:
            if isinstance(v, RealVar):
                out[v.name] = self._value(model, v.name, "Real")
            else:
                assert isinstance(v, EnumVar)
                k = int(self._value(model, v.name, "Int"))
                if not 0 <= k < len(v.members):
                    raise ModelValueError(f"{v.name} = {k} is no member index")
                out[v.name] = v.members[k]
        return out

    def action_of(self, model: z3.ModelRef, controls: Iterable[str]) -> dict[str, Fraction | str]:
        out: dict[str, Fraction | str] = {}
        for name in controls:
            c = self.controls[name]
            if isinstance(c, SymbolicChoice):
                k = int(self._value(model, f"{name}!value", "Int"))
                if not 0 <= k < len(c.choices):
                    raise ModelValueError(f"{name} = {k} is no choice index")
                out[name] = c.choices[k]
            else:
                out[name] = self._value(model, f"{name}!value", "Real")
        return out

    def _value(self, model: z3.ModelRef, name: str, sort: str) -> Fraction:
        """The number `model` gives the constant `name` (every unconstrained one too: completion)."""
        try:
            val = model.eval(self._const(name, sort), model_completion=True)
        except z3.Z3Exception as e:
            raise ModelValueError(f"Z3 could not evaluate {name}: {e}") from e
        return rational(val)


def sym(name: str) -> str:
    return f"|{name}|"


def control_sym(name: str) -> str:
    return f"|{name}!value|"


def num(q: Fraction | int) -> str:
    if type(q) is not Fraction:
        q = Fraction(q)
    p = f"{abs(q.numerator)}.0" if q.denominator == 1 else f"(/ {abs(q.numerator)}.0 {q.denominator}.0)"
    return f"(- {p})" if q < 0 else p


def _all(parts: Sequence[str]) -> str:
    parts = [x for x in parts if x != "true"]
    if "false" in parts:
        return "false"
    if not parts:
        return "true"
    return parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})"


def _any(parts: Sequence[str]) -> str:
    parts = [x for x in parts if x != "false"]
    if "true" in parts:
        return "true"
    if not parts:
        return "false"
    return parts[0] if len(parts) == 1 else f"(or {' '.join(parts)})"


def conjunction(parts: Sequence[str]) -> str:
    return _all(parts)


class ModelValueError(ValueError):
    """A model gave no number for a variable (not a numeral, or Z3 failed to say which): the
    query's answer is then inconclusive (SSC107), never a crash or a made-up witness."""


def rational(val: z3.ExprRef) -> Fraction:
    """The exact value of a Z3 numeral (an algebraic one: a rational within 1e-30 of it).

    Only numerals are read through Z3's numeral API: any other value kind (an expression left
    unevaluated, an `epsilon` of an optimisation, a value whose evaluation was interrupted) is
    simplified once and otherwise refused with `ModelValueError`, as is a Z3 error on the way."""
    try:
        if z3.is_int_value(val):
            return Fraction(val.as_long())
        if z3.is_rational_value(val):
            return Fraction(val.numerator_as_long(), val.denominator_as_long())
        if z3.is_algebraic_value(val):
            # (v2) an irrational root of a polynomial constraint: a nearby rational; the witness
            # replay (and the interior retries) decide whether it shows the problem
            return rational(val.approx(30))
        if z3.is_arith(val):
            again = z3.simplify(val)
            if z3.is_int_value(again) or z3.is_rational_value(again) or z3.is_algebraic_value(again):
                return rational(again)
    except z3.Z3Exception as e:
        raise ModelValueError(f"Z3 could not give the value {val}: {e}") from e
    raise ModelValueError(f"not a number: {val}")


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


__all__ = ["SymbolicCompiler", "rational", "controls_in", "negate_op", "conjunction", "num", "sym"]
