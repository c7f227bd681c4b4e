"""SSC105: a violated requirement.

Contract, for a requirement `PRED => CONSTRAINT` and a decider d (a rule, `otherwise`, or the
fallback where no rule holds and there is no `otherwise`):
`space and assumes and (d decides) and PRED and (the action values lie in d's allowed set) and
not CONSTRAINT` is unsat iff every action d allows in every mode it decides satisfies the
requirement. The action values are the controls' value variables (a numeric choice is one of its
choices, an interval control a real in its range), so the model gives the offending action.
Prefilters, each an empty box meaning no solver call: where any action breaks the requirement
(`reach`, once per requirement) against the rule's box; the allowed set against the breaking actions
over the whole space (`_allowed_somewhere`, once per requirement and set); the violation with the
controls lifted to plain variables (`violation`) propagated over the rule's box extended by the
controls' domains. A point search (the sample points where d decides, then random points of that
box, discrete controls at their values) may find a witness without the solver. A witness is
replayed: the compiled function must decide by d, allow the offending action, and the requirement
must fail exactly at the float point.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING, Callable

import numpy as np

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.empty_predicate import allow_key
from numerla_dsl.analysis.piece_search import find_in_pieces
from numerla_dsl.analysis.reporting import action_text, diagnostic, mode_text, replay_note
from numerla_dsl.analysis.session import Witness
from numerla_dsl.analysis.smt import controls_in
from numerla_dsl.analysis.witness import (
    action_allowed,
    assumptions_hold,
    counterexample,
    decide,
    decided_by,
    float_action,
    requirement_broken,
    tidy,
)
from numerla_dsl.diagnostics import Code, Diagnostic
from numerla_dsl.float_sets import fallback_point
from numerla_dsl.nonlinear import plus_variable
from numerla_dsl.ir import (
    AllowSet,
    And,
    Cmp,
    Const,
    CtlCmp,
    CtlIn,
    EnumIn,
    Expr,
    Linear,
    Member,
    Not,
    NumericChoice,
    Or,
    Pred,
    Require,
    SymbolicChoice,
)

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC105`).
CODE = Code(
    "SSC105",
    "error",
    "requirement violated",
    """
What it finds: a `require NAME: PRED => CONSTRAINT` that does not hold: a mode satisfying PRED (and
the assumptions), the rule that decides there (or `otherwise`, or the fallback where nothing does),
and an action that rule allows which breaks CONSTRAINT. The counterexample carries the mode and the
offending action; the `rule` field names the deciding rule.

Why it matters: requirements are the safety properties the rule file promises (for instance "never
accelerate towards a green pedestrian light"). A violation means the shield would allow an unsafe
action.

Example:
    rule go: when light == green allow *
    require slow_near_green: light == green and d < 10 => throttle <= 0
    # SSC105: at d=5, light=green rule `go` decides and allows throttle=1.0

Fix: restrict the allowed set of the deciding rule (`allow throttle <= 0`), add a more specific
rule above it for the modes of PRED, or correct the requirement if it is too strong.
""",
)


def _ctl_linear(control: str, bound: Expr) -> Expr:
    """`control - bound` as a linear form in which the control is one more variable."""
    if not isinstance(bound, Linear):
        return plus_variable(bound, control, Fraction(1), -1)
    coeffs = {n: -c for n, c in bound.coeffs.items()}
    coeffs[control] = Fraction(1)
    # Built from IR values that are already valid: no validation pass (these are made per rule).
    return Linear.model_construct(coeffs=coeffs, const=-bound.const)


def _ctl_in(p: "Pass", control: str, values) -> Pred:
    """`control` takes one of `values`, as a predicate with the control as a variable (built once
    per value list: the same lists recur in every rule's violation)."""
    key = (control, tuple(values))
    pred = p.control_sets.get(key)
    if pred is None:
        pred = p.control_sets[key] = _ctl_in_new(p, control, values)
    return pred


def _ctl_in_new(p: "Pass", control: str, values) -> Pred:
    if isinstance(p.ir.control(control), SymbolicChoice):
        return EnumIn(var=control, members=[v for v in values if isinstance(v, str)])
    alternatives: list[Pred] = [
        Cmp.model_construct(expr=Linear.model_construct(coeffs={control: Fraction(1)}, const=-Fraction(v)), op="==")
        for v in values if not isinstance(v, str)
    ]
    return Or.trusted(args=alternatives or [Const.trusted(value=False)])


def lift(p: "Pass", q: Pred) -> Pred:
    """A requirement constraint with its controls as plain variables (for boxes and point checks)."""
    if isinstance(q, CtlCmp):
        return Cmp.trusted(expr=_ctl_linear(q.control, q.bound), op=q.op)
    if isinstance(q, CtlIn):
        return _ctl_in(p, q.control, q.values)
    if isinstance(q, And):
        return And.trusted(args=[lift(p, a) for a in q.args])
    if isinstance(q, Or):
        return Or.trusted(args=[lift(p, a) for a in q.args])
    if isinstance(q, Not):
        return Not.trusted(arg=lift(p, q.arg))
    return q


def violation(p: "Pass", req: Require, allow: AllowSet | None) -> Pred:
    """PRED, the controls in their domains and in the allowed set, and not CONSTRAINT, with the
    controls as variables. `allow` None means the fallback's set (exactly the fallback values, as the
    monitor applies them: `float_sets.fallback_point`)."""
    parts: list[Pred] = [req.pred]
    mentioned = controls_in(req.constraint)
    for name in mentioned:
        c = p.ir.control(name)
        if isinstance(c, NumericChoice):
            parts.append(_ctl_in(p, name, c.choices))
        if allow is None:
            parts.append(_ctl_in(p, name, [fallback_point(c, p.ir.fallback.values[name])]))
    if allow is not None:
        parts.extend(_lifted(p, allow.constraints, mentioned))
        for f in p.ir.forbids:  # (v2) a forbid narrows the set where its condition holds
            mine = _lifted(p, f.allow.constraints, mentioned)
            if mine:
                parts.append(Or.trusted(args=[Not.trusted(arg=f.when), And.trusted(args=mine)]))
    parts.append(Not.trusted(arg=lift(p, req.constraint)))
    return And.trusted(args=parts)


def _lifted(p: "Pass", constraints, mentioned: list[str]) -> list[Pred]:
    """Allowed-set constraints on the mentioned controls, with the controls as variables."""
    out: list[Pred] = []
    for k in constraints:
        if k.control not in mentioned:
            continue
        if isinstance(k, Member):
            out.append(_ctl_in(p, k.control, k.values))
        else:
            out.append(Cmp.trusted(expr=_ctl_linear(k.control, k.bound), op=k.op))
    return out


def control_box(p: "Pass", box: bounds.Box, names: list[str]) -> tuple[bounds.Box, dict[str, list]]:
    """The mode box extended by the controls' declared domains (hull of a numeric choice's values)."""
    reals = dict(box.reals)
    enums = dict(box.enums)
    choices: dict[str, list] = {}
    for n in names:
        c = p.ir.control(n)
        if isinstance(c, SymbolicChoice):
            enums[n] = frozenset(c.choices)
        elif isinstance(c, NumericChoice):
            reals[n] = (min(c.choices), False, max(c.choices), False)
            choices[n] = list(c.choices)
        else:
            reals[n] = (c.lo, False, c.hi, False)
    return bounds.Box(reals, enums, box.void), choices


def reach(p: "Pass", req: Require) -> bounds.Box:
    """A box of the modes where the requirement can be broken by *some* action of the controls'
    domains (whatever the allowed set): the first prefilter, computed once per requirement. A rule
    whose box misses it cannot break the requirement."""
    box = p.reach.get(req.name)
    if box is None:
        names = controls_in(req.constraint)
        ext, _ = control_box(p, p.space, names)
        parts: list[Pred] = [req.pred, Not.trusted(arg=lift(p, req.constraint))]
        parts += [_ctl_in(p, n, p.ir.control(n).choices) for n in names
                  if isinstance(p.ir.control(n), NumericChoice)]
        whole = bounds.pred_box(And.trusted(args=parts), ext)
        box = p.reach[req.name] = bounds.Box({n: whole.reals[n] for n in p.space.reals},
                                             {n: whole.enums[n] for n in p.space.enums}, whole.void)
    return box


def _misses(p: "Pass", req: Require, i: int) -> bool:
    """Rule i's box certainly misses `reach` (their float hulls, rounded outwards, are disjoint):
    one array comparison per requirement for every rule at once, instead of an exact box
    intersection per rule (most rules of a file are far from where a requirement can break)."""
    box = reach(p, req)
    miss = box.derived.get("rules missed")
    if miss is None:
        from numerla_dsl.ir import EnumVar

        reals = [v.name for v in p.ir.mode if not isinstance(v, EnumVar)]
        enums = [v for v in p.ir.mode if isinstance(v, EnumVar)]
        lo, hi, bits = p._float_row(box, reals, enums)
        meet = p.hulls_meeting(np.asarray(lo, float), np.asarray(hi, float), np.asarray(bits, np.int64))
        miss = box.derived["rules missed"] = ~meet
    return bool(miss[i])


def _allowed_somewhere(p: "Pass", req: Require, allow: AllowSet | None) -> bool:
    """Can the allowed set hold an offending action anywhere in the space? Decided once per
    (requirement, set): sets like `throttle <= 0` recur across a file and exclude every breaking
    action whatever the mode (a box over the whole space: sound for every rule's box). The set is
    keyed by its constraints on the controls the requirement names, the only ones `violation`
    reads (`throttle <= 0, target_speed <= 12` and `throttle <= 0` are one set here)."""
    if allow is None:
        key: tuple = (req.name, None)
    else:
        mentioned = controls_in(req.constraint)
        key = (req.name, tuple(k for k, c in zip(allow_key(allow), allow.constraints) if c.control in mentioned))
    hit = p.allow_reach.get(key)
    if hit is None:
        ext, _ = control_box(p, p.space, controls_in(req.constraint))
        hit = p.allow_reach[key] = not bounds.pred_box(violation(p, req, allow), ext).is_empty()
    return hit


def _check(p: "Pass", req: Require, index: int | None, name: str | None, allow: AllowSet | None,
           region: Callable, box: bounds.Box, who: str) -> list[Diagnostic]:
    if (index is not None and _misses(p, req, index)) or reach(p, req).intersect(box).is_empty():
        # no action breaks it anywhere in the box
        p.session.stats.decided_by_bounds += 1
        return []
    names = controls_in(req.constraint)
    if not _allowed_somewhere(p, req, allow):
        p.session.stats.decided_by_bounds += 1
        return []
    broken_pred = violation(p, req, allow)
    ext, choices = control_box(p, box, names)
    narrowed = bounds.pred_box(broken_pred, ext)
    if narrowed.is_empty():
        p.session.stats.decided_by_bounds += 1
        return []
    c = p.compiler
    what = f"whether requirement `{req.name}` holds where {who} decides"

    def shows(cex) -> bool:
        if not assumptions_hold(p.ir, cex) or not requirement_broken(p.ir, req.pred, req.constraint, cex):
            return False
        d = decide(p.compiled(), cex, None if allow is None else index)
        if d is None:  # no rule up to `index` decides there
            return False
        if allow is None:
            if not (d.source == "fallback" and d.reason_code == "no_rule"):
                return False
        elif not decided_by(d, index):
            return False
        return action_allowed(p.compiled(), d, float_action(cex, p.ir))

    def report(w: Witness) -> list[Diagnostic]:
        cex = w.counterexample
        text = f" `{req.constraint.text}`" if req.constraint.text else ""
        if cex.action:
            broken = f"decides and allows {action_text(cex)}, which breaks{text}"
        else:  # a constraint over no control (`require r: false`) fails whatever the action
            broken = f"decides, and{text or ' the constraint'} names no control and is false there, whatever the action"
        return [
            diagnostic(
                CODE,
                f"requirement `{req.name}` is violated: at mode {mode_text(cex)} {who} {broken}",
                req.span,
                path=p.path,
                rule=name,
                counterexample=cex,
                notes=replay_note(w.replayed, w.margin),
            )
        ]

    point = p.find_point(index, broken_pred, ext, choices, narrowed)
    for attempt in range(2):  # a witness without the solver, if its float replay shows the problem
        if point is not None:
            mode = {v.name: point[v.name] for v in p.ir.mode}
            cex = counterexample(mode, {n: point[n] for n in names})
            if shows(cex):
                p.session.stats.decided_by_bounds += 1
                return report(Witness(tidy(cex, shows), True, Fraction(0)))
        if attempt or index is None or not p.reduce_prefix:
            break
        # then the slivers of the rule's box that its prefix leaves open (the reference pass,
        # `reduce_prefix=False`, asks the solver)
        point = find_in_pieces(p, index, broken_pred, narrowed, choices)
    allows = (lambda m: c.fallback_allows()) if allow is None else (lambda m: c.allows(allow, m))

    def broken(m: Fraction) -> list[str]:
        return [c.pred(req.pred, True, m), allows(m), c.pred(req.constraint, False, m)]

    status, w = p.session.find(
        region.plus(broken) if p.reduce_prefix else lambda m: [*region(m), *broken(m)],  # (lazy prefix: `Session.find`)
        lambda model: counterexample(c.mode_of(model), c.action_of(model, names)),
        shows,
        check="SSC105",
        what=what,
        rule=name,
        span=req.span,
    )
    if status != "sat" or w is None:
        return []
    return report(w)


def check_rule(p: "Pass", i: int) -> list[Diagnostic]:
    rule = p.ir.rules[i]
    out: list[Diagnostic] = []
    if not p.ir.requires:
        return out
    for req in p.ir.requires:
        out += _check(p, req, i, rule.name, rule.allow, p.region(i), p.boxes[i], f"rule `{rule.name}`")
    return out


def check_rest(p: "Pass") -> list[Diagnostic]:
    """Where no rule holds: `otherwise` decides, or the fallback when there is none."""
    out: list[Diagnostic] = []
    if p.ir.otherwise is not None:
        allow, who = p.ir.otherwise.allow, "`otherwise`"
    else:
        allow, who = None, "the fallback"
    for req in p.ir.requires:
        out += _check(p, req, None, None, allow, p.region(None), p.space, who)
    return out
