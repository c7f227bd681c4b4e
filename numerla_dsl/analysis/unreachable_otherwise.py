"""SSC106: `otherwise` never decides.

Contract: `space and assumes and not when_j (every rule j)` is unsat iff the rules already cover
the whole space, so an `otherwise` is unreachable. Shares its query with `coverage_gap`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.coverage_gap import Gap
    from numerla_dsl.analysis.ordered_pass import Pass


def check(p: "Pass", gap: "Gap") -> list[Diagnostic]:
    o = p.ir.otherwise
    if o is None or gap.status != "unsat":
        return []
    return [
        diagnostic(
            "SSC106",
            "`otherwise` never decides: the rules above already match every mode"
            + (" satisfying the assumptions" if p.ir.assumes else " in the space"),
            o.span,
            path=p.path,
        )
    ]
