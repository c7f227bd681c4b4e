"""The single incremental pass over the ordered rules that runs every analysis of one file.

State shared by the analyses lives here: the compiler, the solver session, the compiled function
(for replays), one box per rule (interval prefilter), and for each rule the assumption literals
`holds_i => when_i` and `fails_i => not when_i`. The region where rule i decides is
`holds_i` plus `fails_j` for every earlier rule j that can still decide and whose box meets rule i's
box (a rule whose box is disjoint cannot hold there; a vacuous or shadowed rule is implied false by
the others, so it is dropped from the prefix). The prefix is therefore built incrementally, one pair of
literals per rule, and never re-added.

Order of the pass: SSC108 (assumptions), then per rule SSC103, SSC102, SSC104, SSC105, then the
region where no rule holds: SSC101 / SSC106 and the `otherwise` (or fallback) SSC104 / SSC105, and
finally SSC107 for every check that stayed undecided.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

import numpy as np
import z3

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.session import Session
from numerla_dsl.analysis.smt import SymbolicCompiler
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.ir import And, EnumVar, RulesetIR

RuleStatus = Literal["live", "vacuous", "shadowed"]


@dataclass
class Pass:
    ir: RulesetIR
    compiler: SymbolicCompiler
    session: Session
    ruleset: object  # numerla_dsl.compiled.Ruleset, for replays
    space: bounds.Box
    members: dict[str, list[str]]
    boxes: list[bounds.Box] = field(default_factory=list)
    holds: list[z3.BoolRef] = field(default_factory=list)
    fails: list[z3.BoolRef] = field(default_factory=list)
    status: list[RuleStatus] = field(default_factory=list)
    live: list[int] = field(default_factory=list)  # earlier rules that may decide, in order
    # The boxes as float arrays, rounded outwards, for a vectorised overlap test.
    _lo: np.ndarray | None = None
    _hi: np.ndarray | None = None
    _enum: np.ndarray | None = None

    @property
    def path(self) -> str | None:
        return self.ir.source_path

    # --- the region where a rule decides ---------------------------------------------------------

    def add_rule(self, i: int) -> None:
        """Compile rule i's guard into its two literals and its box."""
        when = self.ir.rules[i].when
        self.holds.append(self.session.literal(self.compiler.pred(when, True), "holds"))
        self.fails.append(self.session.literal(self.compiler.pred(when, False), "fails"))
        self.status.append("live")

    def overlapping(self, i: int, candidates: list[int]) -> list[int]:
        """The candidates whose box meets rule i's box (conservatively: closed float hulls)."""
        if not candidates:
            return []
        idx = np.asarray(candidates)
        ok = np.all(self._lo[idx] <= self._hi[i], axis=1) & np.all(self._hi[idx] >= self._lo[i], axis=1)
        if self._enum is not None and self._enum.shape[1]:
            ok &= np.all((self._enum[idx] & self._enum[i]) != 0, axis=1)
        return [int(j) for j in idx[ok]]

    def prefix(self, i: int) -> list[int]:
        return self.overlapping(i, [j for j in self.live if j < i])

    def decides(self, i: int) -> list[z3.BoolRef]:
        """Assumption literals for "rule i decides"."""
        return [self.holds[i], *(self.fails[j] for j in self.prefix(i))]

    def decides_region(self, i: int, margin: Fraction) -> list[z3.BoolRef]:
        """The same region as formulas strengthened by `margin` (for interior witnesses)."""
        c = self.compiler
        out = [c.pred(a.pred, True, margin) for a in self.ir.assumes]
        out.append(c.pred(self.ir.rules[i].when, True, margin))
        out += [c.pred(self.ir.rules[j].when, False, margin) for j in self.prefix(i)]
        return out

    def none_holds(self) -> list[z3.BoolRef]:
        """Assumption literals for "no rule holds" (where `otherwise` or the fallback decides)."""
        return [self.fails[j] for j in self.live]

    def none_holds_region(self, margin: Fraction) -> list[z3.BoolRef]:
        c = self.compiler
        out = [c.pred(a.pred, True, margin) for a in self.ir.assumes]
        out += [c.pred(self.ir.rules[j].when, False, margin) for j in self.live]
        return out

    # --- boxes --------------------------------------------------------------------------------

    def build_boxes(self, assumed: bounds.Box) -> None:
        self.boxes = [bounds.pred_box(r.when, assumed) for r in self.ir.rules]
        reals = [v.name for v in self.ir.mode if not isinstance(v, EnumVar)]
        enums = [v for v in self.ir.mode if isinstance(v, EnumVar)]
        n = len(self.boxes)
        lo = np.full((n, len(reals)), np.inf)
        hi = np.full((n, len(reals)), -np.inf)
        enum = np.zeros((n, len(enums)), dtype=np.int64)
        for i, b in enumerate(self.boxes):
            if b.is_empty():
                continue  # +inf / -inf never overlaps anything
            for k, name in enumerate(reals):
                a, _, z, _ = b.reals[name]
                lo[i, k] = np.nextafter(float(a), -np.inf)
                hi[i, k] = np.nextafter(float(z), np.inf)
            for k, v in enumerate(enums):
                if len(v.members) > 62:
                    enum[i, k] = -1  # every bit set: no filtering on huge enumerations
                else:
                    enum[i, k] = sum(1 << m for m, name in enumerate(v.members) if name in b.enums[v.name])
        self._lo, self._hi, self._enum = lo, hi, enum


def new_pass(ir: RulesetIR, ruleset: object, timeout: float) -> Pass:
    compiler = SymbolicCompiler(ir)
    session = Session(compiler, timeout)
    members = {v.name: list(v.members) for v in ir.mode if isinstance(v, EnumVar)}
    return Pass(ir, compiler, session, ruleset, bounds.space_box(ir), members)


def run(ir: RulesetIR, timeout: float) -> list[Diagnostic]:
    """Every analysis of one ruleset, in one pass. Never raises on a well-formed IR."""
    from numerla_dsl.analysis import (
        coverage_gap,
        empty_set,
        inconclusive,
        no_mode,
        requirements,
        shadowed,
        unreachable_otherwise,
        vacuous,
    )
    from numerla_dsl.compiled import Ruleset

    p = new_pass(ir, Ruleset.from_ir(ir), timeout)
    out: list[Diagnostic] = []
    found, satisfiable = no_mode.check(p)
    out += found
    if satisfiable:
        assumed = p.space
        if ir.assumes:
            assumed = bounds.pred_box(And(args=[a.pred for a in ir.assumes]), p.space)
        p.build_boxes(assumed)
        for i in range(len(ir.rules)):
            p.add_rule(i)
            found = vacuous.check(p, i)
            if found is None:
                found = shadowed.check(p, i)
            if found is not None:
                out += found
                continue
            p.live.append(i)
            out += empty_set.check_rule(p, i)
            out += requirements.check_rule(p, i)
        gap = coverage_gap.check(p)
        out += gap.diagnostics
        out += unreachable_otherwise.check(p, gap)
        if gap.status != "unsat":  # unknown: still check what `otherwise` / the fallback allow
            out += empty_set.check_otherwise(p)
            out += requirements.check_rest(p)
    out += inconclusive.report(p)
    return sorted(out, key=Diagnostic.sort_key)
