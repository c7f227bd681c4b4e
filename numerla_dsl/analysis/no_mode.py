"""SSC108: the assumptions leave no mode at all.

Contract: `ranges and enumeration bounds and every assume` is unsat iff the assumptions leave no mode
(the diagnostic is reported exactly then). Each assume goes in as an assumption literal, so the unsat
core, shrunk to a minimal one, names the assumes that contradict each other (with the ranges).
On sat the assumes are added to the solver for good: every later query is about assumed modes only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Code, Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC108`).
CODE = Code(
    "SSC108",
    "error",
    "the assumptions leave no mode at all",
    """
What it finds: the `assume` declarations contradict each other (or the declared ranges), so no
mode satisfies them all. The notes list a minimal set of assumptions that conflict.

Why it matters: every analysis considers only modes satisfying the assumptions; with none, every
rule is vacuous and every property holds trivially, so nothing has really been checked.

Example:
    mode { x : real [0, 10]  y : real [0, 10] }
    assume y < 5
    assume y < 5 => x > 20          # SSC108: x cannot exceed 10

Fix: correct the assumption (a wrong constant or direction), or widen the declared range.
""",
)


def check(p: "Pass") -> tuple[list[Diagnostic], bool]:
    """(diagnostics, whether some mode satisfies the assumptions; True when undecided)."""
    ir = p.ir
    if not ir.assumes:
        return [], True
    c = p.compiler
    preds = [a.pred for a in ir.assumes]
    # Prefilter: assumptions true on the whole space box leave every mode.
    if all(bounds.truth(q, p.space) is True for q in preds):
        p.session.stats.decided_by_bounds += 1
        return [], True
    lits = [p.session.literal(f"assume!{k}") for k in range(len(preds))]
    what = "whether the assumptions leave any mode"
    with p.session.scope([f"(=> |assume!{k}| {c.pred(q)})" for k, q in enumerate(preds)]):
        out = p.session.check(lits, check="SSC108", what=what, want_core=True)
        core = out.core
        if out.status == "unsat":
            core = p.session.minimal_core([], out.core, check="SSC108", what=what, rule=None, span=None)
    if out.status == "unsat":
        ids = {b.get_id() for b in core}
        culprits = [a for a, b in zip(ir.assumes, lits) if b.get_id() in ids] or list(ir.assumes)
        first = culprits[0]
        notes = [f"assume at line {a.span.line}" + (f": {a.pred.text}" if a.pred.text else "")
                 for a in culprits if a.span is not None]
        msg = (
            "the assumptions leave no mode at all: every rule is vacuous and nothing is checked"
            if len(culprits) == len(ir.assumes) and len(culprits) > 1
            else "the assumptions leave no mode at all"
        )
        if len(culprits) > 1:
            msg += f" ({len(culprits)} assumptions contradict each other within the declared ranges)"
        else:
            msg += " (this assumption contradicts the declared ranges)"
        return [diagnostic(CODE, msg, first.span, path=p.path, notes=notes)], False
    p.session.add([c.pred(q) for q in preds])
    return [], True
