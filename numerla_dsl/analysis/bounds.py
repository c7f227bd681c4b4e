"""Interval prefilters: exact bound propagation over the mode ranges, to skip solver calls.

A `Box` over-approximates a set of modes: an interval (with strictness) per real variable and a set of
members per enumeration. `pred_box` gives a box containing every mode of a box that satisfies a
predicate (one round of bound propagation for multi-variable comparisons); `truth` tells whether a
predicate holds on *all* modes of a box, on *none*, or either (None). All arithmetic is on Fractions,
so a verdict here is as exact as the solver's; an undecided case goes to the solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Optional

from numerla_dsl.ir import COMPARE, FLIPPED, And, Cmp, Const, EnumIn, Expr, Linear, Not, Or, Pred, RealVar, RulesetIR
from numerla_dsl.nonlinear import value_range

from numerla_dsl.analysis.smt import negate_op

# (lo, lo_strict, hi, hi_strict)
Span1 = tuple[Fraction, bool, Fraction, bool]


@dataclass(frozen=True)
class Box:
    reals: dict[str, Span1]
    enums: dict[str, frozenset[str]]
    void: bool = False  # known empty (a false constant), whatever the intervals say
    _empty: Optional[bool] = field(default=None, compare=False, repr=False)  # `is_empty`, once known
    # What the box's users derive from it once (it is immutable), e.g. `sampling`'s float bounds.
    derived: dict = field(default_factory=dict, compare=False, repr=False)

    def is_empty(self) -> bool:
        if self._empty is None:
            object.__setattr__(self, "_empty", self._compute_empty())  # a cache on an immutable box
        return self._empty  # type: ignore[return-value]

    def _compute_empty(self) -> bool:
        if self.void:
            return True
        for lo, ls, hi, hs in self.reals.values():
            if lo < hi:  # the common case, one comparison
                continue
            if lo > hi or ls or hs:
                return True
        return any(not s for s in self.enums.values())

    def with_real(self, name: str, span: Span1) -> "Box":
        reals = dict(self.reals)
        reals[name] = span
        return Box(reals, self.enums, self.void)

    def intersect(self, other: "Box") -> "Box":
        reals = {}
        for n, (lo, ls, hi, hs) in self.reals.items():
            lo2, ls2, hi2, hs2 = other.reals[n]
            if lo2 > lo or (lo2 == lo and ls2):
                lo, ls = lo2, ls2
            if hi2 < hi or (hi2 == hi and hs2):
                hi, hs = hi2, hs2
            reals[n] = (lo, ls, hi, hs)
        enums = {n: s & other.enums[n] for n, s in self.enums.items()}
        return Box(reals, enums, self.void or other.void)

    def within(self, other: "Box") -> bool:
        """Every point of this (non-empty) box lies in `other`."""
        for n, (lo, ls, hi, hs) in self.reals.items():
            lo2, ls2, hi2, hs2 = other.reals[n]
            if lo < lo2 or (lo == lo2 and ls2 and not ls) or hi > hi2 or (hi == hi2 and hs2 and not hs):
                return False
        return all(s <= other.enums[n] for n, s in self.enums.items())

    def hull(self, other: "Box") -> "Box":
        if self.is_empty():
            return other
        if other.is_empty():
            return self
        reals = {}
        for n, (lo, ls, hi, hs) in self.reals.items():
            lo2, ls2, hi2, hs2 = other.reals[n]
            new_lo, new_ls = (lo, ls) if lo < lo2 else (lo2, ls2) if lo2 < lo else (lo, ls and ls2)
            new_hi, new_hs = (hi, hs) if hi > hi2 else (hi2, hs2) if hi2 > hi else (hi, hs and hs2)
            reals[n] = (new_lo, new_ls, new_hi, new_hs)
        enums = {n: s | other.enums[n] for n, s in self.enums.items()}
        return Box(reals, enums)


def space_box(ir: RulesetIR) -> Box:
    reals: dict[str, Span1] = {}
    enums: dict[str, frozenset[str]] = {}
    for v in ir.mode:
        if isinstance(v, RealVar):
            reals[v.name] = (v.lo, False, v.hi, False)
        else:
            enums[v.name] = frozenset(v.members)
    return Box(reals, enums)


def linear_range(lin: Expr, box: Box) -> tuple[Fraction, Fraction]:
    """The closed hull of the values `lin` takes on the box (interval arithmetic for a `Poly`)."""
    if not isinstance(lin, Linear):
        return value_range(lin, box.reals)
    if not lin.coeffs:
        return lin.const, lin.const
    scale, lo, hi, _ = _scaled_terms(lin.coeffs, lin.const, box)
    return Fraction(lo, scale), Fraction(hi, scale)


def _scaled_terms(coeffs: dict[str, Fraction], const: Fraction,
                  box: Box) -> tuple[int, int, int, list[tuple[str, int, int, int, int]]]:
    """`sum c_j x_j + const` over the box in integers over one common denominator `scale`: (scale,
    the sum's lowest and highest value, and per term (name, c's numerator and denominator, the
    term's lowest and highest value)), all but scale and the denominators scaled by it. Exact;
    a Fraction operation normalises by a gcd each time, and the boxes of a file's multi-variable
    guards were mostly that."""
    spans = []
    dens = [const.denominator]
    for n, c in coeffs.items():
        a, _, b, _ = box.reals[n]
        q = c.denominator
        spans.append((n, c.numerator, q, a, b))
        dens.append(q * a.denominator)
        dens.append(q * b.denominator)
    scale = math.lcm(*dens)
    lo = hi = const.numerator * (scale // const.denominator)
    terms = []
    for n, p, q, a, b in spans:
        ta = p * a.numerator * (scale // (q * a.denominator))
        tb = p * b.numerator * (scale // (q * b.denominator))
        t_lo, t_hi = (ta, tb) if p > 0 else (tb, ta)
        terms.append((n, p, q, t_lo, t_hi))
        lo += t_lo
        hi += t_hi
    return scale, lo, hi, terms


def _restrict_span(span: Span1, op: str, value: Fraction) -> Span1:
    """Intersect an interval with `x OP value` (`!=` leaves it as it is)."""
    lo, ls, hi, hs = span
    if op in ("<", "<=", "=="):
        strict = op == "<"
        if value < hi or (value == hi and strict):
            hi, hs = value, strict
    if op in (">", ">=", "=="):
        strict = op == ">"
        if value > lo or (value == lo and strict):
            lo, ls = value, strict
    return (lo, ls, hi, hs)


def _restrict(box: Box, name: str, op: str, value: Fraction) -> Box:
    """Intersect the box with `name OP value`."""
    return box.with_real(name, _restrict_span(box.reals[name], op, value))


def _span_empty(span: Span1) -> bool:
    lo, ls, hi, hs = span
    return lo > hi or (lo == hi and (ls or hs))


def _one_variable(args, positive: bool) -> list[tuple[str, str, Fraction]] | None:
    """The arguments of a disjunction as `(var, op, value)` when each is a comparison of one and the
    same variable with a constant (a control's choices, a member list of values), else None."""
    out = []
    for a in args:
        if not isinstance(a, Cmp) or not isinstance(a.expr, Linear):
            return None
        coeffs = [(n, c) for n, c in a.expr.coeffs.items() if c != 0]
        if len(coeffs) != 1 or (out and coeffs[0][0] != out[0][0]):
            return None
        (n, c), = coeffs
        op = a.op if positive else negate_op(a.op)
        out.append((n, op if c.numerator > 0 else FLIPPED[op], solve_one(c, a.expr.const)))
    return out


def solve_one(c: Fraction, const: Fraction) -> Fraction:
    """The root -const/c of `c x + const`, without a Fraction division for the common c = +-1."""
    if c.denominator == 1 and (c.numerator == 1 or c.numerator == -1):
        return -const if c.numerator == 1 else const
    return -const / c


def _conjunction_in_place(args, box: Box, positive: bool) -> Box | None:
    """The box of a conjunction of one-variable comparisons and enumeration tests (the usual guard),
    built in one pass over copies of the box's maps instead of one new box per argument; None when
    some argument is of another kind (then the general sweep applies)."""
    reals: dict[str, Span1] | None = None
    enums: dict[str, frozenset[str]] | None = None
    for a in args:
        if isinstance(a, Cmp):
            if not isinstance(a.expr, Linear):
                return None
            op = a.op if positive else negate_op(a.op)
            coeffs = [(n, c) for n, c in a.expr.coeffs.items() if c != 0]
            if len(coeffs) > 1:
                return None
            if not coeffs:
                if not COMPARE[op](a.expr.const, 0):
                    return _empty_like(box)
                continue
            if op == "!=":
                continue
            (n, c), = coeffs
            if reals is None:
                reals = dict(box.reals)
            reals[n] = _restrict_span(reals[n], op if c.numerator > 0 else FLIPPED[op], solve_one(c, a.expr.const))
        elif isinstance(a, EnumIn):
            if enums is None:
                enums = dict(box.enums)
            members = frozenset(a.members)
            enums[a.var] = enums[a.var] & members if positive else enums[a.var] - members
        elif isinstance(a, Const):
            if a.value != positive:
                return _empty_like(box)
        else:
            return None
    return Box(box.reals if reals is None else reals, box.enums if enums is None else enums, box.void)


def _cmp_box(lin: Expr, op: str, box: Box) -> Box:
    if not isinstance(lin, Linear):
        # (v2) a non-linear comparison does not narrow the box; it empties it where its range on
        # the box rules it out
        lo, hi = value_range(lin, box.reals)
        return _empty_like(box) if _interval_all(lo, hi, negate_op(op)) else box
    coeffs = {n: c for n, c in lin.coeffs.items() if c != 0}
    if not coeffs:
        holds = COMPARE[op](lin.const, 0)
        return box if holds else _empty_like(box)
    if op == "!=":
        return box
    if len(coeffs) == 1:
        (n, c), = coeffs.items()
        return _restrict(box, n, op if c.numerator > 0 else FLIPPED[op], solve_one(c, lin.const))
    return _propagate(coeffs, lin.const, op, box)


def _propagate(coeffs: dict[str, Fraction], const: Fraction, op: str, box: Box) -> Box:
    """One round of propagation through `sum c_j x_j + const OP 0` (two or more variables):
    c_j x_j OP -(rest), the rest ranging over the box. The rest's range is the whole sum's range
    minus x_j's own term, so a comparison of n variables costs O(n), not the O(n^2) of one range
    per variable; the arithmetic is on integers over a common denominator (`_scaled_terms`), and
    a bound becomes a Fraction only where it narrows the interval."""
    scale, lo, hi, terms = _scaled_terms(coeffs, const, box)
    reals = dict(box.reals)
    for n, p, q, t_lo, t_hi in terms:
        rlo, rhi = lo - t_lo, hi - t_hi
        # c x + rest OP 0 has a solution only if c x OP' some value of -rest; -rest / c is
        # -rest * q / (scale * p), as num / den with den > 0
        den = scale * abs(p)
        sign = -1 if p > 0 else 1
        if op in ("<", "<="):
            num = sign * rlo * q  # x <= num / den (p > 0) or x >= num / den (p < 0)
            reals[n] = _narrowed(reals[n], p > 0, num, den)
        elif op in (">", ">="):
            num = sign * rhi * q
            reals[n] = _narrowed(reals[n], p < 0, num, den)
        else:  # ==
            a, b = sorted((Fraction(sign * rlo * q, den), Fraction(sign * rhi * q, den)))
            reals[n] = _restrict_span(_restrict_span(reals[n], ">=", a), "<=", b)
    return Box(reals, box.enums, box.void)


def _narrowed(span: Span1, upper: bool, num: int, den: int) -> Span1:
    """`span` intersected with `x <= num / den` (`upper`) or `x >= num / den` (den > 0): the
    closed bound replaces an end only where it is strictly tighter (`_restrict_span`)."""
    lo, ls, hi, hs = span
    if upper:
        if num * hi.denominator < hi.numerator * den:
            return (lo, ls, Fraction(num, den), False)
    elif num * lo.denominator > lo.numerator * den:
        return (Fraction(num, den), False, hi, hs)
    return span


def _empty_like(box: Box) -> Box:
    return Box(box.reals, box.enums, void=True)


def pred_box(p: Pred, box: Box, positive: bool = True) -> Box:
    """A box containing every mode of `box` where `p` holds (where it fails, if not `positive`)."""
    if isinstance(p, Const):
        return box if p.value == positive else _empty_like(box)
    if isinstance(p, Cmp):
        return _cmp_box(p.expr, p.op if positive else negate_op(p.op), box)
    if isinstance(p, EnumIn):
        members = frozenset(p.members)
        cur = box.enums[p.var]
        return Box(box.reals, {**box.enums, p.var: cur & members if positive else cur - members}, box.void)
    if isinstance(p, Not):
        return pred_box(p.arg, box, not positive)
    if isinstance(p, (And, Or)):
        conj = isinstance(p, And) == positive
        if conj:
            simple = _conjunction_in_place(p.args, box, positive)
            if simple is not None:
                return simple
            out = box
            # A second sweep lets later bounds tighten the propagation through a multi-variable
            # comparison met earlier; with single-variable atoms only, one sweep is the fixpoint.
            sweeps = 2 if any(isinstance(a, Cmp) and (not isinstance(a.expr, Linear) or len(a.expr.coeffs) > 1)
                              for a in p.args) else 1
            for _ in range(sweeps):
                for a in p.args:
                    out = pred_box(a, out, positive)
                if out.is_empty():
                    return out
            return out
        values = _one_variable(p.args, positive) if len(p.args) > 1 else None
        if values:  # a 1-D hull of intervals, without a box per argument
            name = values[0][0]
            spans = [_restrict_span(box.reals[name], op, v) for _, op, v in values]
            spans = [sp for sp in spans if not _span_empty(sp)]
            if not spans:
                return _empty_like(box)
            lo, ls = min((sp[0], sp[1]) for sp in spans)  # the lowest end, closed before open
            hi, closed = max((sp[2], not sp[3]) for sp in spans)  # the highest end, closed before open
            return box.with_real(name, (lo, ls, hi, not closed))
        hull: Optional[Box] = None
        for a in p.args:
            b = pred_box(a, box, positive)
            if b.is_empty():
                continue
            hull = b if hull is None else hull.hull(b)
        return hull if hull is not None else _empty_like(box)
    return box  # control atoms do not restrict the mode


def is_exact(p: Pred, positive: bool = True) -> bool:
    """`pred_box(p, box)` is exactly the points of `box` where `p` holds: `p` is a conjunction of
    one-variable comparisons (not `!=`) and enumeration tests."""
    if isinstance(p, Const):
        return True
    if isinstance(p, Cmp):
        op = p.op if positive else negate_op(p.op)
        return op != "!=" and isinstance(p.expr, Linear) and sum(1 for c in p.expr.coeffs.values() if c != 0) <= 1
    if isinstance(p, EnumIn):
        return True
    if isinstance(p, Not):
        return is_exact(p.arg, not positive)
    if isinstance(p, (And, Or)):
        return (isinstance(p, And) == positive) and all(is_exact(a, positive) for a in p.args)
    return False


def truth(p: Pred, box: Box, positive: bool = True) -> Optional[bool]:
    """True if `p` holds on every mode of the box, False if on none, None if it depends."""
    if isinstance(p, Const):
        return p.value == positive
    if isinstance(p, Cmp):
        op = p.op if positive else negate_op(p.op)
        lo, hi = linear_range(p.expr, box)
        if _interval_all(lo, hi, op):
            return True
        if _interval_all(lo, hi, negate_op(op)):
            return False
        return None
    if isinstance(p, EnumIn):
        inside = box.enums[p.var] & frozenset(p.members)
        if inside == box.enums[p.var]:
            return positive
        if not inside:
            return not positive
        return None
    if isinstance(p, Not):
        return truth(p.arg, box, not positive)
    if isinstance(p, (And, Or)):
        conj = isinstance(p, And) == positive
        unknown = False
        for a in p.args:
            t = truth(a, box, positive)
            if t is None:
                unknown = True
            elif t != conj:
                return t
        return None if unknown else conj
    return None


def _interval_all(lo: Fraction, hi: Fraction, op: str) -> bool:
    """Every value v in [lo, hi] has `v OP 0` (on the closed hull, so conservative)."""
    return {
        "<": hi < 0,
        "<=": hi <= 0,
        ">": lo > 0,
        ">=": lo >= 0,
        "==": lo == 0 and hi == 0,
        "!=": lo > 0 or hi < 0,
    }[op]
