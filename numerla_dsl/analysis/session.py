"""One incremental Z3 solver for a whole file, with a deadline and witness search.

The solver holds the mode space, the assumptions and the control domains once. Everything a query is
about goes in as an *assumption literal* `b` with `b => formula` added once (a rule's guard, "this
rule does not hold", "this set is empty", ...), so a query is `check(literals)` and an unsat core is a
subset of those literals. Nothing is ever popped for the main pass, so learned lemmas carry over from
one rule to the next.

Every check gets the time left before the file's deadline as Z3's `timeout`; an `unknown` answer or an
exhausted deadline is recorded as inconclusive (SSC107) and is never read as a pass.

Witnesses: a model is turned into a counterexample (floats and exact rationals) and replayed. If the
replay does not show the problem (the exact witness sits on a boundary and float rounding moves it
across), the query is retried on a strengthened formula (`SymbolicCompiler` margins 1e-9, 1e-6, 1e-3
times each atom's coefficient norm) inside push/pop, which asks the solver for an interior point.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable, Literal, Optional, Sequence

import z3

from numerla_dsl.analysis.smt import SymbolicCompiler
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


class Session:
    def __init__(self, compiler: SymbolicCompiler, timeout: float):
        self.compiler = compiler
        self.ctx = compiler.ctx
        self.solver = z3.Solver(ctx=self.ctx)
        self.solver.add(*compiler.domain)
        self.solver.add(*compiler.control_domain)
        self.timeout = timeout
        self.deadline = time.monotonic() + timeout
        self.inconclusive: list[Inconclusive] = []
        self.stats = Stats()
        self._fresh = 0

    # --- literals and checks --------------------------------------------------------------------

    def literal(self, formula: z3.BoolRef, prefix: str = "q") -> z3.BoolRef:
        """A fresh assumption literal standing for `formula` (`literal => formula` is added)."""
        self._fresh += 1
        b = z3.Bool(f"{prefix}!{self._fresh}", self.ctx)
        self.solver.add(z3.Implies(b, formula))
        return b

    def add(self, formula: z3.BoolRef) -> None:
        self.solver.add(formula)

    def time_left(self) -> float:
        return self.deadline - time.monotonic()

    def check(
        self,
        assumptions: Sequence[z3.BoolRef],
        *,
        check: str,
        what: str,
        rule: str | None = None,
        span: Span | None = None,
        want_core: bool = False,
    ) -> Outcome:
        left = self.time_left()
        if left <= 0:
            self.inconclusive.append(Inconclusive(check, what, rule, span, "timeout"))
            return Outcome("unknown", reason="timeout")
        self.solver.set("timeout", max(1, int(left * 1000)))
        self.stats.solver_checks += 1
        result = self.solver.check(*assumptions)
        if result == z3.sat:
            return Outcome("sat", model=self.solver.model())
        if result == z3.unsat:
            return Outcome("unsat", core=list(self.solver.unsat_core()) if want_core else [])
        reason = self.solver.reason_unknown() or "unknown"
        if self.time_left() <= 0 or "timeout" in reason or "canceled" in reason:
            reason = "timeout"
        self.inconclusive.append(Inconclusive(check, what, rule, span, reason))
        return Outcome("unknown", reason=reason)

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
        """Shrink an unsat core (deletion: drop a literal whenever the rest stays unsat) to a minimal one."""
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

    def witness(
        self,
        model: z3.ModelRef,
        region: Callable[[Fraction], list[z3.BoolRef]],
        build: Callable[[z3.ModelRef], Counterexample],
        shows: Callable[[Counterexample], bool],
        *,
        check: str,
        what: str,
        rule: str | None,
        span: Span | None,
    ) -> Witness:
        """The counterexample of `model`, or of an interior model when its float replay fails."""
        first = build(model)
        if shows(first):
            return Witness(first, True, Fraction(0))
        for margin in MARGINS:
            if self.time_left() <= 0:
                break
            self.stats.retries += 1
            self.solver.push()
            try:
                self.solver.add(*region(margin))
                out = self.check([], check=check, what=what, rule=rule, span=span)
                if out.status == "unknown":
                    self.inconclusive.pop()  # the exact answer is known; only the interior retry gave up
                if out.status == "sat" and out.model is not None:
                    cex = build(out.model)
                    if shows(cex):
                        return Witness(cex, True, margin)
            finally:
                self.solver.pop()
        return Witness(first, False, Fraction(0))
