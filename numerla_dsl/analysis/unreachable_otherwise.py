"""SSC106: `otherwise` never decides.

Contract: `space and assumes and not when_j (every rule j)` is unsat iff the rules already cover
the whole space, so an `otherwise` is unreachable. Shares its query with `coverage_gap`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Code, Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.coverage_gap import Gap
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC106`).
CODE = Code(
    "SSC106",
    "warning",
    "otherwise never decides",
    """
What it finds: an `otherwise` that never decides, because the rules above it already match every
mode of the mode space (under the assumptions).

Why it matters: the `otherwise` is dead code; a reader may believe it handles cases it never sees.
It is a warning: some authors keep it as a guard against future edits.

Example:
    rule low:  when x < 5  allow *
    rule high: when x >= 5 allow *
    otherwise allow throttle == 0.0     # SSC106: x < 5 or x >= 5 covers [0, 10]

Fix: delete the `otherwise`, or narrow the rules if it was meant to apply somewhere.
""",
)


def check(p: "Pass", gap: "Gap") -> list[Diagnostic]:
    o = p.ir.otherwise
    if o is None or gap.status != "unsat":
        return []
    return [
        diagnostic(
            CODE,
            "`otherwise` never decides: the rules above already match every mode"
            + (" satisfying the assumptions" if p.ir.assumes else " in the space"),
            o.span,
            path=p.path,
        )
    ]
