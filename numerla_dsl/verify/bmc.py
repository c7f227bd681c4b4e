"""SSC115: bounded model checking: a trace from `init` that reaches a hazard within the horizon.

Contract: for each depth n = 0..N, `init(s_0) and step(0) and ... and step(n-1) and Safe(s_0..s_{n-1})
and not Safe(s_n)` is unsat iff no run of n steps from an initial mode reaches its first unsafe mode
(a hazard, a broken `safe`, or a mode outside the mode space) at step n. Depths are checked in
order on one incremental solver, so the first counterexample found is a shortest one. A sat
answer gives the trace: per step the mode, the deciding rule, the action and the inputs.
The same search from one given mode (`start`) continues an SSC109 counterexample: from a mode
inside the invariant, a run into the hazard shows the rule's fault concretely (that mode may still
be unreachable from `init`, so the verdict stays unknown).
"""

from __future__ import annotations

from dataclasses import dataclass

import z3

from numerla_dsl.verify.encode import Unrolling
from numerla_dsl.verify.solver import DeadlineSolver, Status
from numerla_dsl.verify.trace import Trace, read_trace


@dataclass
class Bmc:
    """The runs from `init` checked so far, one depth at a time."""

    u: Unrolling
    solver: DeadlineSolver
    depth: int = -1  # the deepest depth known clean (-1: none yet)
    start: list | None = None  # where runs start: `init` (None), or formulas over step 0 (one mode)

    def __post_init__(self) -> None:
        first = self.start if self.start is not None else [self.u.holds(self.u.model.init, 0)]
        self.solver.add([*first, *self.u.enums_valid(0)])

    def next_depth(self) -> tuple[Status, Trace | None, str | None]:
        """Check depth `self.depth + 1`: unsat (clean), sat with the trace, or unknown."""
        n = self.depth + 1
        if n > 0:  # extend the unrolling: step n-1 under a safe mode n-1
            self.solver.add([self.u.safe(n - 1), *self.u.step(n - 1)])
        goal = self.u.safe(n) if n == 0 else z3.And(self.u.between_safe(n - 1), self.u.safe(n))
        answer = self.solver.check([z3.Not(goal)])
        if answer.status == "unsat":
            self.depth = n
            return "unsat", None, None
        if answer.status == "sat":
            return "sat", read_trace(self.u, answer.model, 0, n), None
        return "unknown", None, answer.reason
