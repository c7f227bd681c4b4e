"""The single incremental pass over the ordered rules that runs every analysis of one file.

State shared by the analyses lives here: the compiler, the solver session, the compiled function
(for replays, built on first use), one box per rule (interval prefilter), and each rule's guard as
SMT-LIB text (compiled once, on first use). The region where rule i decides is `when_i` and
`not when_j` for every earlier rule j that can still decide and whose box meets rule i's box (a rule
whose box is disjoint cannot hold there; a vacuous or shadowed rule is implied false by the others,
so it leaves the prefix for good). The prefix is built incrementally as the pass goes down the
rules: `live` grows by one rule at a time, and only its overlapping part enters a query.

Cheap proofs come before the solver, cheapest first (measured on the 1000-rule benchmark file:
they leave about 20 of 1000 rules to Z3):
* the boxes (tightened by the assumptions) and their float hulls, with the overlap matrix of all
  pairs computed at once: empty box = vacuous; disjoint boxes never take modes from each other;
* a rule whose guard is exactly its box and whose box contains a later rule's box catches it
  (`container`), a minimal catching set of one;
* the sample (`sampling.sample`): points where a rule certainly decides, or no rule holds;
* seeded random points of a box (`search`), the earlier exact-box rules tested all at once
  through `sampling.BoxTable`, the others by the three-valued float evaluator.
A float verdict counts only when it is certain, which makes it exact at that (rational) point.

Order of the pass: SSC108 (assumptions), then per rule SSC103, SSC102, SSC104, SSC105, then the
region where no rule holds: SSC101 / SSC106 and the `otherwise` (or fallback) SSC104 / SSC105, and
finally SSC107 for every check that stayed undecided.
"""

from __future__ import annotations

import bisect
import functools
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

import numpy as np
import z3

from numerla_dsl.analysis import bounds, sampling
from numerla_dsl.interpreter import holds
from numerla_dsl.analysis.session import Inconclusive, Session
from numerla_dsl.analysis.smt import SymbolicCompiler
from numerla_dsl.deadline import DeadlineExceeded
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.ir import And, EnumVar, Pred, RulesetIR, SymbolicChoice

RuleStatus = Literal["live", "vacuous", "shadowed"]


@dataclass
class Pass:
    ir: RulesetIR
    compiler: SymbolicCompiler
    session: Session
    ruleset: object  # numerla_dsl.compiled.Ruleset for replays; None until `compiled()` builds it
    space: bounds.Box
    members: dict[str, list[str]]
    boxes: list[bounds.Box] = field(default_factory=list)
    exact: list[bool] = field(default_factory=list)  # rule i's guard is exactly its box
    status: list[RuleStatus] = field(default_factory=list)
    live: list[int] = field(default_factory=list)  # earlier rules that may decide, in order
    choice_names: dict[str, list[str]] | None = None  # symbolic controls' choices
    _probes: dict[int, tuple[str, bool]] = field(default_factory=dict)  # (answer, earlier rules checked)
    vacuity: dict[int, bool] = field(default_factory=dict)  # rule -> vacuous, where SSC103 decided it
    catchers: dict[int, list[int]] = field(default_factory=dict)  # shadowed rule -> SSC102's catching set
    sample: sampling.Sample | None = None
    atoms: dict = field(default_factory=dict)  # comparisons planned for float evaluation (sampling)
    # The searches' random points: one seeded generator, drawn in the pass's fixed order, so the
    # analysis is deterministic (a generator per search cost more than the search's arithmetic).
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    _when: dict[tuple[int, bool, Fraction], str] = field(default_factory=dict)
    _prefix: dict[int, tuple[int, list[int]]] = field(default_factory=dict)
    # covered_by[j]: the first later live rule whose guard implies rule j's (`implication`), or the
    # rule count: from that rule on, `not when_j` adds nothing to a prefix (the later one's implies it)
    covered_by: np.ndarray | None = None
    reduce_prefix: bool = True  # False: every earlier live rule stays in the prefixes, every trap is a query (the reference)
    current: int | None = None  # the rule being checked (None: `otherwise` and the gap)
    _literals: dict[int, z3.BoolRef] = field(default_factory=dict)
    _conjunctions: dict[int, object] = field(default_factory=dict)
    _overlap: np.ndarray | None = None  # [i, j]: the boxes of rules i and j meet
    _overlap_row: tuple = (-1, None)  # beyond `_OVERLAP_MATRIX_MAX` rules: the last row computed
    _live_mask: np.ndarray | None = None  # rule j is in `live` (the first `_live_marked` entries)
    _live_marked: int = 0
    _open: np.ndarray | None = None  # [j]: rule j is live and no later live rule covers it (yet)
    reach: dict[str, bounds.Box] = field(default_factory=dict)  # requirement -> where it can break
    empty_preds: dict[tuple, Pred] = field(default_factory=dict)  # allowed set -> "it is empty"
    allow_reach: dict[tuple, bool] = field(default_factory=dict)  # (requirement, set) -> can break it
    control_sets: dict[tuple, Pred] = field(default_factory=dict)  # (control, values) -> "in values"
    box_table: sampling.BoxTable | None = None  # the exact-box rules as float thresholds
    trap_sets: list | None = None  # (v2, SSC110) each rule's fixed allowed set, or None
    traps: dict = field(default_factory=dict)  # (v2, SSC110) (line of j, line of i) -> (diagnostic, names)
    # The boxes as float arrays, rounded outwards, for a vectorised overlap test.
    _lo: np.ndarray | None = None
    _hi: np.ndarray | None = None
    _enum: np.ndarray | None = None
    _cols: tuple | None = None  # _lo, _hi, _enum transposed (`_overlap_rows`)

    @functools.cached_property
    def twins(self) -> list[int | None]:
        """Each rule's first earlier rule with the same guard (`same_guard`), or None; all None in
        the reference pass, which derives every verdict afresh."""
        if not self.reduce_prefix:
            return [None] * len(self.ir.rules)
        from numerla_dsl.analysis.same_guard import earlier_twins

        return earlier_twins(self.ir.rules)

    @functools.cached_property
    def grid(self):
        """The boxes on the exact grid of their bounds (`box_cover.Grid`), built on first use after
        `build_boxes`; None when an enumeration is too large for a member mask."""
        from numerla_dsl.analysis.box_cover import Grid

        return Grid.of(self.boxes, self.ir.mode)

    @functools.cached_property
    def dimension_members(self) -> dict[str, list[str]]:
        """The members of every enumerated dimension a box can have: mode enumerations and symbolic
        controls (requirement checks lift controls to variables)."""
        return {**self.members, **(self.choice_names or {})}

    @property
    def path(self) -> str | None:
        return self.ir.source_path

    # --- the region where a rule decides ---------------------------------------------------------

    def when_text(self, i: int, positive: bool = True, margin: Fraction = Fraction(0)) -> str:
        """Rule i's guard (or its negation) as SMT-LIB text, compiled once per margin."""
        key = (i, positive, margin)
        text = self._when.get(key)
        if text is None:
            text = self._when[key] = self.compiler.pred(self.ir.rules[i].when, positive, margin)
        return text

    def fails_literal(self, j: int) -> z3.BoolRef:
        """The assumption literal of `not when_j`, built once per rule (z3.Bool costs ~40 us)."""
        lit = self._literals.get(j)
        if lit is None:
            lit = self._literals[j] = self.session.literal(f"fails!{j}")
        return lit

    def container(self, i: int, candidates: list[int]) -> int | None:
        """The first candidate whose guard is exactly its box and whose box contains rule i's box:
        that rule holds wherever rule i does (a float test on the outward-rounded hulls first, then
        the exact one)."""
        if not candidates:
            return None
        idx = np.asarray([j for j in candidates if self.exact[j]], dtype=np.int64)
        for j in idx[self._hull_contains(idx, i)]:
            if self.boxes[i].within(self.boxes[int(j)]):
                return int(j)
        return None

    def implied(self, i: int, candidates: list[int]) -> int | None:
        """The first candidate whose guard rule i's guard implies (`implication`, exact and
        syntactic): it holds wherever rule i does (a rule repeated further down, or narrowed). Only
        candidates whose float hull contains rule i's are tried (a prefilter: it can miss one)."""
        from numerla_dsl.analysis.implication import implies, implies_conj

        idx = np.asarray(candidates, dtype=np.int64)
        for j in idx[self._hull_contains(idx, i)].tolist():
            mine, theirs = self._conjunction(i), self._conjunction(j)
            if (implies_conj(mine, theirs) if mine is not None and theirs is not None
                    else implies(self.ir.rules[i].when, self.ir.rules[j].when)):
                return j
        return None

    def _hull_within(self, idx: np.ndarray, i: int) -> np.ndarray:
        """(len(idx),) bool: the float hull of rule idx[k]'s box lies inside rule i's."""
        ok = np.all(self._lo[idx] >= self._lo[i], axis=1) & np.all(self._hi[idx] <= self._hi[i], axis=1)
        if self._enum.shape[1]:
            ok &= np.all((self._enum[idx] & ~self._enum[i]) == 0, axis=1)
        return ok

    def _hull_contains(self, idx: np.ndarray, i: int) -> np.ndarray:
        """(len(idx),) bool: the float hull of rule idx[k]'s box contains rule i's."""
        if not idx.size:
            return np.zeros(0, bool)
        ok = np.all(self._lo[idx] <= self._lo[i], axis=1) & np.all(self._hi[idx] >= self._hi[i], axis=1)
        if self._enum is not None and self._enum.shape[1]:
            ok &= np.all((self._enum[i] & ~self._enum[idx]) == 0, axis=1)
        return ok

    def prefix(self, i: int) -> list[int]:
        """The earlier rules that may decide, whose boxes meet rule i's, and whose guard implies no
        earlier live rule's before i (`covered_by`): `when_i and not when_j` over them is exactly
        the region where rule i decides, and they are the only rules that can take a mode of rule
        i away from it."""
        known = bisect.bisect_left(self.live, i)  # live rules before i (`live` is ascending)
        cached = self._prefix.get(i)
        if cached is None or cached[0] != known:
            if known == len(self.live) and self._open is not None:
                # rule i is at the pass's front: the candidates are the open rules (the covered
                # ones have covered_by < i), and only their boxes are compared with rule i's
                cand = np.flatnonzero(self._open[:i])
                ok = cand[self._overlaps(i)[cand]]
            else:
                mask = self._live_before(i) & self._overlaps(i)
                if self.covered_by is not None:
                    mask &= self.covered_by[:i] >= i
                ok = np.flatnonzero(mask)
            cached = self._prefix[i] = (known, ok.tolist())
        return cached[1]

    def overlapping_live(self, i: int) -> np.ndarray:
        """Every earlier rule that may decide and whose box meets rule i's (no implication
        dropped: SSC110 asks which earlier rule decides where rule i holds, not the region), as
        an index array (a Python list of them per rule made the pass quadratic)."""
        return np.flatnonzero(self._live_before(i) & self._overlaps(i))

    def _live_before(self, i: int) -> np.ndarray:
        if self._live_mask is None or len(self._live_mask) != len(self.boxes):
            self._live_mask, self._live_marked = np.zeros(len(self.boxes), bool), 0
        if self._live_marked < len(self.live):  # `live` only grows at its end
            self._live_mask[self.live[self._live_marked:]] = True
            self._live_marked = len(self.live)
        return self._live_mask[:i]

    def go_live(self, i: int) -> None:
        """Rule i may decide (it is neither vacuous nor shadowed): it joins `live`, and each rule of
        its prefix whose guard implies rule i's leaves every later prefix (`covered_by`). The
        candidates are rule i's own prefix, so the cost is that of rule i's own queries."""
        candidates = self.prefix(i)
        self.live.append(i)
        n = len(self.ir.rules)
        if self._open is None:
            self._open = np.zeros(n, bool)
        self._open[i] = True
        if not self.reduce_prefix:
            return
        from numerla_dsl.analysis.implication import implies, implies_conj

        if self.covered_by is None:
            self.covered_by = np.full(n, n, dtype=np.int64)
        if not candidates:
            return
        # If when_j implies when_i, propagating j's tighter atoms gives a box inside rule i's: a
        # float test on the outward-rounded hulls (rounding is monotone) keeps only those j.
        idx = np.asarray(candidates, dtype=np.int64)
        ok = self._hull_within(idx, i)
        mine = self._conjunction(i)
        for j in idx[ok].tolist():
            if self.exact[i] and self.boxes[j].within(self.boxes[i]):
                self.covered_by[j] = i  # i's guard is exactly its box, and j's box lies inside it
                self._open[j] = False
                continue
            theirs = self._conjunction(j)
            if (implies_conj(theirs, mine) if mine is not None and theirs is not None
                    else implies(self.ir.rules[j].when, self.ir.rules[i].when)):
                self.covered_by[j] = i
                self._open[j] = False

    def _conjunction(self, i: int):
        """Rule i's guard indexed for `implication.implies_conj` (None: not a conjunction of atoms)."""
        from numerla_dsl.analysis.implication import Conjunction

        if i not in self._conjunctions:
            self._conjunctions[i] = Conjunction.of(self.ir.rules[i].when)
        return self._conjunctions[i]

    def frontier(self) -> list[int]:
        """The live rules that no later live rule covers: `not when_j` over them is "no rule
        holds" (after the pass)."""
        if self.covered_by is None:
            return list(self.live)
        n = len(self.ir.rules)
        return [j for j in self.live if self.covered_by[j] == n]

    _OVERLAP_MATRIX_MAX = 4000  # rules; beyond, the overlap rows are computed one rule at a time

    def _overlaps(self, i: int) -> np.ndarray:
        """(i,) bool: the boxes of rules 0..i-1 meet rule i's (conservatively: closed float hulls).
        For files up to `_OVERLAP_MATRIX_MAX` rules the whole matrix is computed at once on the
        first call (a few array operations instead of three per rule)."""
        if len(self.boxes) > self._OVERLAP_MATRIX_MAX:
            if self._overlap_row[0] != i:  # the checks of one rule ask for its row several times
                self._overlap_row = (i, self._overlap_rows(slice(i, i + 1), i)[0])
            return self._overlap_row[1]
        return self.overlap_matrix()[i, :i]

    def overlap_matrix(self) -> np.ndarray | None:
        """[i, j]: the boxes of rules i and j meet (None for files beyond `_OVERLAP_MATRIX_MAX`)."""
        n = len(self.boxes)
        if n > self._OVERLAP_MATRIX_MAX:
            return None
        if self._overlap is None:
            self._overlap = self._overlap_rows(slice(0, n), n)
        return self._overlap

    def overlap_row(self, i: int) -> np.ndarray:
        """(n,) bool: the boxes of every rule that meet rule i's (row i of `overlap_matrix`)."""
        return self._overlap_rows(slice(i, i + 1), len(self.boxes))[0]

    def _columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per dimension, the bounds of all rules contiguous (a strided column costs more)."""
        if self._cols is None:
            self._cols = (np.ascontiguousarray(self._lo.T), np.ascontiguousarray(self._hi.T),
                          np.ascontiguousarray(self._enum.T))
        return self._cols

    def hulls_meeting(self, lo: np.ndarray, hi: np.ndarray, enum: np.ndarray, upto: int | None = None) -> np.ndarray:
        """(upto,) bool: the float hulls of rules j < upto (all by default) meet the float box
        `lo`, `hi` with member masks `enum`, every dimension in one comparison."""
        upto = len(self.boxes) if upto is None else upto
        lo_t, hi_t, enum_t = self._columns()
        meet = lo_t[:, :upto] <= hi[:, None]
        meet &= hi_t[:, :upto] >= lo[:, None]
        ok = np.logical_and.reduce(meet, axis=0) if meet.shape[0] else np.ones(upto, bool)
        if self._enum.shape[1]:
            ok &= np.logical_and.reduce((enum_t[:, :upto] & enum[:, None]) != 0, axis=0)
        return ok

    def _overlap_rows(self, rows: slice, upto: int) -> np.ndarray:
        """[r, j] for the rules r in `rows` and j < upto: their boxes meet (one 2-D comparison per
        dimension: a reduction over a short last axis costs several times more)."""
        lo, hi = self._lo[rows], self._hi[rows]
        if lo.shape[0] == 1:  # one row (files beyond the matrix)
            return self.hulls_meeting(lo[0], hi[0], self._enum[rows][0], upto)[None, :]
        lo_t, hi_t, enum_t = self._columns()
        ok = np.ones((lo.shape[0], upto), bool)
        for k in range(lo.shape[1]):
            ok &= lo_t[None, k, :upto] <= hi[:, k, None]
            ok &= hi_t[None, k, :upto] >= lo[:, k, None]
        for k in range(self._enum.shape[1]):
            ok &= (enum_t[None, k, :upto] & self._enum[rows][:, k, None]) != 0
        return ok

    def model_point(self, model: z3.ModelRef) -> dict | None:
        """The mode of a model as an exact point, or None if some value is no rational (an algebraic
        number of a nonlinear file, or a value Z3 does not give): a lazily grown prefix may only
        trust a point that is exactly the model's."""
        point: dict = {}
        c = self.compiler
        try:
            for v in self.ir.mode:
                val = model.eval(c._const(v.name, "Int" if isinstance(v, EnumVar) else "Real"), model_completion=True)
                if z3.is_int_value(val):
                    q = Fraction(val.as_long())
                elif z3.is_rational_value(val):
                    q = Fraction(val.numerator_as_long(), val.denominator_as_long())
                else:
                    return None
                if isinstance(v, EnumVar):
                    if q.denominator != 1 or not 0 <= q < len(v.members):
                        return None
                    point[v.name] = v.members[int(q)]
                else:
                    point[v.name] = q
        except z3.Z3Exception:
            return None
        return point

    def holding_at(self, point: dict, candidates: list[int]) -> list[int] | None:
        """The candidates whose guard holds exactly at `point` (a mode satisfying the assumptions),
        their float hulls tested first (a guard can only hold inside its box); None if a guard
        cannot be evaluated there."""
        if not candidates:
            return []
        idx = np.asarray(candidates, dtype=np.int64)
        reals = [v.name for v in self.ir.mode if not isinstance(v, EnumVar)]
        if reals:
            x = np.array([float(point[n]) for n in reals])
            ok = np.all(self._lo[idx] <= x, axis=1) & np.all(self._hi[idx] >= x, axis=1)
        else:
            ok = np.ones(len(idx), bool)
        enums = [v for v in self.ir.mode if isinstance(v, EnumVar)]
        for k, v in enumerate(enums):
            if len(v.members) <= 62:
                ok &= (self._enum[idx, k] >> v.members.index(point[v.name])) & 1 == 1
        try:
            return [j for j in idx[ok].tolist() if holds(self.ir.rules[j].when, point)]
        except (ValueError, KeyError, TypeError, ZeroDivisionError):
            return None

    def region(self, i: int | None) -> "DecidesRegion":
        """Where rule i decides (None: where no rule holds), for `Session.find` to grow lazily."""
        return DecidesRegion(self, i)

    def decides(self, i: int) -> list[str]:
        """Formulas for "rule i decides"."""
        return [self.when_text(i), *(self.when_text(j, False) for j in self.prefix(i))]

    def decides_region(self, i: int, margin: Fraction) -> list[str]:
        """The same region strengthened by `margin` (for interior witnesses), with the assumptions."""
        if margin == 0:
            return self.decides(i)
        out = self.assumes_text(margin)
        out.append(self.when_text(i, True, margin))
        out += [self.when_text(j, False, margin) for j in self.prefix(i)]
        return out

    def assumes_text(self, margin: Fraction) -> list[str]:
        """The ranges and assumptions strengthened by `margin` (they are already asserted exactly)."""
        if margin == 0:
            return []
        return self.compiler.ranges(margin) + [self.compiler.pred(a.pred, True, margin) for a in self.ir.assumes]

    def none_holds(self) -> list[str]:
        """Formulas for "no rule holds" (where `otherwise` or the fallback decides)."""
        return [self.when_text(j, False) for j in self.frontier()]

    def none_holds_region(self, margin: Fraction) -> list[str]:
        return self.assumes_text(margin) + [self.when_text(j, False, margin) for j in self.frontier()]

    # --- a cheap witness: a point of the rule's box -------------------------------------------

    # A "holds" probe evaluates the prefix too when it has at most this many guards outside the
    # box table: each costs an evaluation on the points where rule i holds, less than a second
    # search (crosswalk's rules, mostly caught by `implied` later, meet 5-50 earlier ones).
    _PROBE_PREFIX = 2

    def probe(self, i: int, want: Literal["holds", "decides"] = "decides") -> Literal["decides", "holds", "neither"]:
        """Does rule i certainly decide at a sample point (`sampling`), or else at a random point of
        its box (`search`)? Does it at least hold at one of those points?

        "decides" proves rule i is neither vacuous nor shadowed, "holds" that it is not vacuous, without
        a solver call; "neither" proves nothing. With `want="holds"` the earlier rules are evaluated
        only when at most `_PROBE_PREFIX` of them are guards outside the box table: then the one
        search answers the later "decides" too (nested slabs: one search per rule instead of two),
        else the answer is "holds" even where the rule might also decide. Cached per rule.
        """
        known = self._probes.get(i)
        if known is not None and (known[1] or want == "holds"):
            return known[0]
        if known is None and self.sample is not None and self.sample.decides_somewhere(i):
            known = self._probes[i] = ("decides", True)
            return known[0]
        if want == "holds" and sum(not self.box_table.listed[j] for j in self.prefix(i)) > self._PROBE_PREFIX:
            point = self.search(i, [], self.boxes[i], prefix=False, answer_only=True)
            known = ("holds", False) if point is not None else ("neither", True)
            self._probes[i] = known
            return known[0]
        holding: list = []
        point = self.search(i, [], self.boxes[i], partial=holding, answer_only=True)
        known = ("decides" if point is not None else "holds" if holding or known else "neither", True)
        self._probes[i] = known
        return known[0]

    def find_point(
        self,
        i: int | None,
        extra: Pred,
        box: bounds.Box,
        choices: dict[str, list] | None = None,
        narrowed: bounds.Box | None = None,
    ) -> dict | None:
        """An exact point where rule i decides (None: no rule holds) and `extra` holds, or None.

        Tries the sample points where rule i decides, then random points of `extra`'s propagated box
        (`search`; `narrowed` if the caller has it); dimensions listed in `choices` (discrete numeric
        controls) take their values. A cheap witness search: None proves nothing, the solver is asked
        next.
        """
        narrowed = bounds.pred_box(extra, box) if narrowed is None else narrowed
        if narrowed.is_empty():
            return None
        # First the sample points where the decider is already certain (no prefix to evaluate): each
        # repeated with random values of the controls (a box of mode and controls, vectorised).
        if self.sample is not None:
            rows = self.sample.rows_of(-2 if i is None else i)[:8]
            if rows.size:
                reps = 8
                fixed = {n: np.repeat(self.sample.X[rows, k], reps) for k, n in enumerate(self.sample.reals)}
                fixed.update({n: np.repeat(self.sample.E[rows, k], reps) for k, n in enumerate(self.sample.enums)})
                point = sampling.search(narrowed, [extra], [], self.dimension_members,
                                        choices, count=rows.size * reps, rng=self.rng,
                                        atoms=self.atoms, fixed=fixed)
                if point is not None:
                    return point
        return self.search(i, [extra], narrowed, choices)

    def search(self, i: int | None, extra: list[Pred], box: bounds.Box,
               choices: dict[str, list] | None = None, partial: list | None = None,
               prefix: bool = True, answer_only: bool = False) -> dict | None:
        """A seeded random point of `box` (vectorised, `sampling.search`) where the assumptions and
        `extra` certainly hold and rule i certainly decides (None: no rule holds), or None. With
        `prefix` False, rule i need only hold there; `answer_only`: see `sampling.search`."""
        if i is None:
            true, earlier = [a.pred for a in self.ir.assumes], self.frontier()
        else:
            true = [a.pred for a in self.ir.assumes] + [self.ir.rules[i].when]
            earlier = self.prefix(i) if prefix else []
        boxed = [j for j in earlier if self.box_table.listed[j]]
        false = [self.ir.rules[j].when for j in earlier if not self.box_table.listed[j]]

        def any_holds(reals: list[str], enums: list[str], X: np.ndarray, E: np.ndarray) -> np.ndarray:
            return self.box_rules_hold(boxed, reals, enums, X, E)

        return sampling.search(box, true + extra, false, self.dimension_members,
                               choices, rng=self.rng, atoms=self.atoms,
                               partial=partial, excluded=any_holds if boxed else None,
                               answer_only=answer_only)

    def box_rules_hold(self, rules: list[int], reals: list[str], enums: list[str], X: np.ndarray,
                       E: np.ndarray) -> np.ndarray:
        """(K,) bool: at each point (columns named by `reals`, `enums`), some of `rules` (all in
        the box table, `sampling.BoxTable`) holds: many guards against many points in a few array
        operations instead of one predicate walk per guard."""
        Xm = X[:, [reals.index(v) for v in self._box_reals]]
        Em = E[:, [enums.index(v) for v in self._box_enums]]
        return self.box_table.holds(rules, Xm, Em).any(axis=0)

    def decides_at(self, i: int | None, point: dict) -> bool:
        """Exactly: the assumptions hold at the point and rule i decides there (None: no rule holds)."""
        if not all(holds(a.pred, point) for a in self.ir.assumes):
            return False
        if i is None:
            return not any(holds(self.ir.rules[j].when, point) for j in self.live)
        return holds(self.ir.rules[i].when, point) and not any(
            holds(self.ir.rules[j].when, point) for j in self.prefix(i)
        )

    def compiled(self):
        """The compiled SSC function for the replays, built lazily (`Ruleset(lazy=True)`): a chunk
        of rules is compiled when a replay's decision first reaches it, and a rule's moving bounds
        when it first decides, so replays that stop early in the file do not pay for all of it."""
        if self.ruleset is None:
            from numerla_dsl.compiled import Ruleset

            self.ruleset = Ruleset.from_ir(self.ir, lazy=True)
        return self.ruleset

    # --- boxes --------------------------------------------------------------------------------

    def build_boxes(self, assumed: bounds.Box, deadline: float | None = None) -> bool:
        """One box per rule: its guard propagated over the assumed box, then the assumptions
        propagated again inside it (an assumption like `light == unseen => d_ped == -1` empties
        the box of a rule on `light == unseen and d_ped > 0`, which is then vacuous without the
        solver). Each box over-approximates the assumed modes where the rule holds; for a rule whose
        guard is exactly its box (`exact`), a mode satisfying the assumptions is in the box iff the
        guard holds there. False (nothing built) when the `deadline` (`time.monotonic()`) passed."""
        assume = And.trusted(args=[a.pred for a in self.ir.assumes]) if self.ir.assumes else None
        self.boxes = []
        twins = self.twins
        for k, r in enumerate(self.ir.rules):
            if deadline is not None and k % 64 == 0 and time.monotonic() > deadline:
                return False
            if twins[k] is not None:  # the same guard as an earlier rule: the same box
                self.boxes.append(self.boxes[twins[k]])
                continue
            b = bounds.pred_box(r.when, assumed)
            self.boxes.append(b if assume is None or b.is_empty() else bounds.pred_box(assume, b))
        if assume is not None:
            assumed = bounds.pred_box(assume, assumed)
        self.exact = []
        for r, t in zip(self.ir.rules, twins):
            self.exact.append(bounds.is_exact(r.when) if t is None else self.exact[t])
        reals = [v.name for v in self.ir.mode if not isinstance(v, EnumVar)]
        enums = [v for v in self.ir.mode if isinstance(v, EnumVar)]
        rows = [self._float_row(b, reals, enums) for b in [*self.boxes, assumed]]
        lo, hi, enum = (np.array([r[k] for r in rows]) for k in range(3))
        n_enums = sum(1 for v in self.ir.mode if isinstance(v, EnumVar))
        enum = enum.reshape(len(rows), n_enums).astype(np.int64)
        self._lo, self._hi, self._enum = lo[:-1], hi[:-1], enum[:-1]
        self._cols = None
        self._assumed = (lo[-1], hi[-1], enum[-1])
        self._build_box_table()
        return True

    def _build_box_table(self) -> None:
        """Exact float thresholds of the rules whose guard is exactly their box (`sampling.BoxTable`)."""
        from numerla_dsl.compiled import float_threshold

        self._box_reals = [v.name for v in self.ir.mode if not isinstance(v, EnumVar)]
        self._box_enums = [v.name for v in self.ir.mode if isinstance(v, EnumVar)]
        small = all(len(v.members) <= 62 for v in self.ir.mode if isinstance(v, EnumVar))
        n, d = len(self.boxes), len(self._box_reals)
        lo, hi = np.full((n, d), np.inf), np.full((n, d), -np.inf)
        lo_ge, hi_le = np.ones((n, d), bool), np.ones((n, d), bool)
        listed = [False] * n
        for j, b in enumerate(self.boxes):
            if not (self.exact[j] and small) or b.is_empty():
                continue
            ths = []
            for name in self._box_reals:
                a, a_open, z, z_open = b.reals[name]
                ths.append((float_threshold(a, ">" if a_open else ">="), float_threshold(z, "<" if z_open else "<=")))
            if any(isinstance(t, bool) for pair in ths for t in pair):
                continue  # a bound beyond the float range: evaluated as a predicate instead
            for k, ((lop, lof), (hop, hif)) in enumerate(ths):
                lo[j, k], lo_ge[j, k], hi[j, k], hi_le[j, k] = lof, lop == ">=", hif, hop == "<="
            listed[j] = True
        self.box_table = sampling.BoxTable(lo, lo_ge, hi, hi_le, self._enum.reshape(n, len(self._box_enums)), listed)

    @staticmethod
    def _float_row(b: bounds.Box, reals: list[str], enums: list[EnumVar]) -> tuple[list[float], list[float], list[int]]:
        """A box as float bounds rounded outwards and enumeration bit masks (an empty box: +inf /
        -inf, which never overlaps anything)."""
        if b.is_empty():
            return [np.inf] * len(reals), [-np.inf] * len(reals), [0] * len(enums)
        lo = [math.nextafter(float(b.reals[n][0]), -math.inf) for n in reals]
        hi = [math.nextafter(float(b.reals[n][2]), math.inf) for n in reals]
        # a member bit mask per enumeration; every bit set (no filtering) for huge enumerations
        bits = [-1 if len(v.members) > 62 else
                sum(1 << m for m, name in enumerate(v.members) if name in b.enums[v.name]) for v in enums]
        return lo, hi, bits

    def may_hold_everywhere(self, candidates: list[int]) -> list[int]:
        """The candidates whose boxes contain the assumed box: the only ones whose guard can hold on
        the whole space (a float test on the outward-rounded hulls)."""
        if not candidates:
            return []
        idx = np.asarray(candidates)
        a_lo, a_hi, a_enum = self._assumed
        ok = np.all(self._lo[idx] <= a_lo, axis=1) & np.all(self._hi[idx] >= a_hi, axis=1)
        if self._enum.shape[1]:
            ok &= np.all((a_enum & ~self._enum[idx]) == 0, axis=1)
        return [int(j) for j in idx[ok]]


@dataclass(frozen=True)
class DecidesRegion:
    """The region where rule i decides (None: where no rule holds), and `extra` formulas, as
    `Session.find` takes it (`session.LazyRegion`): `base` without the earlier rules, `prefix`
    (the earlier rules, or the frontier), their negations, and which of them hold at a model.
    Called with a margin it is the whole region (`Pass.decides_region`, `none_holds_region`)."""

    p: Pass
    i: int | None
    extra: tuple = ()  # callables margin -> formulas

    def plus(self, extra) -> "DecidesRegion":
        return DecidesRegion(self.p, self.i, (*self.extra, extra))

    @property
    def prefix(self) -> list[int]:
        return self.p.prefix(self.i) if self.i is not None else self.p.frontier()

    def base(self, margin: Fraction) -> list[str]:
        out = self.p.assumes_text(margin)
        if self.i is not None:
            out.append(self.p.when_text(self.i, True, margin))
        for f in self.extra:
            out += f(margin)
        return out

    def negation(self, j: int, margin: Fraction) -> str:
        return self.p.when_text(j, False, margin)

    def holding(self, model: z3.ModelRef, candidates: list[int]) -> list[int] | None:
        point = self.p.model_point(model)
        return None if point is None else self.p.holding_at(point, candidates)

    def __call__(self, margin: Fraction) -> list[str]:
        return [*self.base(margin), *(self.negation(j, margin) for j in self.prefix)]


def new_pass(ir: RulesetIR, ruleset: object, timeout: float, reduce_prefix: bool = True) -> Pass:
    compiler = SymbolicCompiler(ir)
    literals = [f"fails!{j}" for j in range(len(ir.rules))] + [f"assume!{k}" for k in range(len(ir.assumes))]
    session = Session(compiler, timeout, literals)
    members = {v.name: list(v.members) for v in ir.mode if isinstance(v, EnumVar)}
    choice_names = {c.name: list(c.choices) for c in ir.controls if isinstance(c, SymbolicChoice)}
    return Pass(ir, compiler, session, ruleset, bounds.space_box(ir), members, choice_names=choice_names,
                reduce_prefix=reduce_prefix)


def run(ir: RulesetIR, timeout: float, reduce_prefix: bool = True) -> list[Diagnostic]:
    """Every analysis of one ruleset, in one pass. Never raises on a well-formed IR.

    `reduce_prefix=False` keeps every earlier live rule in the prefixes (no `implication`) and
    asks the solver every SSC110 query (no sampled witnesses): the straightforward pass, the
    reference the differential tests compare the verdicts with.

    A `deadline.DeadlineExceeded` (the compiled function for a witness replay was not built before
    the file's deadline) ends the pass like the solver's time-out: SSC107 for what was not checked."""
    from numerla_dsl.analysis import inconclusive

    p = new_pass(ir, None, timeout, reduce_prefix)
    out: list[Diagnostic] = []
    try:
        _checks(p, out)
    except DeadlineExceeded as e:  # building the compiled function for a replay ran out of time
        rule = p.ir.rules[p.current] if p.current is not None else None
        what = (f"every check from rule `{rule.name}` on" if rule is not None
                else "the checks of `otherwise`, the coverage and the requirements")
        p.session.inconclusive.append(Inconclusive(
            "SSC107", f"{what} ({e}, for the witness replays)", rule.name if rule else None,
            rule.span if rule else None, "timeout"))
    out += inconclusive.report(p)
    return sorted(out, key=Diagnostic.sort_key)


def _checks(p: Pass, out: list[Diagnostic]) -> None:
    """The checks of `run`, appending to `out` (`p.current`: the rule being checked)."""
    from numerla_dsl.analysis import (
        coverage_gap,
        empty_set,
        first_match_trap,
        no_mode,
        requirements,
        shadowed,
        unreachable_otherwise,
        vacuous,
    )

    ir = p.ir
    found, satisfiable = no_mode.check(p)
    out += found
    if satisfiable:
        assumed = p.space
        if ir.assumes:
            assumed = bounds.pred_box(And.trusted(args=[a.pred for a in ir.assumes]), p.space)
        p.status = ["live"] * len(ir.rules)
        # The time-out bounds the whole pass, the boxes and the sample included (`--timeout` is a
        # wall-clock limit): what is cut short is SSC107, never a pass.
        stopped = not p.build_boxes(assumed, p.session.deadline)
        if not stopped:
            matrix = p.overlap_matrix()
            p.sample = sampling.sample(ir, p.boxes, assumed, atoms=p.atoms, table=p.box_table,
                                       overlap=matrix if matrix is not None else p.overlap_row,
                                       deadline=p.session.deadline)
        for i in range(len(ir.rules)):
            if stopped or p.session.time_left() <= 0:
                rest = ir.rules[i:]
                if rest:
                    p.session.inconclusive.append(Inconclusive(
                        "SSC102", f"every check of rules `{rest[0].name}` to `{rest[-1].name}` ({len(rest)} rules)",
                        rest[0].name, rest[0].span, "timeout"))
                stopped = True
                break
            p.current = i
            found = vacuous.check(p, i)
            if found is None:
                found = shadowed.check(p, i)
            if found is not None:
                out += found
                continue
            p.go_live(i)
            out += empty_set.check_rule(p, i)
            out += requirements.check_rule(p, i)
            out += first_match_trap.check_rule(p, i)
        if stopped:
            return
        p.current = None
        gap = coverage_gap.check(p)
        out += gap.diagnostics
        out += unreachable_otherwise.check(p, gap)
        if gap.status != "unsat":  # unknown: still check what `otherwise` / the fallback allow
            out += empty_set.check_otherwise(p)
            out += requirements.check_rest(p)
