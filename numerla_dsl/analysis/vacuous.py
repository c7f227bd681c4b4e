"""SSC103: a vacuous rule.

Contract: `space and assumes and when_i` is unsat iff rule i is vacuous (its `when` holds for no
mode). Prefilters: an empty bound-propagation box of the guard proves vacuity; a non-empty box that
is exactly the guard (one-variable bounds and enumeration tests) and on which every assumption
holds (`bounds.truth`) disproves it, and so does the guard holding (with the assumptions) at a
sample point or a random point of its box, all without the solver; a rule with the same guard as
an earlier one (`same_guard`) takes that rule's answer.
Returns None when the rule is not vacuous (or the solver could not tell: never a pass, SSC107).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Code, Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC103`).
CODE = Code(
    "SSC103",
    "warning",
    "vacuous rule",
    """
What it finds: a rule whose `when` holds for no mode of the mode space at all (within the declared
ranges and under every `assume`): contradictory bounds, a bound outside the variable's range, or a
condition the assumptions rule out.

Why it matters: the rule never applies; almost always a typo (`>` for `<`, a wrong constant, a
wrong unit) or a misunderstanding of an assumption.

Example:
    assume light == unseen => v_ped == -1
    rule r: when light == unseen and v_ped > 0 allow *   # SSC103: the assumption forbids it
    rule s: when x > 8 and x < 3 allow *                 # SSC103: contradictory bounds

Fix: correct the condition, or delete the rule.
""",
)


def check(p: "Pass", i: int) -> list[Diagnostic] | None:
    rule = p.ir.rules[i]
    twin = p.twins[i]
    if twin is not None and twin in p.vacuity:  # an earlier rule's guard, the same (`same_guard`)
        p.session.stats.decided_by_bounds += 1
        if not p.vacuity[twin]:
            p.vacuity[i] = False
            return None
    elif p.boxes[i].is_empty():
        p.session.stats.decided_by_bounds += 1
    elif p.exact[i] and all(bounds.truth(a.pred, p.boxes[i]) is True for a in p.ir.assumes):
        # the guard is exactly its box, the box has modes, and the assumptions hold on all of it
        p.session.stats.decided_by_bounds += 1
        p.vacuity[i] = False
        return None
    elif p.probe(i, "holds") != "neither":  # the rule holds at a point of its box
        p.session.stats.decided_by_bounds += 1
        p.vacuity[i] = False
        return None
    else:
        out = p.session.query(
            [p.when_text(i)], check="SSC103", what=f"whether rule `{rule.name}` can hold", rule=rule.name, span=rule.span
        )
        if out.status != "unsat":
            if out.status == "sat":
                p.vacuity[i] = False
            return None
    p.vacuity[i] = True
    p.status[i] = "vacuous"
    text = f" `{rule.when.text}`" if rule.when.text else ""
    return [
        diagnostic(
            CODE,
            f"rule `{rule.name}` is vacuous: its `when`{text} holds for no mode"
            + (" satisfying the assumptions" if p.ir.assumes else " in the mode space"),
            rule.span,
            path=p.path,
            rule=rule.name,
        )
    ]
