"""SSC111 and SSC112: the declared invariant does not contain `init`, or meets the hazard.

Contracts:
* SSC111: `init(s) and not Inv(s)` is unsat iff every initial mode lies in the invariant;
* SSC112: `Inv(s) and not Safe(s)` is unsat iff the invariant holds no hazardous mode (and stays in
  the mode space), where `Safe` is the mode space, every `safe`, and the complement of each `hazard`.
With SSC109 (inductive), the three make a proof for every horizon: the reachable modes stay in the
invariant, which is safe. A sat answer gives the offending mode; unknown is never a pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import z3

from numerla_dsl.verify.encode import Unrolling
from numerla_dsl.verify.solver import DeadlineSolver, Status
from numerla_dsl.verify.trace import Step, broken_at


@dataclass
class Containment:
    status: Status  # "unsat": contained
    step: Step | None = None
    reason: str | None = None


def init_inside(u: Unrolling, solver: DeadlineSolver) -> Containment:
    return _check(solver, u, [u.holds(u.model.init, 0), z3.Not(u.invariant(0))])


def invariant_safe(u: Unrolling, solver: DeadlineSolver) -> Containment:
    return _check(solver, u, [u.invariant(0), z3.Not(u.safe(0))])


def _check(solver: DeadlineSolver, u: Unrolling, formulas) -> Containment:
    answer = solver.check([*u.enums_valid(0), *formulas])
    if answer.status != "sat":
        return Containment(answer.status, reason=answer.reason)
    mode = u.values(answer.model, 0)
    return Containment("sat", Step(mode, broken=broken_at(u, mode)))
