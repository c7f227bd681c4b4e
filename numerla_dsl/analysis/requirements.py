"""SSC105: a violated requirement.

Contract, for a requirement `PRED => CONSTRAINT` and a decider d (a rule, `otherwise`, or the
fallback where no rule holds and there is no `otherwise`):
`space and assumes and (d decides) and PRED and (the action values lie in d's allowed set) and
not CONSTRAINT` is unsat iff every action d allows in every mode it decides satisfies the
requirement. The action values are the controls' value variables (a numeric choice is one of its
choices, an interval control a real in its range), so the model gives the offending action.
Prefilter: where the constraint mentions only discrete controls, the violation is expanded to a
mode-only predicate over their (few) choice combinations and checked on the rule's box; false there
means no solver call. A witness is replayed: the compiled function must decide by d, allow the
offending action, and the requirement must fail exactly at the float point.
"""

from __future__ import annotations

import itertools
from fractions import Fraction
from typing import TYPE_CHECKING, Callable

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.emptiness import by_control, choice_passes
from numerla_dsl.analysis.reporting import action_text, diagnostic, mode_text, replay_note
from numerla_dsl.analysis.smt import controls_in
from numerla_dsl.analysis.witness import (
    action_allowed,
    assumptions_hold,
    counterexample,
    decide,
    decided_by,
    float_action,
    requirement_broken,
)
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.ir import (
    AllowSet,
    And,
    Cmp,
    Const,
    CtlCmp,
    CtlIn,
    Linear,
    Not,
    NumericChoice,
    Or,
    Pred,
    Require,
    SymbolicChoice,
)

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

MAX_COMBINATIONS = 64


def substitute(p: Pred, values: dict[str, Fraction | str]) -> Pred:
    """The constraint with the controls fixed to `values`: a predicate over the mode only."""
    if isinstance(p, CtlCmp):
        v = values[p.control]
        lin = Linear(coeffs={n: -c for n, c in p.bound.coeffs.items()}, const=Fraction(v) - p.bound.const)
        if not lin.coeffs:
            x = lin.const
            return Const(value={"<": x < 0, "<=": x <= 0, ">": x > 0, ">=": x >= 0, "==": x == 0, "!=": x != 0}[p.op])
        return Cmp(expr=lin, op=p.op)
    if isinstance(p, CtlIn):
        v = values[p.control]
        return Const(value=any((v == w) if isinstance(v, str) or isinstance(w, str) else Fraction(v) == Fraction(w)
                               for w in p.values))
    if isinstance(p, And):
        return And(args=[substitute(a, values) for a in p.args])
    if isinstance(p, Or):
        return Or(args=[substitute(a, values) for a in p.args])
    if isinstance(p, Not):
        return Not(arg=substitute(p.arg, values))
    return p


def violation_pred(p: "Pass", req: Require, allow: AllowSet | None) -> Pred | None:
    """Mode-only "some allowed action breaks the requirement", or None if not expandable.

    `allow` None means the fallback's set (exactly the fallback values)."""
    names = controls_in(req.constraint)
    domains: list[list[Fraction | str]] = []
    for n in names:
        c = p.ir.control(n)
        if not isinstance(c, (NumericChoice, SymbolicChoice)):
            return None
        domains.append(list(c.choices))
    if allow is None:
        values = {n: p.ir.fallback.values[n] for n in names}
        return And(args=[req.pred, Not(arg=substitute(req.constraint, values))])
    total = 1
    for d in domains:
        total *= len(d)
    if total > MAX_COMBINATIONS:
        return None
    constraints = by_control(allow)
    cases: list[Pred] = []
    for combo in itertools.product(*domains):
        parts: list[Pred] = []
        for n, v in zip(names, combo):
            ks = constraints.get(n, [])
            if isinstance(v, str):
                ok = all(v in k.values for k in ks if hasattr(k, "values"))
                parts.append(Const(value=ok))
            else:
                parts.append(choice_passes(Fraction(v), ks))
        parts.append(Not(arg=substitute(req.constraint, dict(zip(names, combo)))))
        cases.append(And(args=parts))
    return And(args=[req.pred, Or(args=cases)])


def _check(p: "Pass", req: Require, index: int | None, name: str | None, allow: AllowSet | None,
           decides, region: Callable, box: bounds.Box, who: str) -> list[Diagnostic]:
    if bounds.truth(req.pred, box) is False:
        p.session.stats.decided_by_bounds += 1
        return []
    expanded = violation_pred(p, req, allow)
    if expanded is not None and bounds.truth(expanded, box) is False:
        p.session.stats.decided_by_bounds += 1
        return []
    c = p.compiler
    allows = (lambda m: c.fallback_allows()) if allow is None else (lambda m: c.allows(allow, m))

    def broken(m: Fraction):
        return [c.pred(req.pred, True, m), allows(m), c.pred(req.constraint, False, m)]

    what = f"whether requirement `{req.name}` holds where {who} decides"
    lit = p.session.literal(c._all(broken(Fraction(0))), "broken")
    out = p.session.check([*decides, lit], check="SSC105", what=what, rule=name, span=req.span)
    if out.status != "sat":
        return []
    names = controls_in(req.constraint)

    def shows(cex) -> bool:
        if not assumptions_hold(p.ir, cex) or not requirement_broken(req.pred, req.constraint, cex):
            return False
        d = decide(p.ruleset, cex)
        if allow is None:
            if not (d.source == "fallback" and d.reason_code == "no_rule"):
                return False
        elif not decided_by(d, index):
            return False
        return action_allowed(p.ruleset, d, float_action(cex))

    w = p.session.witness(
        out.model,
        lambda m: [*region(m), *broken(m)],
        lambda model: counterexample(c.mode_of(model), c.action_of(model, names)),
        shows,
        check="SSC105",
        what=what,
        rule=name,
        span=req.span,
    )
    cex = w.counterexample
    text = f" `{req.constraint.text}`" if req.constraint.text else ""
    return [
        diagnostic(
            "SSC105",
            f"requirement `{req.name}` is violated: at mode {mode_text(cex)} {who} decides and allows "
            f"{action_text(cex)}, which breaks{text}",
            req.span,
            path=p.path,
            rule=name,
            counterexample=cex,
            notes=replay_note(w.replayed, w.margin),
        )
    ]


def check_rule(p: "Pass", i: int) -> list[Diagnostic]:
    rule = p.ir.rules[i]
    out: list[Diagnostic] = []
    if not p.ir.requires:
        return out
    decides = p.decides(i)
    for req in p.ir.requires:
        out += _check(p, req, i, rule.name, rule.allow, decides, lambda m: p.decides_region(i, m),
                      p.boxes[i], f"rule `{rule.name}`")
    return out


def check_rest(p: "Pass") -> list[Diagnostic]:
    """Where no rule holds: `otherwise` decides, or the fallback when there is none."""
    out: list[Diagnostic] = []
    if p.ir.otherwise is not None:
        allow, who = p.ir.otherwise.allow, "`otherwise`"
    else:
        allow, who = None, "the fallback"
    for req in p.ir.requires:
        out += _check(p, req, None, None, allow, p.none_holds(), p.none_holds_region, p.space, who)
    return out
