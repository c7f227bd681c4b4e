"""SSC101: a coverage gap (there is no `otherwise`).

Contract: `space and assumes and not when_j (every rule j that can decide)` is unsat iff every mode
is matched by some rule. The same query answers SSC106 when there is an `otherwise` (see
`unreachable_otherwise`), so it is made once and its outcome shared. Prefilters: a rule whose `when`
is true on the whole (assumed) space box closes the gap, and a sample point where certainly no rule
holds (`sampling`) opens it, without the solver. A gap witness is replayed:
the compiled function must answer with the fallback, reason "no_rule".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.reporting import diagnostic, mode_text, replay_note
from numerla_dsl.analysis.session import Status, Witness
from numerla_dsl.analysis.witness import assumptions_hold, counterexample, decide, tidy
from numerla_dsl.diagnostics import Code, Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC101`).
CODE = Code(
    "SSC101",
    "error",
    "coverage gap",
    """
What it finds: with no `otherwise`, a mode in the mode space (satisfying every `assume`) where no
rule's `when` holds. The diagnostic gives one such mode; `counterexample.exact` holds it as exact
rationals, `counterexample.mode` as floats that reproduce it in the compiled function.

Why it matters: in that mode the monitor falls back (reason "no_rule"): the car gets the fallback
action, usually a hard brake, in a situation the rule author meant to handle. A gap is found by
the solver, not by testing, so it is there even if no test ever drove into it.

Example:
    rule low:  when x <= 5 allow *
    rule high: when x > 7  allow throttle <= 0
    fallback throttle = -1.0          # SSC101: no rule matches x=6

Fix: add a rule for the modes of the counterexample, widen a neighbouring rule (`x <= 7`), or end
the rules with `otherwise allow ...`. Check with `numerla explain FILE --mode x=6`.
""",
)


@dataclass
class Gap:
    status: Status  # "sat": some mode matches no rule
    diagnostics: list[Diagnostic] = field(default_factory=list)


def check(p: "Pass") -> Gap:
    if any(bounds.truth(p.ir.rules[j].when, p.space) is True for j in p.may_hold_everywhere(p.live)):
        p.session.stats.decided_by_bounds += 1
        return Gap("unsat")
    what = "whether every mode is matched by some rule"
    c = p.compiler

    def shows(cex) -> bool:
        if not assumptions_hold(p.ir, cex):
            return False
        d = decide(p.compiled(), cex)
        return d.source == "fallback" and d.reason_code == "no_rule"

    gaps = p.sample.rows_of(-2) if p.sample is not None else np.zeros(0, int)
    if gaps.size:  # a sample point certainly matched by no rule: the gap exists
        p.session.stats.decided_by_bounds += 1
        if p.ir.otherwise is not None:
            return Gap("sat")
        cex = counterexample(p.sample.point(int(gaps[0]), p.members))
        if shows(cex):
            return Gap("sat", [_diagnostic(p, Witness(tidy(cex, shows), True, Fraction(0)))])
    if p.ir.otherwise is not None:
        return Gap(p.session.query(p.none_holds(), check="SSC106", what=what, span=p.ir.otherwise.span).status)
    status, w = p.session.find(
        p.none_holds_region, lambda m: counterexample(c.mode_of(m)), shows,
        check="SSC101", what=what, rule=None, span=p.ir.fallback.span,
    )
    if status != "sat" or w is None:
        return Gap(status)
    return Gap("sat", [_diagnostic(p, w)])


def _diagnostic(p: "Pass", w: Witness) -> Diagnostic:
    return diagnostic(
        CODE,
        f"coverage gap: no rule matches mode {mode_text(w.counterexample)} and there is no `otherwise`, "
        "so the fallback applies there",
        p.ir.fallback.span,
        path=p.path,
        counterexample=w.counterexample,
        notes=replay_note(w.replayed, w.margin) + ["add a rule for these modes, or an `otherwise`"],
    )
