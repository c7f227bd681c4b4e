"""A Z3 solver with the file's deadline: every check gets the time left, and `unknown` stays unknown.

`analysis/session.Session` does the same for SMT-LIB text scopes; the safety analyses build Z3
terms through the Python API (renamed copies per step) and need incremental push/pop across
depths, so they use this smaller wrapper instead.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal, Sequence

import z3

Status = Literal["sat", "unsat", "unknown"]


@dataclass
class Answer:
    status: Status
    model: z3.ModelRef | None = None
    reason: str | None = None


class DeadlineSolver:
    def __init__(self, ctx: z3.Context, deadline: float, logic: str | None = None):
        self.solver = z3.SolverFor(logic, ctx=ctx) if logic else z3.Solver(ctx=ctx)
        self.deadline = deadline
        self.checks = 0

    def time_left(self) -> float:
        return self.deadline - time.monotonic()

    def add(self, formulas: Sequence[z3.BoolRef]) -> None:
        self.solver.add(*formulas)

    def push(self) -> None:
        self.solver.push()

    def pop(self) -> None:
        self.solver.pop()

    def check(self, extra: Sequence[z3.BoolRef] = ()) -> Answer:
        """Satisfiability of what is asserted plus `extra` (in a scope of its own)."""
        left = self.time_left()
        if left <= 0:
            return Answer("unknown", reason="timeout")
        self.solver.set("timeout", max(1, int(left * 1000)))
        self.checks += 1
        self.solver.push()
        try:
            self.solver.add(*extra)
            result = self.solver.check()
            if result == z3.sat:
                return Answer("sat", model=self.solver.model())
            if result == z3.unsat:
                return Answer("unsat")
            reason = self.solver.reason_unknown() or "unknown"
            if self.time_left() <= 0 or "timeout" in reason or "canceled" in reason:
                reason = "timeout"
            return Answer("unknown", reason=reason)
        finally:
            self.solver.pop()
