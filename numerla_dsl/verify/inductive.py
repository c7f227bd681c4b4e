"""SSC109: the invariant (or, without one, `safe` itself) is not inductive.

Contract: `Inv(s) and allowed(s, a) and inputs(u) and s' = f(s, a, u) and not Inv(s')` is unsat iff
the invariant is inductive: from every mode in it, under every rule that may decide there, every
action that rule allows and every value of the inputs, the next mode is in it again. `Inv` is the
mode space intersected with every declared `invariant` (or with `safe` and the complement of the
`hazard` when there is none); `allowed` is the ruleset's first-match decision (`encode`).
A sat answer gives the counterexample to induction: the mode, the deciding rule, the action, the
inputs and the next mode, with what the next mode breaks. With `hold` > 1 the modes between two
decisions must be safe as well (`between_safe`), so an invariant never hides a collision inside a
step. An unknown answer (or the deadline) is
never a pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import z3

from numerla_dsl.verify.encode import Unrolling
from numerla_dsl.verify.solver import DeadlineSolver, Status
from numerla_dsl.verify.trace import Trace, read_trace


@dataclass
class Induction:
    status: Status  # "unsat": inductive
    trace: Trace | None = None  # two steps: the mode (with rule, action, inputs) and the next mode
    reason: str | None = None


def check(u: Unrolling, solver: DeadlineSolver, invariant) -> Induction:
    """Is `invariant(t)` (a function of the step, e.g. `u.invariant`) preserved by one step?"""
    answer = solver.check([invariant(0), *u.step(0), z3.Not(z3.And(u.between_safe(0), invariant(1)))])
    if answer.status != "sat":
        return Induction(answer.status, reason=answer.reason)
    return Induction("sat", read_trace(u, answer.model, 0, 1))
