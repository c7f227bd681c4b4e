"""Witness sampling: which rule decides at many sample points, in one vectorised float pass.

A cheap *sat* prefilter: a point where rule i certainly decides proves that rule i is neither vacuous
nor shadowed, and a point where certainly no rule holds proves a coverage gap, all without the
solver. It never proves unsat (that stays the solver's job).

"Certainly": every atom `c.x + k OP 0` is computed in float64 as one matrix product, with the a-priori
error bound `|error| <= 1e-12 * (sum |c_k x_k| + |k|)` (float64 rounding of the coefficients and of a
sum of at most a few dozen products is below 1e-15 of that sum); an atom whose value is within the
bound of 0 is *uncertain*, and so is every guard whose truth depends on it. The sample points are
float64 values, hence exact rationals, so a certain verdict is the exact verdict at that point.

Points: a few per rule, drawn inside the rule's box (its center first), plus uniform points over the
assumed space box; seeded, so the analysis is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Sequence

import numpy as np

from numerla_dsl.analysis import bounds
from numerla_dsl.ir import And, Cmp, Const, EnumIn, EnumVar, Not, Or, Pred, RealVar, RulesetIR

_REL = 1e-12


@dataclass
class Sample:
    reals: list[str]
    enums: list[str]
    X: np.ndarray  # (M, n_reals) float64
    E: np.ndarray  # (M, n_enums) int member index
    decider: np.ndarray  # (M,) rule index certainly deciding, -2 certainly no rule holds, -1 unsure

    def point(self, m: int, members: dict[str, list[str]]) -> dict[str, Fraction | str]:
        out: dict[str, Fraction | str] = {n: Fraction(float(self.X[m, k])) for k, n in enumerate(self.reals)}
        for k, n in enumerate(self.enums):
            out[n] = members[n][int(self.E[m, k])]
        return out


class _Evaluator:
    """Three-valued evaluation of predicates over the sample: (value, certain) boolean arrays."""

    def __init__(self, reals: list[str], enums: list[str], X: np.ndarray, E: np.ndarray, members):
        self.col = {n: k for k, n in enumerate(reals)}
        self.ecol = {n: k for k, n in enumerate(enums)}
        self.members = members
        self.X, self.E = X, E
        self.absX = np.abs(X)
        self.M = X.shape[0]

    def cmp(self, p: Cmp, positive: bool):
        lin = p.expr
        coeffs = {n: c for n, c in lin.coeffs.items() if c != 0}
        if len(coeffs) == 1:
            # c x + k OP 0 is sign(x - t) OP' 0 with t = -k/c: exact for every float x, since the sign of
            # a float difference is exact and a tie with float(t) is resolved by comparing it with t.
            (n, c), = coeffs.items()
            t = -lin.const / c
            ft = float(t)
            sgn = np.sign(self.X[:, self.col[n]] - ft)
            tie = Fraction(ft) - t
            sgn = np.where(sgn == 0, (tie > 0) - (tie < 0), sgn)
            if c < 0:
                sgn = -sgn
            val = _apply(sgn, p.op)
            return (val if positive else ~val), np.ones(self.M, bool)
        r = np.full(self.M, float(lin.const))
        s = np.full(self.M, abs(float(lin.const)))
        for n, c in coeffs.items():
            k = self.col[n]
            f = float(c)
            r = r + f * self.X[:, k]
            s = s + abs(f) * self.absX[:, k]
        cert = np.abs(r) > _REL * s + 1e-300
        val = _apply(np.sign(r), p.op) & cert if p.op != "!=" else cert
        if p.op in ("<=", ">=", "<", ">"):
            val = _apply(np.sign(r), p.op)
        if not positive:
            val = ~val
        return val, cert

    def eval(self, p: Pred, positive: bool = True):
        if isinstance(p, Const):
            return np.full(self.M, p.value == positive), np.ones(self.M, bool)
        if isinstance(p, Cmp):
            return self.cmp(p, positive)
        if isinstance(p, EnumIn):
            names = self.members[p.var]
            idx = [names.index(m) for m in p.members if m in names]
            val = np.isin(self.E[:, self.ecol[p.var]], idx)
            return (val if positive else ~val), np.ones(self.M, bool)
        if isinstance(p, Not):
            return self.eval(p.arg, not positive)
        if isinstance(p, (And, Or)):
            conj = isinstance(p, And) == positive
            val = np.full(self.M, conj)
            unsure = np.zeros(self.M, bool)
            decided = np.zeros(self.M, bool)  # a certain dominating argument was met
            for a in p.args:
                v, c = self.eval(a, positive)
                dom = c & (v != conj)  # certainly false in a conjunction / true in a disjunction
                decided |= dom
                unsure |= ~c
                val = (val & v) if conj else (val | v)
            cert = decided | ~unsure
            val = np.where(decided, not conj, val)
            return val, cert
        return np.zeros(self.M, bool), np.zeros(self.M, bool)  # control atoms: never certain


def _float_up(q: Fraction) -> float:
    f = float(q)
    return f if Fraction(f) >= q else float(np.nextafter(f, np.inf))


def _float_down(q: Fraction) -> float:
    f = float(q)
    return f if Fraction(f) <= q else float(np.nextafter(f, -np.inf))


def _apply(sgn: np.ndarray, op: str) -> np.ndarray:
    if op == "<":
        return sgn < 0
    if op == "<=":
        return sgn <= 0
    if op == ">":
        return sgn > 0
    if op == ">=":
        return sgn >= 0
    if op == "==":
        return sgn == 0
    return sgn != 0


def sample(ir: RulesetIR, boxes: Sequence[bounds.Box], space: bounds.Box, per_rule: int = 16,
           uniform: int = 512, seed: int = 0) -> Sample:
    rng = np.random.default_rng(seed)
    reals = [v.name for v in ir.mode if isinstance(v, RealVar)]
    enums = [v.name for v in ir.mode if isinstance(v, EnumVar)]
    members = {v.name: list(v.members) for v in ir.mode if isinstance(v, EnumVar)}
    xs: list[np.ndarray] = []
    es: list[np.ndarray] = []

    def draw(box: bounds.Box, count: int, with_center: bool) -> None:
        # The floats inside each exact range [lo, hi] (float(lo) may lie just below lo).
        lo = np.array([_float_up(box.reals[n][0]) for n in reals])
        hi = np.array([_float_down(box.reals[n][2]) for n in reals])
        if np.any(lo > hi):
            return  # an interval with no float inside: nothing to sample
        X = lo + (hi - lo) * rng.random((count, len(reals)))
        if with_center:
            X[0] = (lo + hi) / 2
        xs.append(np.clip(X, lo, hi))
        E = np.zeros((count, len(enums)), dtype=np.int64)
        for k, n in enumerate(enums):
            allowed = [members[n].index(m) for m in members[n] if m in box.enums[n]]
            E[:, k] = rng.choice(allowed, size=count)
            if with_center:
                E[0, k] = allowed[0]
        es.append(E)

    for b in boxes:
        if not b.is_empty():
            draw(b, per_rule, True)
    if not space.is_empty():
        draw(space, uniform, True)
    if not xs:
        empty = np.zeros((0, len(reals)))
        return Sample(reals, enums, empty, np.zeros((0, len(enums)), np.int64), np.zeros(0, np.int64))
    X = np.concatenate(xs)
    E = np.concatenate(es)
    ev = _Evaluator(reals, enums, X, E, members)
    M = X.shape[0]
    ok = np.ones(M, bool)  # the assumptions certainly hold
    for a in ir.assumes:
        v, c = ev.eval(a.pred)
        ok &= v & c
    decider = np.full(M, -2, dtype=np.int64)
    decider[~ok] = -1
    # The points still looking for their first rule, every earlier rule certainly false there: each
    # rule is evaluated only on those (a rule's own points close at the latest at that rule).
    idx = np.flatnonzero(ok)
    for i, rule in enumerate(ir.rules):
        if idx.size == 0:
            break
        sub = _Evaluator(reals, enums, X[idx], E[idx], members)
        v, c = sub.eval(rule.when)
        decider[idx[v & c]] = i
        decider[idx[~c]] = -1
        idx = idx[~v & c]
    return Sample(reals, enums, X, E, decider)
