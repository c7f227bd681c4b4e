"""The batch evaluator: `Ruleset.decide_batch` decides N modes with numpy, with no Python loop
over modes (literals as column comparisons and one matrix product, guards as DNFs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl import nonlinear as NL
from numerla_dsl.decision import OUT_OF_SPACE_CODES, REASON_CODES, REASON_INDEX, SOURCES, Decision
from numerla_dsl.compiled.guards import _dnf, _lit_key, _Tree, _walk_literals, float_threshold
from numerla_dsl.compiled.plans import _side_values
from numerla_dsl.compiled.codegen import _static_floats

if TYPE_CHECKING:
    from numerla_dsl.compiled.ruleset import Ruleset

# `BatchDecision.reason_index` values, by name
_NAN, _INFINITE, _OUT_OF_RANGE, _UNKNOWN_MEMBER, _NO_RULE, _EMPTY_SET = (
    REASON_INDEX[c] for c in ("nan", "infinite", "out_of_range", "unknown_member", "no_rule", "empty_set")
)
_OUT_OF_SPACE = np.array(sorted(REASON_INDEX[c] for c in OUT_OF_SPACE_CODES), dtype=np.int8)


@dataclass(eq=False)
class BatchDecision:
    """`decide_batch` for N modes, as arrays (row i is mode i)."""

    rule_index: np.ndarray  # int: rule position, -1 otherwise, -2 fallback
    reason_index: np.ndarray  # int8 index into REASON_CODES (0: no fallback)
    out_of_space: np.ndarray  # bool
    masks: dict[str, np.ndarray]  # (N, n_choices) bool
    intervals: dict[str, np.ndarray]  # (N, 2) float
    interval_open: dict[str, np.ndarray]  # (N, 2) bool
    bad_column: np.ndarray  # int: first out-of-space column, -1 if none
    _ruleset: "Ruleset"
    _modes: np.ndarray

    def __len__(self) -> int:
        return int(self.rule_index.shape[0])

    @property
    def source(self) -> np.ndarray:
        """'rule' / 'otherwise' / 'fallback' per mode."""
        code = np.where(self.rule_index >= 0, 0, np.where(self.rule_index == -1, 1, 2))
        return np.asarray(SOURCES)[code]

    @property
    def reason_code(self) -> np.ndarray:
        """The reason code per mode ('' when no fallback applied)."""
        return np.asarray(REASON_CODES)[self.reason_index]

    @property
    def rule(self) -> np.ndarray:
        """The deciding rule's name per mode (None for otherwise / fallback), as an object array."""
        names = np.asarray([r.name for r in self._ruleset.ir.rules] + [None, None], dtype=object)
        return names[self.rule_index]

    def decision(self, i: int) -> Decision:
        """The full `Decision` (with the reason text) for mode i."""
        return self._ruleset.decide(self._modes[i])


class BatchEvaluator:
    """The batch evaluator of `Ruleset` (a mixin: it reads the compiled guards and plans)."""

    # -- batch ---------------------------------------------------------------------------------
    def _batch(self) -> None:
        """Build the batch tables once: the analyses and a single-mode monitor never need them."""
        if not self._batch_built:
            self._plan_rules(len(self.ir.rules))  # (a lazy `Ruleset` plans the rest first)
            self._build_batch()
            self._batch_built = True

    def _build_batch(self) -> None:
        ir, comp = self.ir, self._comp
        plans = self._plans + ([self._other_plan] if self._other_plan else [])
        # Every literal (row or enum test) used by a guard or an allowed set.
        lit: dict[tuple, int] = {}
        self._forbid_trees = [comp.nnf(f.when) for f in ir.forbids]
        for t in self._guards + self._forbid_trees:
            _walk_literals(t, lit)
        for plan in plans:
            for d in plan.discrete.values():
                for _, atoms in d.dynamic:
                    for a in atoms:
                        _walk_literals(a, lit)
            for iv in plan.intervals.values():
                for a in iv.nonempty:
                    _walk_literals(a, lit)
        n = len(ir.mode)
        # One-variable rows are `x > f'` or `x < f'` for a float f' (x >= f is x > prev(f)), exact
        # for every float x: they are column comparisons, grouped by (variable, direction) so one
        # broadcast compare fills a block of rows. Rows over several variables are one matrix
        # product `A @ [x, 1]`; outside the band |value| <= eps their float sign is exact, inside it
        # they are re-evaluated with Fractions. (A product with one-hot rows would compute the
        # one-variable rows too, at ten times the memory traffic.)
        singles: dict[tuple[int, str], list[tuple[float, tuple]]] = {}
        multi: list[tuple] = []
        for key in lit:
            if key[0] != "row":
                continue
            row = comp.rows[key[1]]
            if len(row.coeffs) == 1:
                p, c = row.coeffs[0]
                t = -row.const / c
                op = (">" if row.strict else ">=") if c > 0 else ("<" if row.strict else "<=")
                fop, f = float_threshold(t, op)  # type: ignore[misc]
                if fop == ">=":
                    fop, f = ">", math.nextafter(f, -math.inf)
                elif fop == "<=":
                    fop, f = "<", math.nextafter(f, math.inf)
                singles.setdefault((p, fop), []).append((f, key))
            else:
                multi.append(key)
        order: dict[tuple, int] = {}
        self._single_groups: list[tuple[int, bool, np.ndarray, int, int]] = []  # (col, greater, f, start, stop)
        for (p, fop), items in sorted(singles.items()):
            start = len(order)
            for _, key in items:
                order[key] = len(order)
            self._single_groups.append((p, fop == ">", np.array([f for f, _ in items])[:, None], start, len(order)))
        self._multi_start = len(order)
        Am = np.zeros((len(multi), n + 1))
        eps = np.zeros(len(multi))
        for j, key in enumerate(multi):
            row = comp.rows[key[1]]
            order[key] = len(order)
            for p, c in row.coeffs:
                Am[j, p] = float(c)
            Am[j, n] = float(row.const)
            eps[j] = self._eps(row)
        self._Am, self._eps_multi, self._multi_keys = Am, eps[:, None], multi
        self._n_rows = len(order)
        enum_lits = [key for key in lit if key[0] == "enum"]
        for key in enum_lits:
            order[key] = len(order)
        # (v2) non-linear atoms last: float values against their error bounds, exact in the band
        self._poly_lits = [(len(order) + j, comp.polys[key[1]]) for j, key in enumerate(k for k in lit if k[0] == "poly")]
        for key in [k for k in lit if k[0] == "poly"]:
            order[key] = len(order)
        self._lit_order = order
        # The mode space as per-column float thresholds: lo' < x < hi' (exact, as above).
        lo_v, hi_v = [], []
        for v in ir.mode:
            if isinstance(v, I.RealVar):
                (lop, lof), (hop, hif) = float_threshold(Fraction(v.lo), ">="), float_threshold(Fraction(v.hi), "<=")  # type: ignore[misc]
            else:
                (lop, lof), (hop, hif) = (">=", 0.0), ("<", float(len(v.members)))
            lo_v.append(math.nextafter(lof, -math.inf) if lop == ">=" else lof)
            hi_v.append(math.nextafter(hif, math.inf) if hop == "<=" else hif)
        self._space_lo, self._space_hi = np.array(lo_v)[:, None], np.array(hi_v)[:, None]
        self._enum_lits = [(key[1], np.array([i in key[2] for i in range(len(ir.mode[key[1]].members))])) for key in enum_lits]
        # Guards: each a DNF (conjunctions of literal ids) unless that would blow up (then the tree).
        self._dnfs: list[list[list[int]] | None] = []
        self._tree_rules: list[tuple[int, _Tree]] = []
        for k, tree in enumerate(self._guards):
            d = _dnf(tree, order)
            if d is None:
                self._tree_rules.append((k, tree))
            self._dnfs.append(None if d is None else [sorted(c) for c in d])
        # Allowed sets: static mask tables indexed by plan (rules, then otherwise/no-rule, then fallback).
        n_plans = len(ir.rules) + 2
        self._mask_tables: dict[str, np.ndarray] = {}
        for ctl in ir.controls:
            if isinstance(ctl, I.Interval):
                continue
            tab = np.zeros((n_plans, len(ctl.choices)), dtype=bool)
            for k, plan in enumerate(self._plans):
                tab[k] = plan.discrete[ctl.name].static
            if self._other_plan is not None:
                tab[len(ir.rules)] = self._other_plan.discrete[ctl.name].static
            tab[-1] = self._fallback_masks[ctl.name]
            self._mask_tables[ctl.name] = tab
        self._interval_tables: dict[str, np.ndarray] = {}
        self._open_tables: dict[str, np.ndarray] = {}
        self._all_plans = self._plans + [self._other_plan]
        for ctl in ir.controls:
            if not isinstance(ctl, I.Interval):
                continue
            tab = np.zeros((n_plans, 2))
            otab = np.zeros((n_plans, 2), dtype=bool)
            for k, plan in enumerate(self._all_plans):
                if plan is not None:
                    got = _static_floats(plan.intervals[ctl.name])  # None: the plan is static-empty
                    if got is not None:
                        tab[k] = got[:2]
                        otab[k] = got[2:]
            tab[-1] = self._fallback_intervals[ctl.name]
            self._interval_tables[ctl.name] = tab
            self._open_tables[ctl.name] = otab
        self._static_empty = np.zeros(n_plans, dtype=bool)
        for k, plan in enumerate(self._all_plans):
            if plan is not None:
                self._static_empty[k] = self._static_decision(plan, None).reason_code == "empty_set"
        self._dynamic_plans = [
            k for k, plan in enumerate(self._all_plans) if plan is not None and not plan.is_static and not self._static_empty[k]
        ]
        self._plan_rule_index = np.array(list(range(len(ir.rules))) + [-1, -2], dtype=np.int64)
        # The mode space as column thresholds (exact, see float_threshold) for one vectorised check.
        self._enum_cols = [i for i, v in enumerate(ir.mode) if isinstance(v, I.EnumVar)]
        lo_t, hi_t = [], []
        for v in ir.mode:
            if isinstance(v, I.RealVar):
                lo_t.append(float_threshold(Fraction(v.lo), ">="))
                hi_t.append(float_threshold(Fraction(v.hi), "<="))
            else:
                lo_t.append((">=", 0.0))
                hi_t.append(("<", float(len(v.members))))
        self._lo_f = np.array([t[1] for t in lo_t])
        self._lo_strict = np.array([t[0] == ">" for t in lo_t])
        self._hi_f = np.array([t[1] for t in hi_t])
        self._hi_strict = np.array([t[0] == "<" for t in hi_t])

    def _space_ok(self, X: np.ndarray) -> np.ndarray:
        """(N, n_mode_vars) bool: each value inside its range / a member index (NaN is never inside)."""
        ok = np.where(self._lo_strict, X > self._lo_f, X >= self._lo_f)
        ok &= np.where(self._hi_strict, X < self._hi_f, X <= self._hi_f)
        for p in self._enum_cols:
            col = X[:, p]
            ok[:, p] &= col == np.floor(col)
        return ok

    _CHUNK = 32768  # modes per chunk: the literal block stays in cache

    def decide_batch(self, modes: np.ndarray) -> BatchDecision:
        """Decide N modes at once: `modes` is an (N, n_mode_vars) float array, columns in declaration
        order, enumerated values as member indices. Vectorised; no Python loop over modes."""
        self._batch()
        X = self._check_batch(modes)
        N = X.shape[0]
        rule_index = np.empty(N, dtype=np.int64)
        reason = np.zeros(N, dtype=np.int8)
        bad_col = np.full(N, -1, dtype=np.int64)
        masks = {name: np.empty((N, tab.shape[1]), dtype=bool) for name, tab in self._mask_tables.items()}
        intervals = {c.name: np.empty((N, 2)) for c in self.ir.controls if isinstance(c, I.Interval)}
        opens = {name: np.zeros((N, 2), dtype=bool) for name in intervals}
        for s in range(0, N, self._CHUNK):
            e = min(N, s + self._CHUNK)
            self._batch_chunk(X[s:e], rule_index[s:e], reason[s:e], bad_col[s:e],
                              {k: v[s:e] for k, v in masks.items()},
                              {k: v[s:e] for k, v in intervals.items()},
                              {k: v[s:e] for k, v in opens.items()})
        oos = np.isin(reason, _OUT_OF_SPACE)
        return BatchDecision(rule_index, reason, oos, masks, intervals, opens, bad_col, self, X)

    def _check_batch(self, modes: Any) -> np.ndarray:
        if not isinstance(modes, np.ndarray):
            try:
                modes = np.asarray(modes)
            except Exception as exc:  # ragged lists and the like
                raise ValueError(f"decide_batch needs an (N, {len(self.mode_names)}) numeric array: {exc}") from None
        if modes.ndim != 2 or modes.shape[1] != len(self.mode_names):
            raise ValueError(
                f"decide_batch needs an (N, {len(self.mode_names)}) array with columns "
                f"{', '.join(self.mode_names)}; got shape {modes.shape}"
            )
        if modes.dtype.kind not in "biuf":
            raise ValueError(f"decide_batch needs a numeric array; got dtype {modes.dtype}")
        return np.ascontiguousarray(modes, dtype=np.float64)

    def _batch_chunk(self, X, rule_index, reason, bad_col, masks, intervals, opens) -> None:  # noqa: ANN001
        ir = self.ir
        N = X.shape[0]
        n_rules = len(ir.rules)
        # 1. Every literal, and the range checks, at once (rows of out-of-space modes are garbage,
        # NaN compares false, and those modes get the fallback below).
        idx_cols = {}
        for p in self._enum_cols:
            col = X[:, p]
            with np.errstate(invalid="ignore"):
                ok = (col >= 0) & (col < len(ir.mode[p].members)) & (col == np.floor(col))
            idx_cols[p] = col.astype(np.intp) if ok.all() else np.where(ok, col, 0).astype(np.intp)
        with np.errstate(invalid="ignore"):
            T, valid = self._literals(X, idx_cols)
        all_valid = bool(valid.all())
        if not all_valid:
            # 2. The mode space (rule 1 of the contract): the first bad column decides the reason.
            with np.errstate(invalid="ignore"):
                ok_all = self._space_ok(X)
            for p in reversed(range(len(ir.mode))):  # reversed: the first bad column wins
                bad = ~ok_all[:, p]
                if not bad.any():
                    continue
                col = X[:, p]
                default = _OUT_OF_RANGE if isinstance(ir.mode[p], I.RealVar) else _UNKNOWN_MEMBER
                code = np.where(np.isnan(col), _NAN, np.where(np.isinf(col), _INFINITE, default)).astype(np.int8)
                reason[bad] = code[bad]
                bad_col[bad] = p
        # 3. Guards: OR of ANDs of literal rows, then the first rule that holds.
        plan = np.full(N, n_rules, dtype=np.int16 if n_rules < 32000 else np.intp)
        for k in range(n_rules - 1, -1, -1):
            dnf = self._dnfs[k]
            sat = self._dnf_batch(dnf, T) if dnf is not None else self._tree_batch(self._guards[k], T)
            if sat is not None:
                np.copyto(plan, k, where=sat)
        # plan index: rule k, n_rules for otherwise / no rule, n_rules + 1 for fallback
        if self._other_plan is None:
            none = plan == n_rules
            if not all_valid:
                none &= valid
            reason[none] = _NO_RULE
            plan[none] = n_rules + 1
        if not all_valid:
            plan[~valid] = n_rules + 1
        # 4. Allowed sets: static tables by plan, then the moving bounds of the plans that decide.
        for name, tab in self._mask_tables.items():
            np.take(tab, plan, axis=0, out=masks[name])
        for name, tab in self._interval_tables.items():
            np.take(tab, plan, axis=0, out=intervals[name])
            np.take(self._open_tables[name], plan, axis=0, out=opens[name])
        empty = self._static_empty[plan]
        counts = np.bincount(plan, minlength=n_rules + 2)
        for k in self._dynamic_plans:
            if not counts[k]:
                continue
            p = self._all_plans[k]
            rows = np.nonzero(plan == k)[0]
            for name, d in p.discrete.items():
                if not d.dynamic:
                    continue
                m = masks[name][rows]
                for choice, atoms in d.dynamic:
                    for a in atoms:
                        m[:, choice] &= self._tree_batch(a, T, rows)
                masks[name][rows] = m
                empty[rows] |= ~m.any(axis=1)
            for name, iv in p.intervals.items():
                if not (iv.lowers or iv.uppers):
                    continue
                ok = np.ones(rows.size, dtype=bool)
                for a in iv.nonempty:
                    ok &= self._tree_batch(a, T, rows)
                empty[rows] |= ~ok
                Xk = X[rows]
                lows = [np.full(rows.size, float(iv.lo))] + [_side_values(sd, Xk, self._comp.pos) for sd in iv.lowers]
                highs = [np.full(rows.size, float(iv.hi))] + [_side_values(sd, Xk, self._comp.pos) for sd in iv.uppers]
                # which side wins each end (-1: the static end), as in the single-mode code
                lo, lw = lows[0], np.full(rows.size, -1)
                for i, v in enumerate(lows[1:]):
                    lw = np.where(v > lo, i, lw)
                    lo = np.maximum(lo, v)
                hi, hw = highs[0], np.full(rows.size, -1)
                for i, v in enumerate(highs[1:]):
                    hw = np.where(v < hi, i, hw)
                    hi = np.minimum(hi, v)
                # near-ties (see _plan_code): recompute those modes with Fractions
                tol = self._tie_tolerance(iv)
                near = np.zeros(rows.size, dtype=bool)
                for g in (lows, highs):
                    for ia in range(len(g)):
                        for b in g[ia + 1 :]:
                            near |= np.abs(g[ia] - b) <= tol
                for ia, a in enumerate(lows):
                    for ib, b in enumerate(highs):
                        if ia or ib:
                            near |= np.abs(a - b) <= tol
                # the ends as floats of the exact set (float_sets): the static ends once, a moving
                # end from its side's exact value (a loop over the rows a moving end wins)
                static = _static_floats(iv)
                out_iv = np.empty((rows.size, 2))
                out_open = np.zeros((rows.size, 2), dtype=bool)
                if static is not None:
                    out_iv[:] = static[:2]
                    out_open[:] = static[2:]
                live = ~empty[rows]
                # a side `+-x + c` (c a float): TwoSum, vectorised; another linear side: in
                # double-double, vectorised where that decides the rounding (`_linear_ends`); the
                # rest (a polynomial side, an exact value that may be a float, near-ties): the
                # single-mode rounding, a loop over those rows only
                pending = [(lw >= 0), (hw >= 0)]
                for col, winners, sides in ((0, lw, iv.lowers), (1, hw, iv.uppers)):
                    for i, sd in enumerate(sides):
                        sel = live & ~near & (winners == i)
                        if not sel.any():
                            continue
                        unit = _unit_side(sd)
                        if unit is not None:
                            p, sign, k = unit
                            val, opened = _sum_ends(sign * Xk[sel, p], k, sd.strict, lower=col == 0)
                            out_iv[sel, col], out_open[sel, col] = val, opened
                            pending[col] = pending[col] & ~sel
                        elif sd.poly is None:
                            at = np.flatnonzero(sel)
                            val, done = _linear_ends(sd, Xk[at], lower=col == 0)
                            at = at[done]
                            out_iv[at, col], out_open[at, col] = val[done], False
                            pending[col][at] = False
                lo_v, hi_v, lo_o, hi_o = out_iv[:, 0], out_iv[:, 1], out_open[:, 0], out_open[:, 1]
                no_float = (lo_v > hi_v) | ((lo_v == hi_v) & (lo_o | hi_o)) | (lo_o & hi_o & (np.nextafter(lo_v, np.inf) == hi_v))
                for r in np.nonzero(live & (near | pending[0] | pending[1]))[0].tolist():
                    xs = Xk[r].tolist()
                    got = self._exact_interval(iv, xs) if near[r] else self._float_ends(iv, int(lw[r]), int(hw[r]), xs)
                    no_float[r] = got is None
                    if got is not None:
                        out_iv[r] = got[:2]
                        out_open[r] = got[2:]
                empty[rows[live & no_float]] = True
                intervals[name][rows] = out_iv
                opens[name][rows] = out_open
        if self._forbid_trees:
            # (v2) where a forbid holds, the rule's set intersected with the forbids': those rows
            # go through the single-mode code (the same exact plans), a loop over those rows only
            held = np.zeros(N, dtype=bool)
            for t in self._forbid_trees:
                held |= self._tree_batch(t, T)
            held &= (plan <= n_rules) & ~empty
            if not all_valid:
                held &= valid
            for i in np.flatnonzero(held).tolist():
                d = self._fast_vec(X[i].tolist())
                for name in masks:
                    masks[name][i] = d.masks[name]
                for name in intervals:
                    intervals[name][i] = d.intervals[name]
                    opens[name][i] = d.interval_open[name]
                if d.reason_code == "empty_set":
                    empty[i] = True
        if empty.any():
            reason[empty] = _EMPTY_SET
            plan[empty] = n_rules + 1
            for name, tab in self._mask_tables.items():
                masks[name][empty] = tab[-1]
            for name, tab in self._interval_tables.items():
                intervals[name][empty] = tab[-1]
                opens[name][empty] = False
        np.take(self._plan_rule_index, plan, out=rule_index)

    def _literals(self, X: np.ndarray, idx_cols: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(n_literals, N) bool and the (N,) in-space flags (see _build_batch for the exactness)."""
        N, n = X.shape
        XT = np.ascontiguousarray(X.T)
        T = np.empty((len(self._lit_order), N), dtype=bool)
        for p, greater, f, start, stop in self._single_groups:
            (np.greater if greater else np.less)(XT[p], f, out=T[start:stop])
        if self._multi_keys:
            Xa = np.empty((n + 1, N))
            Xa[:n] = XT
            Xa[n] = 1.0
            R = self._Am @ Xa
            block = T[self._multi_start : self._n_rows]
            np.greater(R, 0.0, out=block)
            near = np.abs(R) <= self._eps_multi
            if near.any():
                for j, i in zip(*np.nonzero(near)):
                    row = self._comp.rows[self._multi_keys[j][1]]
                    block[j, i] = row.exact(X[i].tolist())
        ok = (XT > self._space_lo) & (XT < self._space_hi)
        valid = np.logical_and.reduce(ok, axis=0) if n else np.ones(N, dtype=bool)
        for p in self._enum_cols:
            valid &= XT[p] == np.floor(XT[p])
        for e, (p, table) in enumerate(self._enum_lits):
            T[self._n_rows + e] = table[idx_cols[p]]
        pos = self._comp.pos
        for r, atom in self._poly_lits:
            if atom.eps is None:
                T[r] = [atom.exact(x) if ok else False for x, ok in zip(X.tolist(), valid.tolist())]
                continue
            v = NL.np_value(atom.expr, lambda n: X[:, pos[n]], N)
            np.greater(v, atom.eps, out=T[r])
            near = np.flatnonzero((np.abs(v) <= atom.eps) & valid)
            for i in near.tolist():
                T[r, i] = atom.exact(X[i].tolist())
        return T, valid

    @staticmethod
    def _dnf_batch(dnf: list[list[int]], T: np.ndarray) -> np.ndarray | bool | None:
        """OR over conjunctions of literal rows (None: never holds)."""
        out: np.ndarray | None = None
        for conj in dnf:
            if not conj:
                return np.ones(T.shape[1], dtype=bool)
            acc = T[conj[0]].copy() if len(conj) > 1 else T[conj[0]]
            for l in conj[1:]:
                acc &= T[l]
            if out is None:
                out = acc.copy() if len(conj) == 1 else acc
            else:
                out |= acc
        return out

    def _tree_batch(self, tree: _Tree, T: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        """An NNF tree over the literal rows (only the modes `cols`, if given)."""
        kind = tree[0]
        if kind == "const":
            return np.full(T.shape[1] if cols is None else cols.size, tree[1], dtype=bool)
        if kind in ("row", "enum", "poly"):
            row = T[self._lit_order[_lit_key(tree)]]
            return row if cols is None else row[cols]
        parts = [self._tree_batch(k, T, cols) for k in tree[1]]
        return np.logical_and.reduce(parts) if kind == "and" else np.logical_or.reduce(parts)


def _unit_side(sd: Any) -> tuple[int, float, float] | None:
    """(column, +-1, c) for a moving side `+-x + c` with c a float, else None."""
    if sd.poly is not None or len(sd.coeffs) != 1:
        return None
    (p, c), = sd.coeffs.items()
    k = float(sd.const)
    if c not in (1, -1) or k != sd.const:
        return None
    return p, float(c), k


def _two_sum(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a + b, its rounding error), exactly (Knuth's TwoSum)."""
    s = a + b
    bv = s - a
    return s, (a - (s - bv)) + (b - bv)


def _two_prod(a: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """(a * b, its rounding error), exactly (Dekker's product; numpy has no fused multiply-add),
    for |a|, |b| below 2^996 and products above the subnormals (`_linear_ends` checks both)."""
    p = a * b
    t = 134217729.0 * a  # 2^27 + 1: splits a into two halves of 26 bits
    ah = t - (t - a)
    al = a - ah
    tb = 134217729.0 * b
    bh = tb - (tb - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _linear_ends(sd: Any, X: np.ndarray, lower: bool) -> tuple[np.ndarray, np.ndarray]:
    """The float ends (as `float_sets.linear_end`, closed) of a linear moving side at the rows of
    `X`, and which rows that decides. The exact value e = sum c_p x_p + c_0 is computed in
    double-double (each rational coefficient as two floats, each product exactly by `_two_prod`,
    the sum by `_two_sum`), so e = f0 + r + d with f0 its nearest float, r known and |d| <= eb, a
    bound of about 2^-95 of the terms' magnitudes. Where that puts e strictly between f0 and a
    neighbour, the rounding is decided (e is no float: the end is closed); where it does not (e may
    be the float f0 itself, or inputs beyond the split's range), the row is left to the exact loop.
    Why not exact integers as `linear_end`: per row, Python ints; this is numpy throughout."""
    n = len(X)
    highs: list[np.ndarray] = []
    low = np.zeros(n)
    mag = np.zeros(n)
    ok = np.ones(n, dtype=bool)
    for p, c in sd.coeffs.items():
        ch = float(c)
        cl = float(c - Fraction(ch))
        x = X[:, p]
        ok &= (np.abs(x) < 1e150) & ((np.abs(x) > 1e-140) | (x == 0)) & (1e-140 < abs(ch) < 1e150)
        ph, pl = _two_prod(x, ch)
        highs.append(ph)
        low = low + (pl + cl * x)
        mag = mag + np.abs(ph)
    c0h = float(sd.const)
    c0l = float(sd.const - Fraction(c0h))
    s = np.full(n, c0h)
    for h in highs:
        s, err = _two_sum(s, h)
        low = low + err
    low = low + c0l
    mag = mag + abs(c0h)
    f0, r = _two_sum(s, low)
    k = len(highs) + 2
    eb = 2.0**-95 * (k + 2) ** 2 * (2.0 * mag) + 2.0**-960
    up = np.nextafter(f0, np.inf)
    down = np.nextafter(f0, -np.inf)
    with np.errstate(invalid="ignore"):
        above = (r - eb > 0) & (r + eb < up - f0)  # e in (f0, up)
        below = (r + eb < 0) & (r - eb > down - f0)  # e in (down, f0)
    done = ok & (above | below) & np.isfinite(f0) & (np.abs(f0) < 1e300)
    val = np.where(above, up, f0) if lower else np.where(above, f0, down)
    return val, done


def _sum_ends(a: np.ndarray, k: float, strict: bool, lower: bool) -> tuple[np.ndarray, np.ndarray]:
    """`float_sets.sum_end` over arrays: the float ends of the exact sums a + k (TwoSum)."""
    s = a + k
    bv = s - a
    err = (a - (s - bv)) + (k - bv)
    if lower:
        val = np.where(err > 0, np.nextafter(s, np.inf), s)
    else:
        val = np.where(err < 0, np.nextafter(s, -np.inf), s)
    return val, np.where(err == 0, strict, False)
