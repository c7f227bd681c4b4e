"""Witness sampling: which rule decides at many sample points, in one vectorised float pass.

A cheap *sat* prefilter: a point where rule i certainly decides proves that rule i is neither vacuous
nor shadowed, and a point where certainly no rule holds proves a coverage gap, all without the
solver. It never proves unsat (that stays the solver's job).

"Certainly": a one-variable atom `x OP t` is compared with a float threshold that decides it exactly
for every float x (`float_threshold`); a multi-variable atom `c.x + k OP 0` is computed in float64,
with the a-priori error bound `|error| <= 1e-12 * (sum |c_k x_k| + |k|)` (float64 rounding of the
coefficients and of a sum of at most a few dozen products is below 1e-15 of that sum); an atom whose
value is within the bound of 0 is *uncertain*, and so is every guard whose truth depends on it. The
points are float64 values, hence exact rationals, so a certain verdict is the exact verdict there.

Points: a few per rule, drawn inside the rule's box (its center first), plus uniform points over the
assumed space box; seeded, so the analysis is deterministic. `search` looks for a witness among
random points of any box (mode and lifted controls). `BoxTable` holds the rules whose guard is
exactly their box as thresholds, so many of them are tested against many points in a few array
operations.
"""

from __future__ import annotations

import math
import time
from operator import mul
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable, Sequence

import numpy as np

from numerla_dsl.analysis import bounds
from numerla_dsl.interpreter import compare
from numerla_dsl.ir import COMPARE, FLIPPED, And, Cmp, Const, EnumIn, EnumVar, Linear, Not, Or, Pred, RealVar, RulesetIR
from numerla_dsl.nonlinear import float_error, np_value

_REL = 1e-12


@dataclass
class Sample:
    reals: list[str]
    enums: list[str]
    X: np.ndarray  # (M, n_reals) float64
    E: np.ndarray  # (M, n_enums) int member index
    decider: np.ndarray  # (M,) rule index certainly deciding, -2 certainly no rule holds, -1 unsure
    _order: np.ndarray | None = field(default=None, repr=False)  # the rows sorted by decider (stable)
    _keys: np.ndarray | None = field(default=None, repr=False)  # decider[_order]

    def rows_of(self, i: int) -> np.ndarray:
        """The rows (ascending) where `decider == i`, from an index built once: a comparison over
        every point per rule made the pass quadratic (160,000 points at 10,000 rules)."""
        if self._order is None:
            self._order = np.argsort(self.decider, kind="stable")
            self._keys = self.decider[self._order]
        lo, hi = np.searchsorted(self._keys, [i, i + 1])
        return self._order[lo:hi]

    def rows_of_any(self, rules: np.ndarray) -> np.ndarray:
        """`rows_of(i)` for each i of `rules`, concatenated in that order, in a few array
        operations (SSC110 asks it of the hundreds of earlier rules that meet a rule)."""
        if self._order is None:
            self.rows_of(-1)  # (builds the index)
        lo = np.searchsorted(self._keys, rules, side="left")
        hi = np.searchsorted(self._keys, rules, side="right")
        lens = hi - lo
        total = int(lens.sum())
        if not total:
            return self._order[:0]
        offsets = np.repeat(lo - (np.cumsum(lens) - lens), lens)  # group start minus its output start
        return self._order[np.arange(total) + offsets]

    def decides_somewhere(self, i: int) -> bool:
        """Rule i certainly decides at some sample point."""
        return self.rows_of(i).size > 0

    def certainly_holds(self, pred: Pred, rows: np.ndarray, members: dict[str, list[str]],
                        atoms: dict | None = None) -> np.ndarray:
        """(len(rows),) bool: `pred` certainly holds at those sample points (exact there)."""
        v, c = _Evaluator(self.reals, self.enums, self.X[rows], self.E[rows], members, atoms).eval(pred)
        return v if c is None else v & c

    def point(self, m: int, members: dict[str, list[str]]) -> dict[str, Fraction | str]:
        out: dict[str, Fraction | str] = {n: Fraction(float(self.X[m, k])) for k, n in enumerate(self.reals)}
        for k, n in enumerate(self.enums):
            out[n] = members[n][int(self.E[m, k])]
        return out


class _Evaluator:
    """Three-valued evaluation of predicates over the sample: (value, certain) boolean arrays.

    Each comparison is planned once (`_plan`; `atoms` maps id(node) -> (node, plan) and keeps the
    node alive, so an id is never reused while it is cached): the Fraction work happens there, the
    evaluation itself is float comparisons and products only.
    """

    def __init__(self, reals: list[str], enums: list[str], X: np.ndarray, E: np.ndarray, members,
                 atoms: dict | None = None):
        self.col = {n: k for k, n in enumerate(reals)}
        self.ecol = {n: k for k, n in enumerate(enums)}
        self.members = members
        self.X, self.E = X, E
        self._absX: np.ndarray | None = None  # for the error bounds of multi-variable atoms only
        self.M = X.shape[0]
        self.atoms = {} if atoms is None else atoms
        self._true = np.ones(self.M, bool)

    def cmp(self, p: Cmp, positive: bool):
        hit = self.atoms.get(id(p))
        if hit is None or hit[0] is not p:
            hit = self.atoms[id(p)] = (p, _plan(p))
        plan = hit[1]
        kind = plan[0]
        if kind == "const":
            return np.full(self.M, plan[1] == positive), self._true
        if kind == "one":  # x op' f, exact for every float x (see `float_threshold`)
            _, name, op, f = plan
            val = _against(self.X[:, self.col[name]], op, f) if f is not None else np.full(self.M, op == "!=")
            return (val if positive else ~val), self._true
        if kind == "unsure":
            return np.zeros(self.M, bool), np.zeros(self.M, bool)
        if kind == "poly":  # (v2) float value against the a-priori error bound on these points
            _, expr, op = plan
            if self._absX is None:
                self._absX = np.abs(self.X)
            mag = {n: float(self._absX[:, k].max(initial=0.0)) for n, k in self.col.items()}
            got = float_error(expr, mag)
            if got is None:
                return np.zeros(self.M, bool), np.zeros(self.M, bool)
            r = np_value(expr, lambda n: self.X[:, self.col[n]], self.M)
            cert = np.abs(r) > got[1]
            val = _apply(np.sign(r), op) if op != "!=" else cert
            return (val if positive else ~val), cert
        _, const, terms, op, w, abs_w = plan
        if self._absX is None:
            self._absX = np.abs(self.X)
        cols = [self.col[name] for name, _ in terms]
        # one product per point (the error bound holds for any order of the sum's terms); a
        # comparison over every column in order needs no gathered copy
        whole = len(cols) == self.X.shape[1] and cols == list(range(len(cols)))
        X, absX = (self.X, self._absX) if whole else (self.X[:, cols], self._absX[:, cols])
        r = X @ w + const
        s = absX @ abs_w + abs(const)
        cert = np.abs(r) > _REL * s + 1e-300
        val = COMPARE[op](r, 0) if op != "!=" else cert  # (the sign of r against 0, as `_apply`)
        if not positive:
            val = ~val
        return val, cert

    def eval(self, p: Pred, positive: bool = True):
        """(value, certain) over the points; `certain` None means certain everywhere (the common
        case of one-variable and enumeration tests), which spares the bookkeeping arrays."""
        if isinstance(p, Cmp):
            val, cert = self.cmp(p, positive)
            return val, (None if cert is self._true else cert)
        if isinstance(p, (And, Or)):
            conj = isinstance(p, And) == positive
            val = acc = unsure = None
            # val: the plain and/or of the values; acc: the same with unsure arguments neutral (so
            # ~acc, resp. acc, is where a certain dominating argument decides); unsure: some
            # argument is not certain.
            for a in p.args:
                v, c = self.eval(a, positive)
                val = v if val is None else (val & v) if conj else (val | v)
                if c is None:
                    acc = v if acc is None else (acc & v) if conj else (acc | v)
                    if unsure is None and not (val.any() if conj else not val.all()):
                        return val, None  # the arguments so far decide every point, certainly
                else:
                    w = (v | ~c) if conj else (v & c)
                    acc = w if acc is None else (acc & w) if conj else (acc | w)
                    unsure = ~c if unsure is None else unsure | ~c
            if val is None:
                return np.full(self.M, conj), None
            if unsure is None:
                return val, None
            decided = ~acc if conj else acc
            return np.where(decided, not conj, val), decided | ~unsure
        if isinstance(p, EnumIn):
            hit = self.atoms.get(id(p))
            if hit is None or hit[0] is not p:  # a membership table over the member indices
                names = self.members[p.var]
                table = np.zeros(len(names), bool)
                table[[names.index(m) for m in p.members if m in names]] = True
                hit = self.atoms[id(p)] = (p, table)
            val = hit[1][self.E[:, self.ecol[p.var]]]
            return (val if positive else ~val), None
        if isinstance(p, Not):
            return self.eval(p.arg, not positive)
        if isinstance(p, Const):
            return np.full(self.M, p.value == positive), None
        return np.zeros(self.M, bool), np.zeros(self.M, bool)  # control atoms: never certain


def _plan(p: Cmp) -> tuple:
    """A comparison ready for float evaluation: ("const", truth) | ("one", var, op, f) meaning
    `x op f` (f None: an equality no float meets) | ("multi", const, [(var, coeff)], op, the
    coefficients as an array, their absolute values)."""
    from numerla_dsl.compiled import float_threshold

    lin = p.expr
    if not isinstance(lin, Linear):
        return ("poly", lin, p.op)
    coeffs = {n: c for n, c in lin.coeffs.items() if c != 0}
    if not coeffs:
        return ("const", compare(lin.const, p.op))
    if len(coeffs) == 1:
        # c x + k OP 0 is x OP' t with t = -k/c (OP flipped for c < 0).
        (n, c), = coeffs.items()
        t = bounds.solve_one(c, lin.const)
        op = p.op if c.numerator > 0 else FLIPPED[p.op]
        if op in ("==", "!="):
            try:
                f = float(t)
            except OverflowError:
                return ("one", n, op, None)
            return ("one", n, op, f if Fraction(f) == t else None)
        th = float_threshold(t, op)
        if isinstance(th, bool):
            return ("const", th)
        return ("one", n, th[0], th[1])
    try:
        terms = [(n, float(c)) for n, c in coeffs.items()]
        w = np.array([f for _, f in terms])
        return ("multi", float(lin.const), terms, p.op, w, np.abs(w))
    except OverflowError:  # a number beyond float64: never certain here, the solver decides
        return ("unsure",)


def _float_up(q: Fraction) -> float:
    """The smallest float >= q (compared on integers: a Fraction built from the float costs more)."""
    f = float(q)
    n, d = f.as_integer_ratio()
    return f if n * q.denominator >= q.numerator * d else math.nextafter(f, math.inf)


def _float_down(q: Fraction) -> float:
    """The largest float <= q."""
    f = float(q)
    n, d = f.as_integer_ratio()
    return f if n * q.denominator <= q.numerator * d else math.nextafter(f, -math.inf)


def _inside(box: bounds.Box) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and the largest float inside each real interval of the box (in `box.reals`
    order), computed once per box (a search probes the same box several times)."""
    got = box.derived.get("inside")
    if got is None:
        got = box.derived["inside"] = (np.array([_float_up(lo) for lo, _, _, _ in box.reals.values()]),
                                       np.array([_float_down(hi) for _, _, hi, _ in box.reals.values()]))
    return got


def _clip(X: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """`np.clip(X, lo, hi)` for lo <= hi and no NaN, in two ufunc calls (np.clip's dispatch costs
    several times more on the small arrays of a search)."""
    return np.minimum(np.maximum(X, lo), hi)


def _against(x: np.ndarray, op: str, f: float) -> np.ndarray:
    return COMPARE[op](x, f)  # elementwise on arrays


def _apply(sgn: np.ndarray, op: str) -> np.ndarray:
    return COMPARE[op](sgn, 0)


@dataclass
class BoxTable:
    """The rules whose guard is exactly their box, as float thresholds: rule j holds at a float
    point x iff `x >= lo` (`lo_ge`, else `x > lo`) and `x <= hi` (`hi_le`, else `<`) in every real
    column, and every enumeration's member bit is set in `bits` (exact, see `float_threshold`)."""

    lo: np.ndarray  # (n_rules, n_reals)
    lo_ge: np.ndarray
    hi: np.ndarray
    hi_le: np.ndarray
    bits: np.ndarray  # (n_rules, n_enums) member bit masks
    listed: list[bool]  # rule j is in the table
    _tests: dict[int, tuple] = field(default_factory=dict, init=False, repr=False)  # `holds_at`, per rule

    def __post_init__(self) -> None:
        # For floats, `x > lo` is `x >= nextafter(lo, inf)`: one closed comparison per side.
        self._lo_in = np.where(self.lo_ge, self.lo, np.nextafter(self.lo, np.inf))
        self._hi_in = np.where(self.hi_le, self.hi, np.nextafter(self.hi, -np.inf))

    def holds(self, rules, X: np.ndarray, E: np.ndarray) -> np.ndarray:
        """(len(rules), K): rule j holds at point k (X, E columns in mode declaration order)."""
        js = np.asarray(rules)
        hit = np.ones((len(js), X.shape[0]), bool)
        lo, hi = self._lo_in[js], self._hi_in[js]
        for k in range(X.shape[1]):
            hit &= X[None, :, k] >= lo[:, k, None]
            hit &= X[None, :, k] <= hi[:, k, None]
        for k in range(E.shape[1]):
            hit &= ((self.bits[js, k][:, None] >> E[None, :, k]) & 1).astype(bool)
        return hit

    def inner(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """The smallest and largest floats inside rule j's box, per real column."""
        return self._lo_in[j], self._hi_in[j]

    def holds_at(self, j: int, X: np.ndarray, E: np.ndarray, idx: np.ndarray, space: tuple) -> np.ndarray:
        """(len(idx),): rule j holds at the points `idx` of X, E, which lie in `space` (the inner
        float bounds and member counts of the sampled box): only the columns rule j's box narrows
        are compared."""
        tests = self._tests.get(j)
        if tests is None:
            lo_s, hi_s, sizes = space
            reals = [(k, self._lo_in[j, k], self._hi_in[j, k]) for k in range(self.lo.shape[1])
                     if self._lo_in[j, k] > lo_s[k] or self._hi_in[j, k] < hi_s[k]]
            enums = []
            for k, size in enumerate(sizes):
                member = (int(self.bits[j, k]) >> np.arange(size)) & 1
                if not member.all():
                    enums.append((k, member.astype(bool)))
            tests = self._tests[j] = (reals, enums)
        hit = np.ones(len(idx), bool)
        for k, lo, hi in tests[0]:
            col = X[idx, k]
            hit &= (col >= lo) & (col <= hi)
        for k, member in tests[1]:
            hit &= member[E[idx, k]]
        return hit


BUDGET_PER_RULE = 2048  # point evaluations per rule, on average, for the whole sample
# The sample also stops when, over a window of rules, it spent more than `_PAYS` rules' budgets per
# rule it showed to decide: a point costs ~0.1 us, a search for the rule's witness ~300 us.
_WINDOW = 16
_COLUMN_SLICE = 1024  # candidate points of one rule from the sorted column, at most (else its overlap row)
_PAYS = 16


def sample(ir: RulesetIR, boxes: Sequence[bounds.Box], space: bounds.Box, per_rule: int = 16,
           uniform: int = 512, seed: int = 0, atoms: dict | None = None,
           table: BoxTable | None = None, overlap: "np.ndarray | Callable[[int], np.ndarray] | None" = None,
           deadline: float | None = None, budget: int | None = None) -> Sample:
    """Which rule decides at each sample point. `table` (exact-box rules) gives tighter draws;
    `overlap[i, j]` (the boxes of rules i and j meet, conservatively; a matrix, or a function
    giving row i, for files too large for the matrix) lets each rule be evaluated only on the
    points of boxes that meet its own; with a function, a rule whose box is narrow in the
    column the boxes are narrowest in takes the points inside its bounds there instead (every
    point sorted by that column once, `_COLUMN_SLICE`), and needs no row.

    Bounded: the rules are evaluated in order until `budget` point evaluations (default
    `BUDGET_PER_RULE` per rule: nested rules keep most points open to the end, which made the
    sample quadratic in the rule count) or the `deadline` (`time.monotonic()`) are spent, or (with
    `overlap`) a window of rules spent far more per rule it decided than a search would cost; the
    points still open then are unsure (-1). A prefilter cut short proves less, never something
    false."""
    budget = BUDGET_PER_RULE * max(1, len(ir.rules)) if budget is None else budget
    rng = np.random.default_rng(seed)
    reals = [v.name for v in ir.mode if isinstance(v, RealVar)]
    enums = [v.name for v in ir.mode if isinstance(v, EnumVar)]
    members = {v.name: list(v.members) for v in ir.mode if isinstance(v, EnumVar)}

    def inner(j: int | None, box: bounds.Box) -> tuple[np.ndarray, np.ndarray]:
        # The floats inside each exact range [lo, hi] (float(lo) may lie just below lo).
        if j is not None and table is not None and table.listed[j]:
            return table.inner(j)
        return (np.array([_float_up(box.reals[n][0]) for n in reals]),
                np.array([_float_down(box.reals[n][2]) for n in reals]))

    # Every rule's points at once: its box's center, then uniform draws inside it.
    drawn = [(j, b) for j, b in enumerate(boxes) if not b.is_empty()]
    if not space.is_empty():
        drawn.append((None, space))
    spans = [inner(j, b) for j, b in drawn]
    keep = [k for k, (lo, hi) in enumerate(spans) if not (lo > hi).any()]  # no float inside: skip
    if not keep:
        empty = np.zeros((0, len(reals)))
        return Sample(reals, enums, empty, np.zeros((0, len(enums)), np.int64), np.zeros(0, np.int64))
    counts = np.array([uniform if drawn[k][0] is None else per_rule for k in keep])
    L = np.repeat(np.array([spans[k][0] for k in keep]).reshape(len(keep), len(reals)), counts, axis=0)
    H = np.repeat(np.array([spans[k][1] for k in keep]).reshape(len(keep), len(reals)), counts, axis=0)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    X = L + (H - L) * rng.random(L.shape)
    X[first] = (L[first] + H[first]) / 2
    X = _clip(X, L, H)
    E = np.zeros((X.shape[0], len(enums)), dtype=np.int64)
    for k, n in enumerate(enums):
        names = members[n]
        allowed = np.array([[m in drawn[q][1].enums[n] for m in names] for q in keep])  # (boxes, members)
        allowed = np.repeat(allowed, counts, axis=0)
        # A uniform member among the allowed ones (the first at a box's center).
        target = np.floor(rng.random(X.shape[0]) * allowed.sum(axis=1)).astype(np.int64)
        target[first] = 0
        E[:, k] = np.argmax(np.cumsum(allowed, axis=1) > target[:, None], axis=1)
    atoms = {} if atoms is None else atoms
    ev = _Evaluator(reals, enums, X, E, members, atoms)
    M = X.shape[0]
    ok = np.ones(M, bool)  # the assumptions certainly hold
    for a in ir.assumes:
        v, c = ev.eval(a.pred)
        ok &= v if c is None else v & c
    decider = np.full(M, -2, dtype=np.int64)
    decider[~ok] = -1
    # The points still looking for their first rule, every earlier rule certainly false there: each
    # rule is evaluated only on those (a rule's own points close at the latest at that rule).
    if overlap is not None:
        # A point drawn in rule j's box lies outside every box that misses j's: only the points of
        # overlapping boxes (and the uniform ones) can match rule i, the others certainly fail it.
        n = len(ir.rules)
        # The sampled points' column ranges: a box bound outside them cannot reject any point.
        space_bounds = (X.min(axis=0), X.max(axis=0), [len(members[e]) for e in enums])
        # The points of rule j's box are the rows first[k] .. first[k] + counts[k] - 1 for k =
        # slot[j] (-1: nothing drawn); the uniform points come last.
        slot = np.full(n, -1, np.int64)
        owners = np.array([drawn[k][0] for k in keep if drawn[k][0] is not None], np.int64)
        slot[owners] = np.arange(owners.size)
        uniform_slot = len(keep) - 1 if drawn[keep[-1]][0] is None else None
        by_row = callable(overlap)  # rows computed on demand (a file too large for the matrix)
        row_of = overlap if by_row else overlap.__getitem__
        kept_spans = [spans[k] for k in keep]
        uniform_rows = _UniformRows(X, first, counts, uniform_slot, kept_spans)
        # Without the matrix, an overlap row costs a pass over every box per rule: every point
        # sorted by one column too, and where a rule's slice inside its box's bounds there is
        # short, its candidates are that slice (points of other boxes too: they fail the rule,
        # certainly or not at all); a long slice (a wide box in that column) takes the row.
        by_column = _UniformRows(X, first, counts, uniform_slot, kept_spans, rows=np.arange(M)) if by_row else None
        if by_column is not None and (by_column.col is None
                                      or min(by_column.size(k) for k in range(len(keep))) > _COLUMN_SLICE):
            by_column = None  # (no slot's slice is short: every rule takes its row)
        open_ = ok.copy()  # still looking for their first rule
        window = [budget, 0]  # the budget at the window's start, the rules decided in it
        for i, rule in enumerate(ir.rules):
            if i % _WINDOW == 0 and i:
                spent, decided, window = window[0] - budget, window[1], [budget, 0]
                if spent > _PAYS * BUDGET_PER_RULE * max(1, decided):
                    budget = 0  # it no longer pays (nested rules keep every point open): stop
            if budget <= 0 or (deadline is not None and i % 16 == 0 and time.monotonic() > deadline):
                decider[open_] = -1
                break
            short = by_column is not None and by_column.size(slot[i]) <= _COLUMN_SLICE
            idx = by_column.inside(slot[i]) if short else None
            if idx is None:
                ks = slot[row_of(i)]
                ks = ks[ks >= 0]
                lens = counts[ks]
                total = int(lens.sum())
                # the rows of those boxes, ascending (ranges laid end to end), and the uniform
                # points that can lie in rule i's box
                idx = np.repeat(first[ks] - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens) + np.arange(total)
                idx = np.concatenate([idx, uniform_rows.inside(slot[i])])
            total = idx.size
            if total == 0:
                continue
            idx = idx[open_[idx]]
            if by_row:  # there, gathering the candidates costs too (if much less per point)
                budget -= total // 8
            if idx.size == 0:
                continue
            budget -= idx.size
            if table is not None and table.listed[i]:
                # the remaining points satisfy the assumptions: in the box iff the guard holds
                hit = table.holds_at(i, X, E, idx, space_bounds)
                decider[idx[hit]] = i
                open_[idx[hit]] = False
                window[1] += bool(hit.any())
                continue
            v, c = _Evaluator(reals, enums, X[idx], E[idx], members, atoms).eval(rule.when)
            hit = v if c is None else v & c
            decider[idx[hit]] = i
            open_[idx[hit]] = False
            window[1] += bool(hit.any())
            if c is not None:
                decider[idx[~c]] = -1
                open_[idx[~c]] = False
        return Sample(reals, enums, X, E, decider)
    idx = np.flatnonzero(ok)
    for i, rule in enumerate(ir.rules):
        if idx.size == 0:
            break
        if budget <= 0 or (deadline is not None and i % 16 == 0 and time.monotonic() > deadline):
            decider[idx] = -1
            break
        budget -= idx.size
        sub = _Evaluator(reals, enums, X[idx], E[idx], members, atoms)
        v, c = sub.eval(rule.when)
        if c is None:
            decider[idx[v]] = i
            idx = idx[~v]
        else:
            decider[idx[v & c]] = i
            decider[idx[~c]] = -1
            idx = idx[~v & c]
    return Sample(reals, enums, X, E, decider)


class _UniformRows:
    """Sample rows that may lie in a given box: sorted by the real column in which the rules'
    boxes are narrowest, so the candidates for one box are a slice (two binary searches) instead
    of all of them. Exact: every float point of a box lies within its inner float bounds, so a
    point outside them certainly fails that rule. By default the rows are the uniform points
    (over the whole space); `rows` gives others (every point, for a file without the overlap
    matrix)."""

    def __init__(self, X: np.ndarray, first: np.ndarray, counts: np.ndarray, slot: int | None,
                 spans: list[tuple[np.ndarray, np.ndarray]], rows: np.ndarray | None = None):
        if rows is not None:
            self.rows = rows
        else:
            self.rows = np.zeros(0, np.int64) if slot is None else first[slot] + np.arange(counts[slot])
        self.col: int | None = None
        if (rows is None and slot is None) or X.shape[1] == 0 or len(spans) < 2:
            return
        lo = np.array([sp[0] for sp in spans])
        hi = np.array([sp[1] for sp in spans])
        ref = slot if slot is not None else len(spans) - 1  # the widest box: the space, if drawn
        width = np.maximum(hi[ref] - lo[ref], 1e-300)
        self.col = int(np.argmin(np.mean(np.minimum((hi - lo) / width, 1.0), axis=0)))
        values = X[self.rows, self.col]
        order = np.argsort(values, kind="stable")
        self.rows, keys = self.rows[order], values[order]
        # every slot's slice at once (two binary searches per slot, in two array calls)
        self.start = np.searchsorted(keys, lo[:, self.col], side="left").tolist()
        self.end = np.searchsorted(keys, hi[:, self.col], side="right").tolist()

    def size(self, k: int) -> int:
        """How many rows `inside(k)` gives."""
        if self.col is None:
            return len(self.rows) if k >= 0 else 0
        return max(0, self.end[k] - self.start[k]) if k >= 0 else 0

    def inside(self, k: int) -> np.ndarray:
        """The rows that may lie in the box of slot k (-1: no box, none)."""
        if self.col is None:
            return self.rows if k >= 0 else self.rows[:0]
        if k < 0:
            return self.rows[:0]
        return self.rows[self.start[k]:self.end[k]]


def search(
    box: bounds.Box,
    true: Sequence[Pred],
    false: Sequence[Pred],
    members: dict[str, list[str]],
    choices: dict[str, list] | None = None,
    count: int = 64,
    rng: np.random.Generator | None = None,
    atoms: dict | None = None,
    partial: list | None = None,
    fixed: dict[str, np.ndarray] | None = None,
    excluded=None,
    answer_only: bool = False,
) -> dict[str, Fraction | str] | None:
    """An exact point of `box` where every `true` predicate certainly holds and every `false` one
    certainly fails, among `count` random points of `rng` (the box's center first), or None.
    With `partial` (a list), a point where only the `true` ones certainly hold is appended to it.
    `fixed` gives some dimensions' values (floats, or member indices for an enumeration) for all
    `count` points instead of drawing them. `excluded(reals, enums, X, E)`, if given, marks more
    points to reject (exactly: some earlier rule holds there), like the `false` predicates.

    The box's real dimensions may include controls lifted to plain variables (`requirements.lift`);
    a dimension listed in `choices` (a discrete numeric control) is drawn from its values inside the
    box instead. `members` names the members of every enumerated dimension. A certain verdict at a
    float point is exact (see the module doc), so the point needs no exact re-check; None proves
    nothing. `answer_only`: the caller uses only whether a point was found (and whether `partial`
    got one), not which point; the answer is the same, found sooner (`rng` advances the same),
    and the points' reals are floats (exact values all the same), not Fractions.
    """
    if box.is_empty():
        return None
    rng = np.random.default_rng(0) if rng is None else rng
    reals = list(box.reals)
    enums = list(box.enums)
    choices = choices or {}
    lo, hi = _inside(box)
    if (lo > hi).any():
        return None
    X = lo + (hi - lo) * rng.random((count, len(reals)))
    X[0] = (lo + hi) / 2
    X = _clip(X, lo, hi)
    for k, n in enumerate(reals):
        if n in choices:
            a, _, b, _ = box.reals[n]
            inside = [float(c) for c in choices[n] if a <= c <= b]
            if not inside:
                return None
            X[:, k] = rng.choice(inside, size=count)
            X[0, k] = inside[len(inside) // 2]
    E = np.zeros((count, len(enums)), dtype=np.int64)
    for k, n in enumerate(enums):
        allowed = [j for j, m in enumerate(members[n]) if m in box.enums[n]]
        E[:, k] = rng.choice(allowed, size=count)
        E[0, k] = allowed[0]
    for n, values in (fixed or {}).items():
        if n in box.enums:
            E[:, enums.index(n)] = values
        else:
            X[:, reals.index(n)] = values
    atoms = {} if atoms is None else atoms
    if fixed:
        return _first_hit(reals, enums, X, E, members, atoms, true, false, partial, excluded)

    def on_segments() -> dict[str, Fraction | str] | None:
        # Points on a few segments across the box where the comparisons change truth value (a
        # thin slab between two parallel half-spaces, a simplex in the corner of its bounding
        # box), which random draws almost never hit. Deterministic: no draw from `rng`.
        lines = _crossing_points(reals, lo, hi, X[0], [n in choices for n in reals], true, false, atoms)
        if lines is None:
            return None
        E2 = E[:lines.shape[0]] if lines.shape[0] <= count else E[np.arange(lines.shape[0]) % count]
        return _first_hit(reals, enums, lines, E2, members, atoms, true, false,
                          partial if partial is not None and not partial else None, excluded, not answer_only)

    if answer_only:  # the same answer in the other order: the segments first (they hit more often)
        found = on_segments()
        if found is not None:
            return found
        return _first_hit(reals, enums, X, E, members, atoms, true, false,
                          partial if partial is not None and not partial else None, excluded, False)
    # The random points first, so the points found before the segments existed stay the same.
    found = _first_hit(reals, enums, X, E, members, atoms, true, false, partial, excluded)
    return found if found is not None else on_segments()


def _first_hit(reals: list[str], enums: list[str], X: np.ndarray, E: np.ndarray, members, atoms: dict,
               true: Sequence[Pred], false: Sequence[Pred], partial: list | None,
               excluded, exact: bool = True) -> dict[str, Fraction | str] | None:
    """The first point (row of X, E) where every `true` predicate certainly holds, every `false`
    one certainly fails and `excluded` is False, exactly (see `search`); its reals as Fractions,
    or (`exact` False, for a caller that only asks whether there is one) as the same floats."""
    if X.shape[0] <= _SCALAR_POINTS:
        try:
            return _first_hit_scalar(reals, enums, X, E, members, atoms, true, false, partial, excluded, exact)
        except _NotScalar:
            pass
    ev = _Evaluator(reals, enums, X, E, members, atoms)
    ok = None  # (never updated in place: an evaluated array may be shared)

    def point(m: int) -> dict[str, Fraction | str]:
        row = X[m].tolist()
        out: dict = {n: Fraction(row[k]) if exact else row[k] for k, n in enumerate(reals)}
        for k, n in enumerate(enums):
            out[n] = members[n][int(E[m, k])]
        return out

    for q in true:
        v, c = ev.eval(q)
        hit = v if c is None else v & c
        ok = hit if ok is None else ok & hit
        if not ok.any():
            return None
    if ok is None:
        ok = np.ones(X.shape[0], bool)
    if partial is not None:
        partial.append(point(int(ok.argmax())))  # the first point where they hold
    if excluded is not None:
        ok = ok & ~excluded(reals, enums, X, E)
        if not ok.any():
            return None
    for q in false:
        v, c = ev.eval(q)
        ok = ok & ~v if c is None else ok & ~v & c
        if not ok.any():
            return None
    return point(int(ok.argmax()))


_SCALAR_POINTS = 8  # points up to which `_first_hit` evaluates in plain floats (array calls cost more)


class _NotScalar(Exception):
    """A predicate `_certainly` does not evaluate (a polynomial): the arrays do."""


def _first_hit_scalar(reals: list[str], enums: list[str], X: np.ndarray, E: np.ndarray, members,
                      atoms: dict, true: Sequence[Pred], false: Sequence[Pred], partial: list | None,
                      excluded, exact: bool) -> dict[str, Fraction | str] | None:
    """`_first_hit` for a few points, point by point in plain floats (`_certainly`); raises
    `_NotScalar` (before anything else) when some predicate needs the arrays."""
    if not all(_scalar(q, atoms) for q in true) or not all(_scalar(q, atoms) for q in false):
        raise _NotScalar
    col = {n: k for k, n in enumerate(reals)}
    ecol = {n: k for k, n in enumerate(enums)}
    rows, erows = X.tolist(), E.tolist()

    def point(m: int) -> dict[str, Fraction | str]:
        out: dict = {n: Fraction(rows[m][k]) if exact else rows[m][k] for k, n in enumerate(reals)}
        for k, n in enumerate(enums):
            out[n] = members[n][int(erows[m][k])]
        return out

    holding = [m for m in range(len(rows))
               if all(_certainly(q, rows[m], erows[m], col, ecol, members, atoms, True) == 1 for q in true)]
    if not holding:
        return None
    if partial is not None:
        partial.append(point(holding[0]))
    if excluded is not None:
        out = excluded(reals, enums, X[holding], E[holding])
        holding = [m for m, gone in zip(holding, out.tolist()) if not gone]
    for m in holding:
        if all(_certainly(q, rows[m], erows[m], col, ecol, members, atoms, True) == 0 for q in false):
            return point(m)
    return None


def _scalar(p: Pred, atoms: dict) -> bool:
    """`p` has no polynomial comparison (`_certainly` evaluates it), cached in `atoms`."""
    key = ("scalar", id(p))
    hit = atoms.get(key)
    if hit is None or hit[0] is not p:
        if isinstance(p, Cmp):
            ok = isinstance(p.expr, Linear)
        elif isinstance(p, (And, Or)):
            ok = all(_scalar(a, atoms) for a in p.args)
        elif isinstance(p, Not):
            ok = _scalar(p.arg, atoms)
        else:
            ok = True
        hit = atoms[key] = (p, ok)
    return hit[1]


def _certainly(p: Pred, x: list[float], e: list[int], col: dict[str, int], ecol: dict[str, int], members,
               atoms: dict, positive: bool) -> int:
    """`_Evaluator` at one point: 1 `p` certainly holds there, 0 it certainly fails, -1 unsure
    (three-valued: a certain false argument decides a conjunction, a certain true one a
    disjunction). Raises `_NotScalar` for a polynomial comparison."""
    if isinstance(p, Cmp):
        hit = atoms.get(id(p))
        if hit is None or hit[0] is not p:
            hit = atoms[id(p)] = (p, _plan(p))
        plan = hit[1]
        kind = plan[0]
        if kind == "const":
            return int(plan[1] == positive)
        if kind == "one":
            _, name, op, f = plan
            val = COMPARE[op](x[col[name]], f) if f is not None else op == "!="
            return int(val == positive)
        if kind == "unsure":
            return -1
        if kind == "poly":
            raise _NotScalar
        _, const, terms, op, w, abs_w = plan
        r = s = 0.0
        for (name, f), a in zip(terms, abs_w.tolist()):
            v = x[col[name]]
            r += v * f
            s += abs(v) * a
        r += const
        s += abs(const)
        if not abs(r) > _REL * s + 1e-300:
            return -1
        val = COMPARE[op](r, 0) if op != "!=" else True
        return int(val == positive)
    if isinstance(p, (And, Or)):
        conj = isinstance(p, And) == positive
        unsure = False
        for a in p.args:
            t = _certainly(a, x, e, col, ecol, members, atoms, positive)
            if t == -1:
                unsure = True
            elif t != conj:  # a certain false argument of a conjunction (true of a disjunction)
                return t
        return -1 if unsure else int(conj)
    if isinstance(p, EnumIn):
        hit = atoms.get(id(p))
        if hit is None or hit[0] is not p:
            names = members[p.var]
            table = np.zeros(len(names), bool)
            table[[names.index(m) for m in p.members if m in names]] = True
            hit = atoms[id(p)] = (p, table)
        return int(bool(hit[1][e[ecol[p.var]]]) == positive)
    if isinstance(p, Not):
        return _certainly(p.arg, x, e, col, ecol, members, atoms, not positive)
    if isinstance(p, Const):
        return int(p.value == positive)
    return -1  # control atoms: never certain


_MAX_LINES = 3  # lines across the box per search
_MAX_CROSSING_POINTS = 256  # points on them, in all


def _linear_rows(p: Pred, col: dict[str, int], atoms: dict, out: list) -> None:
    """Append (weights over the real columns, constant) for each linear comparison in `p`, from
    the comparison's float plan (`_plan`, cached in `atoms`); other atoms give no row."""
    if isinstance(p, Cmp):
        hit = atoms.get(id(p))
        if hit is None or hit[0] is not p:
            hit = atoms[id(p)] = (p, _plan(p))
        plan = hit[1]
        if plan[0] == "one" and plan[3] is not None and plan[1] in col:
            w = [0.0] * len(col)
            w[col[plan[1]]] = 1.0
            out.append((w, -plan[3]))
        elif plan[0] == "multi" and all(n in col for n, _ in plan[2]):
            w = [0.0] * len(col)
            for n, f in plan[2]:
                w[col[n]] += f
            out.append((w, plan[1]))
    elif isinstance(p, (And, Or)):
        for a in p.args:
            _linear_rows(a, col, atoms, out)
    elif isinstance(p, Not):
        _linear_rows(p.arg, col, atoms, out)


def _rows_of(p: Pred, reals: tuple[str, ...], atoms: dict) -> tuple:
    """`p`'s linear comparisons over the columns `reals` as (weights (R, d), constants (R,), the
    same as lists, the distinct sign patterns of its multi-variable ones as tuples), cached in
    `atoms` (next to the plans)."""
    key = ("rows", id(p), reals)
    hit = atoms.get(key)
    if hit is None or hit[0] is not p:
        rows: list = []  # built as lists: a guard has a few rows, and array calls cost more
        _linear_rows(p, {n: k for k, n in enumerate(reals)}, atoms, rows)
        w_rows = [w for w, _ in rows]
        b_row = [float(k) for _, k in rows]
        signs: list[tuple] = []
        for w in w_rows:
            if sum(1 for x in w if x != 0) > 1:
                sign = tuple(float((x > 0) - (x < 0)) for x in w)
                if len(signs) < _MAX_LINES and sign not in signs:
                    signs.append(sign)
        W = np.array(w_rows, dtype=float).reshape(len(rows), len(reals))
        hit = atoms[key] = (p, (W, np.array(b_row, dtype=float), w_rows, b_row, signs))
    return hit[1]


def _crossing_points(reals: list[str], lo: np.ndarray, hi: np.ndarray, center: np.ndarray,
                     pinned: list[bool], true: Sequence[Pred], false: Sequence[Pred],
                     atoms: dict, scalar: bool | None = None) -> np.ndarray | None:
    """Points of the float box [lo, hi] on a few segments across it, midway between consecutive
    places where a linear comparison of `true` or `false` changes sign: each segment runs from
    the corner where a multi-variable comparison of `true` (else of `false`; else the main
    diagonal) is lowest to the corner where it is highest, the other columns at `center`. Every
    cell of the segment's arrangement of comparisons gets a point, so a region bounded by
    parallel half-spaces (nested slabs) is met even when it is a sliver of the box. `pinned`
    columns (discrete controls) keep their `center` value. None: no segment. `scalar` forces
    one of the two implementations (tests); by default the size of the problem chooses."""
    if not reals:
        return None
    key = tuple(reals)
    parts = [r for r in (_rows_of(q, key, atoms) for q in [*true, *false]) if r[2]]
    if not parts:
        return None
    free = [0.0 if pin else 1.0 for pin in pinned]
    directions: list[tuple] = []
    for part in parts:  # `true`'s first
        for sign in part[4]:
            d = sign if not any(pinned) else tuple(x * f for x, f in zip(sign, free))
            if len(directions) < _MAX_LINES - 1 and d not in directions:
                directions.append(d)
    if tuple(free) not in directions:
        directions.append(tuple(free))  # the main diagonal
    if scalar is None:
        scalar = len(directions) * sum(len(part[2]) for part in parts) * len(reals) <= _SCALAR_WORK
    if scalar:
        return _crossing_points_scalar(lo, hi, center, directions, parts)
    W = parts[0][0] if len(parts) == 1 else np.concatenate([r[0] for r in parts])
    b = parts[0][1] if len(parts) == 1 else np.concatenate([r[1] for r in parts])
    D = np.array(directions)  # (L, d)
    half = (hi - lo) / 2  # the segment from the low corner to the high one (up to rounding: clipped)
    start, end = center - D * half, center + D * half
    step = end - start
    slope = step @ W.T
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -(start @ W.T + b) / slope  # (L, R): where each comparison is 0
    # (a comparison constant along the segment, up to rounding, changes sign nowhere on it)
    moves = np.abs(slope) > _FLAT * (np.abs(step) @ np.abs(W).T)
    s = np.where(moves & np.isfinite(s) & (s > _END) & (s < 1 - _END), s, np.nan)
    # the cuts of each segment in order (NaN, no cut, sorts last), and a point midway in each cell
    cuts = np.sort(np.concatenate([np.zeros((len(D), 1)), s, np.ones((len(D), 1))], axis=1), axis=1)
    mids = (cuts[:, :-1] + cuts[:, 1:]) / 2  # (L, R + 1)
    line, cell = np.nonzero(np.isfinite(mids))
    if line.size > _MAX_CROSSING_POINTS:
        keep = np.linspace(0, line.size - 1, _MAX_CROSSING_POINTS).astype(np.int64)
        line, cell = line[keep], cell[keep]
    m = mids[line, cell]
    return _clip(start[line] + m[:, None] * (end - start)[line], lo, hi)


_SCALAR_WORK = 256  # segments x comparisons x columns below which plain floats beat array calls
_FLAT = 1e-12  # a comparison whose slope along a segment is below this share of its terms': constant there
_END = 1e-9  # a sign change this close to a segment's end makes no cell of its own (rounding decides it)


def _crossing_points_scalar(lo: np.ndarray, hi: np.ndarray, center: np.ndarray,
                            directions: list[tuple], parts: list) -> np.ndarray:
    """`_crossing_points` for a small problem, in Python floats (a few dozen products cost less
    than the array calls); the same points up to rounding."""
    lo_l, hi_l, c_l = lo.tolist(), hi.tolist(), center.tolist()
    half = [(h - l) / 2 for l, h in zip(lo_l, hi_l)]
    rows = [(w, k) for part in parts for w, k in zip(part[2], part[3])]
    out = []
    for d in directions:
        start = [c - x * h for c, x, h in zip(c_l, d, half)]
        step = [2 * x * h for x, h in zip(d, half)]
        cuts = [0.0, 1.0]
        for w, k in rows:
            terms = list(map(mul, w, step))  # (map: the same sums, in the same order, as a loop)
            slope = sum(terms)
            if abs(slope) > _FLAT * sum(map(abs, terms)):
                t = -(k + sum(map(mul, w, start))) / slope
                if _END < t < 1 - _END:
                    cuts.append(t)
        cuts.sort()
        for t0, t1 in zip(cuts, cuts[1:]):
            m = (t0 + t1) / 2
            out.append([x + m * e for x, e in zip(start, step)])
    if len(out) > _MAX_CROSSING_POINTS:
        out = [out[int(j)] for j in np.linspace(0, len(out) - 1, _MAX_CROSSING_POINTS)]
    return _clip(np.array(out).reshape(len(out), len(lo_l)), lo, hi)
