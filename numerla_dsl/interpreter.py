"""The reference interpreter: walks the IR tree directly with exact rationals. It is the oracle.

It is deliberately simple and slow: every number is a `Fraction`, a float input `x` is taken as the
exact rational `Fraction(x)` (Python ints and Fractions are first converted to float64, as in the
compiled function), and each step reads like the contract (`../shared/spec/ssc-language.md`):
rule 1 (out of the mode space -> fallback), rule 2 (first rule whose `when` holds, then
`otherwise`, then the fallback), rule 3 (the decision carries the allowed set).

An allowed set that is empty for this mode (its bounds move with the mode) is reported as the
fallback with reason code "empty_set": nothing may silently pick another rule.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any, Mapping, Sequence

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.compiled.decision import _MISSING, Decision, raw_values, read_value, reason_text
from numerla_dsl.nonlinear import exact

Values = dict[str, Fraction | int]  # real -> exact value, enum -> member index


class Interpreter:
    def __init__(self, ir: I.RulesetIR):
        self.ir = ir
        self.vars = {v.name: v for v in ir.mode}

    # -- rule 1: the mode space ----------------------------------------------------------------
    def read(self, mode: Mapping[str, Any] | Sequence[Any] | np.ndarray) -> Values | Decision:
        """The mode's exact values, or the fallback decision saying why it is out of the space."""
        raws = raw_values(self.ir.mode, mode)
        values: Values = {}
        for var, raw in zip(self.ir.mode, raws):
            v, code = read_value(var, raw)
            if code is not None:
                shown = None if raw is _MISSING else raw
                if shown is not None and not isinstance(shown, str):
                    try:
                        shown = float(shown)
                    except (OverflowError, TypeError, ValueError):
                        pass
                return self.fallback(code, reason_text(code, var, shown))
            values[var.name] = Fraction(v) if isinstance(var, I.RealVar) else v  # type: ignore[arg-type]
        return values

    # -- rule 2: the first rule that holds -----------------------------------------------------
    def decide(self, mode: Mapping[str, Any] | Sequence[Any] | np.ndarray) -> Decision:
        values = self.read(mode)
        if isinstance(values, Decision):
            return values
        k = self.deciding_index(values)
        if k is not None:
            rule = self.ir.rules[k]
            return self.allowed(self.forbidding(rule.allow, values), values, k, f"rule {rule.name!r}")
        if self.ir.otherwise is not None:
            return self.allowed(self.forbidding(self.ir.otherwise.allow, values), values, None, "otherwise")
        return self.fallback("no_rule", reason_text("no_rule", None))

    def deciding_index(self, values: Values) -> int | None:
        for k, rule in enumerate(self.ir.rules):
            if self.holds(rule.when, values):
                return k
        return None

    def linear(self, lin: I.Expr, values: Values) -> Fraction:
        if isinstance(lin, I.Poly):
            return exact(lin, values)  # type: ignore[arg-type]
        return Fraction(lin.const) + sum((Fraction(c) * values[n] for n, c in lin.coeffs.items()), Fraction(0))

    def holds(self, p: Any, values: Values, actions: Mapping[str, Fraction | str] | None = None) -> bool:
        """Truth of a predicate at a mode (and, for `require` constraints, an action)."""
        if isinstance(p, I.Const):
            return p.value
        if isinstance(p, I.Cmp):
            return _compare(self.linear(p.expr, values), p.op, Fraction(0))
        if isinstance(p, I.EnumIn):
            var = self.vars[p.var]
            assert isinstance(var, I.EnumVar)
            return var.members[values[p.var]] in p.members  # type: ignore[index]
        if isinstance(p, I.And):
            return all(self.holds(a, values, actions) for a in p.args)
        if isinstance(p, I.Or):
            return any(self.holds(a, values, actions) for a in p.args)
        if isinstance(p, I.Not):
            return not self.holds(p.arg, values, actions)
        if isinstance(p, (I.CtlCmp, I.CtlIn)):
            if actions is None or p.control not in actions:
                raise ValueError(f"{p.text or 'predicate'} needs a value for control {p.control!r}")
            a = actions[p.control]
            if isinstance(p, I.CtlCmp):
                return not isinstance(a, str) and _compare(Fraction(a), p.op, self.linear(p.bound, values))
            return any(a == v if isinstance(v, str) or isinstance(a, str) else Fraction(a) == v for v in p.values)
        raise ValueError(f"unknown predicate node {type(p).__name__}")

    def first_failed(self, when: Any, values: Values) -> Any:
        """The first conjunct of `when` that is false, looking inside nested conjunctions (a chained
        comparison `0 <= x < 10` is one): the whole `when` if it is not a conjunction."""
        if isinstance(when, I.And):
            for a in when.args:
                if not self.holds(a, values):
                    return self.first_failed(a, values) if isinstance(a, I.And) else a
        return when

    def forbidding(self, allow: I.AllowSet, values: Values) -> I.AllowSet:
        """(v2) The allowed set intersected with every `forbid` whose condition holds here."""
        extra = [c for f in self.ir.forbids if self.holds(f.when, values) for c in f.allow.constraints]
        return allow if not extra else I.AllowSet.model_construct(constraints=[*allow.constraints, *extra])

    # -- rule 3: the allowed set ---------------------------------------------------------------
    def allowed(self, allow: I.AllowSet, values: Values, index: int | None, label: str) -> Decision:
        masks: dict[str, np.ndarray] = {}
        intervals: dict[str, tuple[float, float]] = {}
        opens: dict[str, tuple[bool, bool]] = {}
        for ctl in self.ir.controls:
            cons = [c for c in allow.constraints if c.control == ctl.name]
            if isinstance(ctl, I.Interval):
                lo, lo_open, hi, hi_open = Fraction(ctl.lo), False, Fraction(ctl.hi), False
                for con in cons:
                    if isinstance(con, I.Member):  # `a == V` on an interval: the point V
                        op, b = "==", Fraction(con.values[0])
                    else:
                        op, b = con.op, self.linear(con.bound, values)
                    if op in (">", ">=", "=="):
                        strict = op == ">"
                        if b > lo:
                            lo, lo_open = b, strict
                        elif b == lo:
                            lo_open = lo_open or strict
                    if op in ("<", "<=", "=="):
                        strict = op == "<"
                        if b < hi:
                            hi, hi_open = b, strict
                        elif b == hi:
                            hi_open = hi_open or strict
                if lo > hi or (lo == hi and (lo_open or hi_open)):
                    return self.fallback("empty_set", reason_text("empty_set", None, rule=label, control=ctl.name))
                intervals[ctl.name] = (float(lo), float(hi))
                opens[ctl.name] = (lo_open, hi_open)
                continue
            mask = np.array([self._choice_allowed(ctl, ch, cons, values) for ch in ctl.choices], dtype=bool)
            if not mask.any():
                return self.fallback("empty_set", reason_text("empty_set", None, rule=label, control=ctl.name))
            masks[ctl.name] = mask
        return Decision.of_rule(self.ir, index, masks, intervals, opens)

    def _choice_allowed(self, ctl: Any, choice: Fraction | str, cons: list[Any], values: Values) -> bool:
        for con in cons:
            if isinstance(con, I.Member):
                if isinstance(choice, str):
                    if choice not in con.values:
                        return False
                elif not any(not isinstance(v, str) and Fraction(v) == choice for v in con.values):
                    return False
            elif not _compare(Fraction(choice), con.op, self.linear(con.bound, values)):
                return False
        return True

    def fallback(self, code: str, reason: str) -> Decision:
        masks: dict[str, np.ndarray] = {}
        intervals: dict[str, tuple[float, float]] = {}
        for ctl in self.ir.controls:
            v = self.ir.fallback.values[ctl.name]
            if isinstance(ctl, I.Interval):
                intervals[ctl.name] = (float(v), float(v))
            else:
                masks[ctl.name] = np.array(
                    [c == v if isinstance(c, str) else (not isinstance(v, str) and c == Fraction(v)) for c in ctl.choices]
                )
        return Decision.of_fallback(code, reason, masks, intervals)


def _compare(a: Fraction, op: str, b: Fraction) -> bool:
    compare = I.COMPARE.get(op)
    if compare is None:
        raise ValueError(f"unknown comparison {op!r}")
    return compare(a, b)


def decide(ir: I.RulesetIR, mode: Mapping[str, Any] | Sequence[Any] | np.ndarray) -> Decision:
    """One-shot: the oracle's decision for `mode`."""
    return Interpreter(ir).decide(mode)
