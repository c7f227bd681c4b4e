"""Allowed-set plans: per rule, each control's static part and the atoms or bounds that move with
the mode; `Lowered`, the compiled form the code generators translate.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Mapping, Sequence

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl import nonlinear as NL
from numerla_dsl.compiled.guards import _and, _Compiler, _PolyAtom, _Row, _Tree


# ----------------------------------------------------------------------------------------------
# Allowed sets
# ----------------------------------------------------------------------------------------------


@dataclass
class _DiscretePlan:
    """A discrete control in one allowed set: a static mask and, per choice, atoms that must hold."""

    static: np.ndarray  # bool (n_choices,)
    dynamic: list[tuple[int, list[_Tree]]]  # (choice index, atoms that must all hold)


@dataclass
class _Side:
    """One moving lower or upper bound of an interval control: value = coeffs.x + const, or (v2)
    the value of the non-linear `poly` (then coeffs is empty and const 0)."""

    coeffs: dict[int, Fraction]
    const: Fraction
    strict: bool
    poly: I.Poly | None = None

    def exact(self, xs: Sequence[float], names: Sequence[str | None]) -> Fraction:
        if self.poly is not None:
            return NL.exact(self.poly, {n: Fraction(x) for n, x in zip(names, xs) if n is not None})
        return self.const + sum(c * Fraction(xs[p]) for p, c in self.coeffs.items())

    def term(self, names: Sequence[str | None]) -> "NL.Term":
        if self.poly is not None:
            return NL.term_of(self.poly)
        out = NL.Term.number(self.const)
        for p, c in self.coeffs.items():
            out = out.plus(NL.Term.var(names[p]).scaled(c))  # type: ignore[arg-type]
        return out


@dataclass
class _IntervalPlan:
    lo: Fraction
    lo_open: bool
    hi: Fraction
    hi_open: bool
    lowers: list[_Side]  # moving lower bounds
    uppers: list[_Side]
    nonempty: list[_Tree]  # atoms that must all hold for the set to be non-empty
    static_empty: bool


@dataclass
class _AllowPlan:
    label: str  # "rule 'walk'" / "otherwise"
    discrete: dict[str, _DiscretePlan]
    intervals: dict[str, _IntervalPlan]

    @property
    def is_static(self) -> bool:
        return not any(d.dynamic for d in self.discrete.values()) and not any(
            i.lowers or i.uppers for i in self.intervals.values()
        )


def _plan_allow(comp: _Compiler, allow: I.AllowSet, label: str) -> _AllowPlan:
    ir = comp.ir
    by_control: dict[str, list[Any]] = {c.name: [] for c in ir.controls}
    for con in allow.constraints:
        if con.control not in by_control:
            raise ValueError(f"{label}: unknown control {con.control!r}")
        by_control[con.control].append(con)
    discrete: dict[str, _DiscretePlan] = {}
    intervals: dict[str, _IntervalPlan] = {}
    for ctl in ir.controls:
        cons = by_control[ctl.name]
        if isinstance(ctl, I.Interval):
            intervals[ctl.name] = _plan_interval(comp, ctl, cons, label)
            continue
        choices = list(ctl.choices)
        static = np.ones(len(choices), dtype=bool)
        per_choice: dict[int, list[_Tree]] = {}
        for con in cons:
            if isinstance(con, I.Member):
                vals = [_as_choice(ctl, v, label) for v in con.values]
                static &= np.array([c in vals for c in choices], dtype=bool)
                continue
            if isinstance(ctl, I.SymbolicChoice):
                raise ValueError(f"{label}: {ctl.name!r} is symbolic; it cannot be compared with a number")
            for k, v in enumerate(choices):
                # v OP bound(x)  <=>  (v - bound(x)) OP 0
                atom = comp.expr_cmp(con.bound, con.op, label, minus_from=Fraction(v))
                per_choice.setdefault(k, []).append(atom)
        dynamic: list[tuple[int, list[_Tree]]] = []
        for k, atoms in per_choice.items():
            tree = _and(atoms)
            if tree == ("const", False):
                static[k] = False
            elif tree != ("const", True) and static[k]:
                dynamic.append((k, [tree]))
        discrete[ctl.name] = _DiscretePlan(static, dynamic)
    return _AllowPlan(label, discrete, intervals)


def allow_key(allow: I.AllowSet) -> tuple | None:
    """A key equal for allowed sets whose constraints are the same, one by one (text and spans
    aside): they have the same plan but for its label. None for a set with a non-linear bound
    (rare; planned on its own). Rules share few distinct sets (random 1000 rules: 174)."""
    out: list[tuple] = []
    for con in allow.constraints:
        if type(con) is I.Member:
            out.append((con.control, tuple(v if isinstance(v, str) else _q(v) for v in con.values)))
        else:
            b = con.bound
            if type(b) is not I.Linear:
                return None
            out.append((con.control, con.op, tuple((n, *_q(c)) for n, c in b.coeffs.items()), _q(b.const)))
    return tuple(out)


def _q(v: Any) -> tuple[int, int]:
    """A rational as integers (hashing a Fraction costs a modular inverse)."""
    f = v if type(v) is Fraction else Fraction(v)
    return f.numerator, f.denominator


def _as_choice(ctl: I.NumericChoice | I.SymbolicChoice, v: Fraction | str, label: str) -> Fraction | str:
    if isinstance(ctl, I.NumericChoice):
        if isinstance(v, str):
            raise ValueError(f"{label}: {ctl.name!r} is numeric; got {v!r}")
        return Fraction(v)
    if not isinstance(v, str):
        raise ValueError(f"{label}: {ctl.name!r} is symbolic; got {v}")
    return v


def _plan_interval(comp: _Compiler, ctl: I.Interval, cons: list[Any], label: str) -> _IntervalPlan:
    lo, hi = Fraction(ctl.lo), Fraction(ctl.hi)
    lo_open = hi_open = False
    lowers: list[_Side] = []
    uppers: list[_Side] = []
    for con in cons:
        if isinstance(con, I.Member):
            if len(con.values) != 1 or isinstance(con.values[0], str):
                raise ValueError(f"{label}: {ctl.name!r} is an interval; only `== NUMBER` can restrict it to a point")
            op, coeffs, const, poly = "==", {}, Fraction(con.values[0]), None
        elif isinstance(con.bound, I.Poly):
            comp.check_poly(con.bound, label)
            op, coeffs, const, poly = con.op, {}, Fraction(0), con.bound
        else:
            op, poly = con.op, None
            coeffs, const = comp.linear(con.bound, label)
        sides = []
        if op in ("<", "<=", "=="):
            sides.append(("hi", op == "<"))
        if op in (">", ">=", "=="):
            sides.append(("lo", op == ">"))
        for side, strict in sides:
            if coeffs or poly is not None:
                (uppers if side == "hi" else lowers).append(_Side(coeffs, const, strict, poly))
            elif side == "hi":
                if const < hi or (const == hi and strict):
                    hi_open = strict if const < hi else True
                    hi = const
            else:
                if const > lo or (const == lo and strict):
                    lo_open = strict if const > lo else True
                    lo = const
    static_empty = lo > hi or (lo == hi and (lo_open or hi_open))
    # Non-empty iff every lower bound is below every upper bound (strictly if either end is open).
    nonempty: list[_Tree] = []
    for L in lowers + [None]:
        for U in uppers + [None]:
            if L is None and U is None:
                continue
            if (L is not None and L.poly is not None) or (U is not None and U.poly is not None):
                names = comp.real_names
                lt = L.term(names) if L else NL.Term.number(lo)
                ut = U.term(names) if U else NL.Term.number(hi)
                nonempty.append(comp.poly_row(ut.plus(lt, -1), (L.strict if L else lo_open) or (U.strict if U else hi_open)))
                continue
            lc, lk, ls = (L.coeffs, L.const, L.strict) if L else ({}, lo, lo_open)
            uc, uk, us = (U.coeffs, U.const, U.strict) if U else ({}, hi, hi_open)
            diff = dict(uc)
            for p, c in lc.items():
                diff[p] = diff.get(p, Fraction(0)) - c
            diff = {p: c for p, c in diff.items() if c != 0}
            nonempty.append(comp.row(diff, uk - lk, ls or us))
    tree = _and(nonempty)
    if tree == ("const", False):
        static_empty = True
    return _IntervalPlan(lo, lo_open, hi, hi_open, lowers, uppers, [tree] if tree[0] != "const" else [], static_empty)


@dataclass(frozen=True)
class Lowered:
    """`Ruleset.lowered()`: the rule file as the compiled evaluators see it (for code generators).

    `rows[i]` is the atom `sum(c * x[p] for p, c in coeffs) + const > 0` (`>= 0` unless strict);
    a guard is an NNF tree of `("row", i)`, `("enum", column, member indices)`, `("const", bool)`,
    `("and", [...])`, `("or", [...])`; a plan is a rule's (or otherwise's) allowed set; `eps(row)`
    bounds the float error of a row's value at in-space modes."""

    rows: tuple[_Row, ...]
    guards: tuple[_Tree, ...]
    plans: tuple[_AllowPlan, ...]
    otherwise: _AllowPlan | None
    fallback_masks: dict[str, np.ndarray]
    fallback_intervals: dict[str, tuple[float, float]]
    eps: Any  # Callable[[_Row], float]
    polys: tuple[_PolyAtom, ...] = ()  # (v2) guard trees may hold ("poly", i): the atom polys[i]


def _side_values(s: _Side, X: np.ndarray, pos: Mapping[str, int] | None = None) -> np.ndarray:
    # the same operation order as the generated single-mode code (`_side_code`): bit-identical
    if s.poly is not None:
        assert pos is not None
        return NL.np_value(s.poly, lambda n: X[:, pos[n]], X.shape[0])
    v = np.full(X.shape[0], float(s.const))
    for p, c in s.coeffs.items():
        v = float(c) * X[:, p] + v
    return v
