"""The reference interpreter: walks the IR tree directly with exact rationals. It is the oracle.

It is deliberately simple and slow: every number is a `Fraction`, a float input `x` is taken as the
exact rational `Fraction(x)` (Python ints and Fractions are first converted to float64, as in the
compiled function), and each step reads like the contract (docs/language.md, "Meaning at run
time"): rule 1 (out of the mode space -> fallback), rule 2 (first rule whose `when` holds, then
`otherwise`, then the fallback), rule 3 (the decision carries the allowed set).

An allowed set that is empty for this mode (its bounds move with the mode) is reported as the
fallback with reason code "empty_set": nothing may silently pick another rule.

It shares no code with the compiled function (`numerla_dsl.compiled`) beyond the IR and the
`Decision` type, so that the differential tests compare two independent implementations: it
reads a mode with its own exact checks. `holds` / `value` / `compare` are the exact evaluation of
a predicate at a rational point; the analyses confirm their witnesses with them too.
"""

from __future__ import annotations

import math
import numbers
from fractions import Fraction
from typing import Any, Mapping, Sequence

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.decision import Decision, reason_text
from numerla_dsl.float_sets import float_interval, point_float
from numerla_dsl.nonlinear import exact

Values = dict[str, Fraction | int]  # real -> exact value, enum -> member index
Point = Mapping[str, "Fraction | str"]  # real -> exact value, enum -> member name

_ABSENT = object()


# -- the exact evaluation of predicates at a point ---------------------------------------------


def value(e: I.Expr, point: Point) -> Fraction:
    """The exact value of a linear (or, v2, polynomial) expression at `point`."""
    if not isinstance(e, I.Linear):
        return exact(e, point)  # type: ignore[arg-type]
    total = Fraction(e.const)
    for n, c in e.coeffs.items():
        total += Fraction(c) * point[n]  # type: ignore[operator]
    return total


def compare(v: Fraction, op: str) -> bool:
    """`v OP 0`."""
    fn = I.COMPARE.get(op)
    if fn is None:
        raise ValueError(f"unknown comparison {op!r}")
    return fn(v, 0)


def _same(a: Fraction | str, b: Fraction | str) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return Fraction(a) == Fraction(b)


def _control(controls: Point | None, name: str) -> Fraction | str:
    if controls is None or name not in controls:
        raise ValueError(f"no value for control {name!r}")
    return controls[name]


def holds(p: I.Pred, point: Point, controls: Point | None = None) -> bool:
    """Truth of a predicate at a mode (and, for `require` constraints, at control values).

    A symbolic control value compared with a number (`lane < 2` with lane = LEFT) is false: the
    front end rejects such a comparison (SSC003), and a value of the wrong kind is never inside a
    numeric bound."""
    if isinstance(p, I.Const):
        return p.value
    if isinstance(p, I.Cmp):
        return compare(value(p.expr, point), p.op)
    if isinstance(p, I.EnumIn):
        return point[p.var] in p.members
    if isinstance(p, I.And):
        return all(holds(a, point, controls) for a in p.args)
    if isinstance(p, I.Or):
        return any(holds(a, point, controls) for a in p.args)
    if isinstance(p, I.Not):
        return not holds(p.arg, point, controls)
    if isinstance(p, I.CtlCmp):
        a = _control(controls, p.control)
        return not isinstance(a, str) and compare(Fraction(a) - value(p.bound, point), p.op)
    if isinstance(p, I.CtlIn):
        a = _control(controls, p.control)
        return any(_same(a, v) for v in p.values)
    raise ValueError(f"unknown predicate node {type(p).__name__}")


class Interpreter:
    def __init__(self, ir: I.RulesetIR):
        self.ir = ir
        self.vars = {v.name: v for v in ir.mode}

    # -- rule 1: the mode space ----------------------------------------------------------------
    def read(self, mode: Mapping[str, Any] | Sequence[Any] | np.ndarray) -> Values | Decision:
        """The mode's exact values, or the fallback decision saying why it is out of the space.

        ValueError for a mode of the wrong shape or a value of the wrong type (a programmer error)."""
        values: Values = {}
        for var, raw in zip(self.ir.mode, self._raw(mode)):
            v, code = _exact_value(var, raw)
            if code is not None:
                shown = None if raw is _ABSENT else raw
                if shown is not None and not isinstance(shown, str):
                    try:
                        shown = float(shown)
                    except (OverflowError, TypeError, ValueError):
                        pass
                return self.fallback(code, reason_text(code, var, shown))
            values[var.name] = v  # type: ignore[assignment]
        return values

    def _raw(self, mode: Any) -> list[Any]:
        names = [v.name for v in self.ir.mode]
        if isinstance(mode, Mapping):
            for k in mode:
                if k not in self.vars:
                    raise ValueError(f"unknown mode variable {k!r}; known: {', '.join(names)}")
            return [mode.get(n, _ABSENT) for n in names]
        if isinstance(mode, np.ndarray):
            if mode.ndim != 1 or mode.dtype.kind not in "biuf":
                raise ValueError(f"a single mode vector must be 1-D and numeric; got {mode.dtype} {mode.shape}")
            mode = mode.tolist()
        if isinstance(mode, (str, bytes)) or not isinstance(mode, Sequence) or len(mode) != len(names):
            raise ValueError(f"a mode is a mapping or a sequence of {len(names)} values ({', '.join(names)})")
        return list(mode)

    def point(self, values: Values) -> dict[str, Fraction | str]:
        """`values` with each enumeration's member index replaced by the member's name."""
        return {n: self.vars[n].members[v] if isinstance(self.vars[n], I.EnumVar) else v  # type: ignore[union-attr,index]
                for n, v in values.items()}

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
        point = self.point(values)
        for k, rule in enumerate(self.ir.rules):
            if holds(rule.when, point):
                return k
        return None

    def holds(self, p: Any, values: Values, actions: Mapping[str, Fraction | str] | None = None) -> bool:
        """Truth of a predicate at the values `read` gives (and, for `require` constraints, an action)."""
        return holds(p, self.point(values), actions)

    def first_failed(self, when: Any, values: Values) -> Any:
        """The first conjunct of `when` that is false, looking inside nested conjunctions (a chained
        comparison `0 <= x < 10` is one): the whole `when` if it is not a conjunction."""
        if isinstance(when, I.And):
            point = self.point(values)
            for a in when.args:
                if not holds(a, point):
                    return self.first_failed(a, values) if isinstance(a, I.And) else a
        return when

    def forbidding(self, allow: I.AllowSet, values: Values) -> I.AllowSet:
        """(v2) The allowed set intersected with every `forbid` whose condition holds here."""
        point = self.point(values)
        extra = [c for f in self.ir.forbids if holds(f.when, point) for c in f.allow.constraints]
        return allow if not extra else I.AllowSet.model_construct(constraints=[*allow.constraints, *extra])

    # -- rule 3: the allowed set ---------------------------------------------------------------
    def allowed(self, allow: I.AllowSet, values: Values, index: int | None, label: str) -> Decision:
        masks: dict[str, np.ndarray] = {}
        intervals: dict[str, tuple[float, float]] = {}
        opens: dict[str, tuple[bool, bool]] = {}
        for ctl in self.ir.controls:
            cons = [c for c in allow.constraints if c.control == ctl.name]
            if isinstance(ctl, I.Interval):
                # the floats of the exact set (`float_sets`): an exact set that holds no float is empty
                got = float_interval(*self._interval(ctl, cons, values))
                if got is None:
                    return self.fallback("empty_set", reason_text("empty_set", None, rule=label, control=ctl.name))
                intervals[ctl.name] = (got[0], got[1])
                opens[ctl.name] = (got[2], got[3])
                continue
            mask = np.array([self._choice_allowed(ctl, ch, cons, values) for ch in ctl.choices], dtype=bool)
            if not mask.any():
                return self.fallback("empty_set", reason_text("empty_set", None, rule=label, control=ctl.name))
            masks[ctl.name] = mask
        return Decision.of_rule(self.ir, index, masks, intervals, opens)

    def _interval(self, ctl: I.Interval, cons: list[Any], values: Values) -> tuple[Fraction, bool, Fraction, bool]:
        """The exact allowed interval (lo, lo_open, hi, hi_open) of an interval control."""
        lo, lo_open, hi, hi_open = Fraction(ctl.lo), False, Fraction(ctl.hi), False
        for con in cons:
            if isinstance(con, I.Member):  # `a == V` on an interval: the point V
                op, b = "==", Fraction(con.values[0])
            else:
                op, b = con.op, value(con.bound, self.point(values))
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
        return lo, lo_open, hi, hi_open

    def exact_interval(self, mode: Mapping[str, Any] | Sequence[Any] | np.ndarray, control: str) -> tuple[Fraction, bool, Fraction, bool] | None:
        """The exact allowed interval (lo, lo_open, hi, hi_open) of the interval control `control` at
        `mode`, as the deciding rule (or otherwise) and the forbids in force make it; None where the
        mode is out of the space or no rule decides. (It may be empty, or hold no float.)"""
        values = self.read(mode)
        if isinstance(values, Decision):
            return None
        k = self.deciding_index(values)
        allow = self.ir.rules[k].allow if k is not None else (self.ir.otherwise.allow if self.ir.otherwise else None)
        if allow is None:
            return None
        ctl = self.ir.control(control)
        assert isinstance(ctl, I.Interval), control
        cons = [c for c in self.forbidding(allow, values).constraints if c.control == control]
        return self._interval(ctl, cons, values)

    def _choice_allowed(self, ctl: Any, choice: Fraction | str, cons: list[Any], values: Values) -> bool:
        for con in cons:
            if isinstance(con, I.Member):
                if isinstance(choice, str):
                    if choice not in con.values:
                        return False
                elif not any(not isinstance(v, str) and Fraction(v) == choice for v in con.values):
                    return False
            elif isinstance(choice, str) or not compare(Fraction(choice) - value(con.bound, self.point(values)), con.op):
                return False
        return True

    def fallback(self, code: str, reason: str) -> Decision:
        masks: dict[str, np.ndarray] = {}
        intervals: dict[str, tuple[float, float]] = {}
        for ctl in self.ir.controls:
            v = self.ir.fallback.values[ctl.name]
            if isinstance(ctl, I.Interval):
                f = point_float(Fraction(v), ctl.lo, ctl.hi)  # rounded inwards (float_sets)
                intervals[ctl.name] = (f, f)
            else:
                masks[ctl.name] = np.array(
                    [c == v if isinstance(c, str) else (not isinstance(v, str) and c == Fraction(v)) for c in ctl.choices]
                )
        return Decision.of_fallback(code, reason, masks, intervals)


def _exact_value(var: I.RealVar | I.EnumVar, raw: Any) -> tuple[Fraction | int | None, str | None]:
    """(exact value / member index, None) or (None, reason code), read as the contract says: a
    number is converted to float64 first, then taken exactly."""
    if raw is _ABSENT or raw is None:
        return None, "missing"
    if isinstance(raw, str) and isinstance(var, I.EnumVar):
        return (var.members.index(raw), None) if raw in var.members else (None, "unknown_member")
    if isinstance(raw, (bool, np.bool_)):  # the contract: a flag is no distance and no member
        raise ValueError(f"mode variable {var.name!r} got a bool ({raw!r})")
    if isinstance(raw, str) or not isinstance(raw, numbers.Real):
        kind = "real" if isinstance(var, I.RealVar) else "an enumeration"
        raise ValueError(f"mode variable {var.name!r} is {kind}; got {type(raw).__name__} {raw!r}")
    try:
        x = float(raw)
    except OverflowError:  # a huge int or Fraction
        return None, "out_of_range" if isinstance(var, I.RealVar) else "unknown_member"
    if math.isnan(x):
        return None, "nan"
    if math.isinf(x):
        return None, "infinite"
    q = Fraction(x)
    if isinstance(var, I.RealVar):
        return (q, None) if var.lo <= q <= var.hi else (None, "out_of_range")
    if q.denominator != 1 or not 0 <= q < len(var.members):
        return None, "unknown_member"
    return int(q), None


def decide(ir: I.RulesetIR, mode: Mapping[str, Any] | Sequence[Any] | np.ndarray) -> Decision:
    """One-shot: the oracle's decision for `mode`."""
    return Interpreter(ir).decide(mode)
