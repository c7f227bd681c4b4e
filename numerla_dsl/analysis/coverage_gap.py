"""SSC101: a coverage gap (there is no `otherwise`).

Contract: `space and assumes and not when_j (every rule j that can decide)` is unsat iff every mode
is matched by some rule. The same query answers SSC106 when there is an `otherwise` (see
`unreachable_otherwise`), so it is made once and its outcome shared. Prefilter: a rule whose `when`
is true on the whole (assumed) space box closes the gap without the solver. A gap witness is replayed:
the compiled function must answer with the fallback, reason "no_rule".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.reporting import diagnostic, mode_text, replay_note
from numerla_dsl.analysis.session import Status
from numerla_dsl.analysis.witness import assumptions_hold, counterexample, decide
from numerla_dsl.diagnostics import Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass


@dataclass
class Gap:
    status: Status  # "sat": some mode matches no rule
    diagnostics: list[Diagnostic] = field(default_factory=list)


def check(p: "Pass") -> Gap:
    if any(bounds.truth(p.ir.rules[j].when, p.space) is True for j in p.live):
        p.session.stats.decided_by_bounds += 1
        return Gap("unsat")
    what = "whether every mode is matched by some rule"
    out = p.session.check(p.none_holds(), check="SSC106" if p.ir.otherwise else "SSC101", what=what)
    if out.status != "sat" or p.ir.otherwise is not None:
        return Gap(out.status)
    c = p.compiler

    def shows(cex) -> bool:
        if not assumptions_hold(p.ir, cex):
            return False
        d = decide(p.ruleset, cex)
        return d.source == "fallback" and d.reason_code == "no_rule"

    w = p.session.witness(
        out.model, p.none_holds_region, lambda m: counterexample(c.mode_of(m)), shows,
        check="SSC101", what=what, rule=None, span=None,
    )
    fb = p.ir.fallback
    diag = diagnostic(
        "SSC101",
        f"coverage gap: no rule matches mode {mode_text(w.counterexample)} and there is no `otherwise`, "
        "so the fallback applies there",
        fb.span,
        path=p.path,
        counterexample=w.counterexample,
        notes=replay_note(w.replayed, w.margin) + ["add a rule for these modes, or an `otherwise`"],
    )
    return Gap("sat", [diag])
