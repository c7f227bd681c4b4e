"""k-induction on the safe set: a proof for every horizon where one exists at depth k.

Contract (step case): `Safe(s_0) and step(0) and ... and Safe(s_{k-1}) and step(k-1) and
not Safe(s_k)` is unsat iff every run of k safe steps (from any mode, reachable or not) is followed
by a safe mode. Together with the base case (bounded model checking clean to depth k-1, `bmc`) it
proves that no run from `init` ever leaves the safe set. k = 1 is the plain induction of SSC109 on
`safe`. The step case is built on its own incremental solver (states 0..k, no `init`).
"""

from __future__ import annotations

from dataclasses import dataclass

import z3

from numerla_dsl.verify.encode import Unrolling
from numerla_dsl.verify.solver import DeadlineSolver, Status
from numerla_dsl.verify.trace import Trace, read_trace


@dataclass
class StepCase:
    u: Unrolling
    solver: DeadlineSolver
    k: int = 0  # the depth whose step case was checked last

    def next_k(self) -> tuple[Status, Trace | None, str | None]:
        """Check the step case for k + 1; sat gives the k+1 safe steps into an unsafe mode."""
        k = self.k
        if k:
            self.solver.add([self.u.between_safe(k - 1)])
        self.solver.add([self.u.safe(k), *self.u.step(k)])
        self.k = k + 1
        answer = self.solver.check([z3.Not(z3.And(self.u.between_safe(k), self.u.safe(k + 1)))])
        if answer.status == "sat":
            return "sat", read_trace(self.u, answer.model, 0, k + 1), None
        return answer.status, None, answer.reason
