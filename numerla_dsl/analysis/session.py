"""One incremental Z3 solver for a whole file, with a deadline and witness search.

The solver holds the mode space, the control domains and (once known satisfiable) the assumptions at
its base level. A query pushes a scope with only the formulas it is about (a rule's guard, the
negated guards of the earlier rules whose boxes overlap it, "this set is empty", ...) and pops it.
Where a query needs an unsat core, the negated guards go in as `literal => formula` with the literals
as check assumptions, so the core names rules.

Why not one assertion set with a literal per rule for the whole file: measured on a 1000-rule file,
Z3 spends 7-10 ms per `check(assumptions)` on the full set (it propagates every assertion each time)
against 0.6-1.3 ms for a scope with the few overlapping rules; the cost per query must not grow with
the file.

Every check runs under Z3's `timeout`, at most the time left before the file's deadline plus a
slack of 2 % of the time-out (at most 0.2 s; lowered only when needed); an `unknown` answer or an
exhausted deadline is recorded as inconclusive (SSC107) and is never read as a pass. So is a Z3
error (`Z3Exception`) and a model that gives no number for a variable (`smt.ModelValueError`): a
Z3 failure is a diagnostic, never a traceback or a made-up witness.

Witnesses: a model is turned into a counterexample (floats and exact rationals) and replayed. If the
replay does not show the problem (the exact witness sits on a boundary and float rounding moves it
across), the query is retried on a strengthened formula (`SymbolicCompiler` margins 1e-9, 1e-6, 1e-3
times each atom's coefficient norm) inside push/pop, which asks the solver for an interior point.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Literal, Optional, Protocol, Sequence

import z3

from numerla_dsl.analysis.smt import ModelValueError, SymbolicCompiler
from numerla_dsl.analysis.witness import tidy
from numerla_dsl.diagnostics import Counterexample
from numerla_dsl.ir import Span

Status = Literal["sat", "unsat", "unknown"]
MARGINS = (Fraction(1, 10**9), Fraction(1, 10**6), Fraction(1, 10**3))


@dataclass
class Inconclusive:
    """A check the solver could not decide (SSC107)."""

    check: str  # the code of the check, e.g. "SSC102"
    what: str  # human text: "whether rule r is shadowed"
    rule: str | None
    span: Span | None
    reason: str  # z3's reason_unknown, or "timeout"


@dataclass
class Outcome:
    status: Status
    model: Optional[z3.ModelRef] = None
    core: list[z3.BoolRef] = field(default_factory=list)
    reason: str | None = None


@dataclass
class Witness:
    counterexample: Counterexample
    replayed: bool  # the compiled function, fed the float mode, shows the problem
    margin: Fraction  # 0 for the solver's first model, else the margin of the interior retry


@dataclass
class Stats:
    solver_checks: int = 0
    decided_by_bounds: int = 0
    retries: int = 0


class LazyRegion(Protocol):
    """A region `base(m) and not when_j(m) for j in prefix` whose prefix `find` may add lazily:
    only the rules `holding` finds true at a model (exactly) enter the query (`Pass.region`)."""

    prefix: Sequence[int]

    def __call__(self, margin: Fraction) -> list[str]: ...  # the whole region
    def base(self, margin: Fraction) -> list[str]: ...
    def negation(self, j: int, margin: Fraction) -> str: ...
    def holding(self, model: z3.ModelRef, candidates: list[int]) -> list[int] | None: ...


LAZY_MIN = 64  # a prefix this short is added whole (enums, 3000 rules: rounds on prefixes of 10-60 rules cost more than the whole)
LAZY_ROUNDS = 8  # rounds of a lazily grown prefix before the rest of it is added at once


class Session:
    """One solver for the file: the mode space, the control domains and the assumptions at the base
    level, every query in its own push/pop scope holding only the formulas it is about."""

    def __init__(self, compiler: SymbolicCompiler, timeout: float, literals: Sequence[str] = ()):
        self.compiler = compiler
        self.ctx = compiler.ctx
        self.solver = z3.Solver(ctx=self.ctx)
        # Declared once at the base level (the solver keeps what a script declared; a pop would not).
        script = compiler.declarations + "".join(f"(declare-const |{n}| Bool)" for n in literals)
        self.solver.from_string(script + _asserts([*compiler.domain, *compiler.control_domain]))
        # Each formula's text is parsed once (`_terms`) and its term asserted directly in every scope
        # that holds it: a rule's negated guard enters the queries of many later rules, and Z3's
        # parser (about 6 MB/s) parsing the same prefix again for each query made the pass quadratic
        # on dense files (random, 3000 rules: 41 MB of text, 7 of 21 s). One parser context keeps
        # the declarations: `parse_smt2_string` builds a new one per call (0.17 ms, against 0.03).
        self._parsed: dict[str, z3.BoolRef] = {}
        self._parser = z3.ParserContext(self.ctx)
        self._parser.from_string(script)
        self.timeout = timeout
        self.deadline = time.monotonic() + timeout
        self._z3_timeout: float | None = None  # the timeout (s) last given to Z3
        self._slack = min(0.2, 0.02 * timeout)  # how far past the deadline a check may run
        self.inconclusive: list[Inconclusive] = []
        self.stats = Stats()

    def literal(self, name: str) -> z3.BoolRef:
        """The assumption literal `name` (declared at construction)."""
        return z3.Bool(name, self.ctx)

    def add(self, formulas: Sequence[str]) -> None:
        """Assert for good, at the base level (the assumptions, once they are known satisfiable)."""
        self._assert(formulas)

    @contextmanager
    def scope(self, formulas: Sequence[str]) -> Iterator[None]:
        self.solver.push()
        try:
            self._assert(formulas)
            yield
        finally:
            self.solver.pop()

    def extend(self, formulas: Sequence[str]) -> None:
        """Assert more formulas in the current scope (a lazily grown prefix, `Pass.holding_at`)."""
        self._assert(formulas)

    def _assert(self, formulas: Sequence[str]) -> None:
        ref, solver = self.ctx.ref(), self.solver.solver
        for term in self._terms(formulas):
            z3.Z3_solver_assert(ref, solver, term.as_ast())

    def _terms(self, formulas: Sequence[str]) -> list[z3.BoolRef]:
        """The Z3 term of each formula, the ones not seen before parsed in one batch."""
        parsed = self._parsed
        missing = list(dict.fromkeys(f for f in formulas if f not in parsed))
        if missing:
            terms = self._parser.from_string(_asserts(missing))
            if len(terms) != len(missing):  # (an assertion Z3 split or dropped: parse them one by one)
                for f in missing:
                    one = self._parser.from_string(_asserts([f]))
                    parsed[f] = one[0] if len(one) == 1 else z3.And([one[k] for k in range(len(one))] or [z3.BoolVal(True, self.ctx)])
            else:
                for f, t in zip(missing, terms):
                    parsed[f] = t
        return [parsed[f] for f in formulas]

    def time_left(self) -> float:
        return self.deadline - time.monotonic()

    def check(
        self,
        assumptions: Sequence[z3.BoolRef] = (),
        *,
        check: str,
        what: str,
        rule: str | None = None,
        span: Span | None = None,
        want_core: bool = False,
        want_model: bool = False,
    ) -> Outcome:
        """Check what is asserted (in the current scope) under `assumptions`, within the deadline."""
        left = self.time_left()
        if left <= 0:
            self.inconclusive.append(Inconclusive(check, what, rule, span, "timeout"))
            return Outcome("unknown", reason="timeout")
        if self._z3_timeout is None or self._z3_timeout > left + self._slack:
            # Setting a parameter costs more than a small check (it reconfigures the solver: 1 of
            # 3 s of the SSC102 checks on enums, 3000 rules), so the timeout is only lowered when
            # it would let a check run more than `_slack` past the deadline.
            self.solver.set("timeout", max(1, int(left * 1000)))
            self._z3_timeout = left
        self.stats.solver_checks += 1
        try:
            result = self.solver.check(*assumptions)
            if result == z3.sat:  # fetching a model costs about as much as a check: only when asked
                return Outcome("sat", model=self.solver.model() if want_model else None)
            if result == z3.unsat:
                return Outcome("unsat", core=list(self.solver.unsat_core()) if want_core else [])
            reason = self.solver.reason_unknown() or "unknown"
        except z3.Z3Exception as e:  # a Z3 error is an undecided check (SSC107), never a crash
            reason = f"Z3 error: {e}"
            self.inconclusive.append(Inconclusive(check, what, rule, span, reason))
            return Outcome("unknown", reason=reason)
        if self.time_left() <= 0 or "timeout" in reason or "canceled" in reason:
            reason = "timeout"
        self.inconclusive.append(Inconclusive(check, what, rule, span, reason))
        return Outcome("unknown", reason=reason)

    def query(self, formulas: Sequence[str], **kw) -> Outcome:
        """`check` of `formulas` in a scope of their own."""
        if self.time_left() <= 0:
            return self.check(**kw)  # records the time-out without parsing anything
        with self.scope(formulas):
            return self.check(**kw)

    def minimal_core(
        self,
        fixed: Sequence[z3.BoolRef],
        core: Sequence[z3.BoolRef],
        *,
        check: str,
        what: str,
        rule: str | None,
        span: Span | None,
    ) -> list[z3.BoolRef]:
        """Shrink an unsat core (deletion: drop a literal whenever the rest stays unsat) to a minimal
        one. Call inside the scope that holds the literals' formulas."""
        keep = list(core)
        i = 0
        while i < len(keep):
            trial = keep[:i] + keep[i + 1 :]
            out = self.check([*fixed, *trial], check=check, what=what, rule=rule, span=span, want_core=True)
            if out.status == "unsat":
                smaller = {c.get_id() for c in out.core}
                keep = [c for c in trial if c.get_id() in smaller]
                continue  # the same index now holds the next literal
            if out.status == "unknown":
                self.inconclusive.pop()  # the core found so far stays valid, only possibly not minimal
                return keep
            i += 1
        return keep

    # --- witnesses ------------------------------------------------------------------------------

    def find(
        self,
        region: Callable[[Fraction], list[str]],
        build: Callable[[z3.ModelRef], Counterexample],
        shows: Callable[[Counterexample], bool],
        *,
        check: str,
        what: str,
        rule: str | None,
        span: Span | None,
    ) -> tuple[Status, Witness | None]:
        """Is `region(0)` satisfiable, and a replayed witness if so.

        The interior region `region(MARGINS[0])` is asked first: a simplex model sits on a vertex of the
        region, i.e. on rule boundaries, where the float rounding of a decimal constant flips the
        replay; an interior model does not. Only if that fails is the exact region asked (which
        decides sat/unsat), then the larger margins (`witness`).
        """
        if hasattr(region, "holding") and self.time_left() > 0:
            return self._find_lazy(region, build, shows, check=check, what=what, rule=rule, span=span)  # type: ignore[arg-type]
        if self.time_left() > 0:
            cex = self._interior(region, MARGINS[0], build, shows, check=check, what=what, rule=rule, span=span)
            if cex is not None:
                return "sat", Witness(tidy(cex, shows), True, MARGINS[0])
        out = self.query(region(Fraction(0)), check=check, what=what, rule=rule, span=span, want_model=True)
        if out.status != "sat" or out.model is None:
            return out.status, None
        try:
            w = self.witness(out.model, region, build, shows, check=check, what=what, rule=rule, span=span,
                             margins=MARGINS[1:])
        except ModelValueError as e:  # sat, but the model names no mode: undecided, not a witness
            self.inconclusive.append(Inconclusive(check, what, rule, span, f"the solver's model is unusable: {e}"))
            return "unknown", None
        if w.replayed:
            w = Witness(tidy(w.counterexample, shows), True, w.margin)
        return "sat", w

    def _find_lazy(
        self,
        region: LazyRegion,
        build: Callable[[z3.ModelRef], Counterexample],
        shows: Callable[[Counterexample], bool],
        **where: Any,
    ) -> tuple[Status, Witness | None]:
        """`find` with the prefix grown lazily (`grow`): the exact region decides sat/unsat first
        (most of these queries are unsat, and a handful of the hundreds of earlier rules a dense
        file overlaps make them so), then the witnesses: the exact model, which is in hand, then
        the margins 1e-9, 1e-6, 1e-3, each starting from the rules the exact query needed. A
        witness counts only if its replay shows the problem, whatever prefix found it. (The exact
        model replays more often than not on the bench's random shape, 6 of 7 sat queries at 3000
        rules, and each interior query is one more solver call; the same witnesses are tried as
        in `find`, so the answer and whether a witness replays are the same, only which one.)"""
        with self.scope(region.base(Fraction(0))):
            out, added = self.grow(region, Fraction(0), [], **where)
        if out.status != "sat" or out.model is None:
            return out.status, None
        try:
            first, unusable = build(out.model), None
        except ModelValueError as e:
            first, unusable = None, e
        if first is not None and shows(first):
            return "sat", Witness(tidy(first, shows), True, Fraction(0))
        for k, margin in enumerate(MARGINS):
            if k and (unusable is not None or self.time_left() <= 0):
                break  # (an unusable exact model: only the first margin, as `find` asks it before that model)
            if k:
                self.stats.retries += 1
            cex = self._interior_lazy(region, margin, added, build, shows, **where)
            if cex is not None:
                return "sat", Witness(tidy(cex, shows), True, margin)
        if unusable is not None:  # sat, but the model names no mode: undecided, not a witness
            self.inconclusive.append(Inconclusive(where["check"], where["what"], where["rule"], where["span"],
                                                  f"the solver's model is unusable: {unusable}"))
            return "unknown", None
        return "sat", Witness(first, False, Fraction(0))

    def grow(self, region: LazyRegion, margin: Fraction, added: list[int], assumptions: Callable[[list[int]], list] | None = None,
             **where: Any) -> tuple[Outcome, list[int]]:
        """Check `region(margin)` in the current scope (which holds `region.base(margin)`), its prefix
        added lazily: `added` first, then, while a model is a mode where rules of the prefix not
        yet added hold (`region.holding`, exact), their negations. The answer is that of the whole
        region: unsat on part of the prefix is unsat on all of it, and a model where no other rule
        of the prefix holds is a model of the whole. A model that cannot be read, or
        `LAZY_ROUNDS` rounds, adds the rest at once; so does a prefix of `LAZY_MIN` rules or fewer. `assumptions(added)`: the literals to check
        under (None: none). Returns the last outcome and the rules added."""
        added = list(added)
        have = set(added)
        rest = [j for j in region.prefix if j not in have]
        if len(rest) <= LAZY_MIN:  # a short prefix costs less than a round
            added, rest = added + rest, []
        if added:
            self.extend([region.negation(j, margin) for j in added])
        rounds = 0
        while True:
            lits = assumptions(added) if assumptions is not None else []
            out = self.check(lits, want_model=True, want_core=assumptions is not None, **where)
            if out.status != "sat" or not rest:
                return out, added
            more = region.holding(out.model, rest) if rounds < LAZY_ROUNDS else None
            if more is None:
                more = rest
            elif not more:
                return out, added  # no rule of the prefix holds at the model: a model of the whole
            self.extend([region.negation(j, margin) for j in more])
            added += more
            taken = set(more)
            rest = [j for j in rest if j not in taken]
            rounds += 1

    def _interior_lazy(self, region: LazyRegion, margin: Fraction, added: list[int],
                       build: Callable[[z3.ModelRef], Counterexample], shows: Callable[[Counterexample], bool],
                       **where: Any) -> Counterexample | None:
        """`_interior` with the prefix grown lazily from `added` (an unknown is not recorded)."""
        with self.scope(region.base(margin)):
            out, _ = self.grow(region, margin, added, **where)
            if out.status == "unknown":
                self.inconclusive.pop()
            if out.status == "sat" and out.model is not None:
                try:
                    cex = build(out.model)
                except ModelValueError:
                    return None
                if shows(cex):
                    return cex
        return None

    def witness(
        self,
        model: z3.ModelRef,
        region: Callable[[Fraction], list[str]],
        build: Callable[[z3.ModelRef], Counterexample],
        shows: Callable[[Counterexample], bool],
        *,
        check: str,
        what: str,
        rule: str | None,
        span: Span | None,
        margins: Sequence[Fraction] = MARGINS,
    ) -> Witness:
        """The counterexample of `model`, or of an interior model when its float replay fails."""
        first = build(model)
        if shows(first):
            return Witness(first, True, Fraction(0))
        for margin in margins:
            if self.time_left() <= 0:
                break
            self.stats.retries += 1
            cex = self._interior(region, margin, build, shows, check=check, what=what, rule=rule, span=span)
            if cex is not None:
                return Witness(cex, True, margin)
        return Witness(first, False, Fraction(0))

    def _interior(
        self,
        region: Callable[[Fraction], list[str]],
        margin: Fraction,
        build: Callable[[z3.ModelRef], Counterexample],
        shows: Callable[[Counterexample], bool],
        **where: Any,
    ) -> Counterexample | None:
        """A model of the region strengthened by `margin` whose replay shows the problem, or None.
        An unknown answer is not recorded: only the exact query's answer counts (SSC107)."""
        with self.scope(region(margin)):
            out = self.check(want_model=True, **where)
            if out.status == "unknown":
                self.inconclusive.pop()
            if out.status == "sat" and out.model is not None:
                try:
                    cex = build(out.model)
                except ModelValueError:  # (only the exact query's answer counts: `find`)
                    return None
                if shows(cex):
                    return cex
        return None


def _asserts(formulas: Sequence[str]) -> str:
    return "".join(f"(assert {f})" for f in formulas)
