"""Independent replay of an analysis diagnostic: the compiled function decides the counterexample's
float mode, the reference interpreter (exact rationals) evaluates assumptions, guards and
requirements. Nothing here uses the analysis code (only the text of its "cannot replay" note), so a
wrong witness cannot check itself."""

from __future__ import annotations

from fractions import Fraction

from numerla_dsl import ir as I
from numerla_dsl.compiled import Ruleset
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.analysis.reporting import NOT_REPLAYED
from numerla_dsl.interpreter import Interpreter


def replay_problem(ir: I.RulesetIR, d: Diagnostic, ruleset: Ruleset | None = None) -> str | None:
    """None if the counterexample of `d` reproduces its problem, else what went wrong.

    A diagnostic that says its witness cannot be replayed in floats (`NOT_REPLAYED`) must instead
    show the problem exactly at its `exact` rationals."""
    problem = _float_replay_problem(ir, d, ruleset)
    if problem is None or NOT_REPLAYED not in d.notes:
        return problem
    return _exact_problem(ir, d)


def _exact_problem(ir: I.RulesetIR, d: Diagnostic) -> str | None:
    cex = d.counterexample
    interp = Interpreter(ir)
    values: dict = {}
    for v in ir.mode:
        if isinstance(v, I.RealVar):
            values[v.name] = Fraction(cex.exact[v.name])
            if not v.lo <= values[v.name] <= v.hi:
                return "the exact witness is out of range"
        else:
            values[v.name] = v.members.index(cex.mode[v.name])
    if not all(interp.holds(a.pred, values) for a in ir.assumes):
        return "the exact witness breaks an assumption"
    k = interp.deciding_index(values)
    names = [r.name for r in ir.rules]
    if d.code == "SSC101":
        return None if k is None and ir.otherwise is None else "a rule matches the exact witness"
    if d.code == "SSC105":
        if (None if k is None else names[k]) != d.rule:
            return "another rule decides the exact witness"
        action = {n: (v if isinstance(v, str) else Fraction(cex.exact[n])) for n, v in (cex.action or {}).items()}
        q = next(q for q in ir.requires if f"requirement `{q.name}`" in d.message)
        ok = interp.holds(q.pred, values) and not interp.holds(q.constraint, values, action)
        return None if ok else "the exact witness does not break the requirement"
    return None if (None if k is None else names[k]) == d.rule else "another rule decides the exact witness"


def _float_replay_problem(ir: I.RulesetIR, d: Diagnostic, ruleset: Ruleset | None = None) -> str | None:
    cex = d.counterexample
    if cex is None:
        return "no counterexample"
    rs = ruleset or Ruleset.from_ir(ir)
    interp = Interpreter(ir)
    values = interp.read(dict(cex.mode))
    if not isinstance(values, dict):
        return f"the float mode is out of the space: {values.reason}"
    if not all(interp.holds(a.pred, values) for a in ir.assumes):
        return "the float mode breaks an assumption"
    decision = rs.decide(dict(cex.mode))
    names = [r.name for r in ir.rules]
    if d.code == "SSC101":
        if decision.source == "fallback" and decision.reason_code == "no_rule":
            return None
        return f"decided by {decision.source} {decision.rule}, not the no-rule fallback"
    if d.code == "SSC104":
        if decision.source != "fallback" or decision.reason_code != "empty_set":
            return f"no empty set: decided by {decision.source} {decision.rule}"
        k = interp.deciding_index(values)
        expected = None if d.rule is None else names.index(d.rule)
        return None if k == expected else f"the empty set is rule #{k}'s, not {d.rule}'s"
    if d.code == "SSC105":
        if d.rule is None:
            if decision.source not in ("otherwise", "fallback"):
                return f"decided by rule {decision.rule}"
        elif decision.rule != d.rule:
            return f"decided by {decision.source} {decision.rule}, not {d.rule}"
        action = {n: _exact_action(ir, n, v) for n, v in (cex.action or {}).items()}
        if not action:
            return "no offending action"
        for n, v in action.items():
            if not rs.allows(decision, n, v):
                return f"the decision does not allow {n}={v}"
        named = [q for q in ir.requires if f"requirement `{q.name}`" in d.message]
        if len(named) != 1:
            return "the message does not name one requirement"
        q = named[0]
        if interp.holds(q.pred, values) and not interp.holds(q.constraint, values, action):
            return None
        return f"requirement {q.name} is not broken by that action at that mode"
    return f"{d.code} carries no counterexample to replay"


def _exact_action(ir: I.RulesetIR, name: str, v: float | str) -> Fraction | str:
    """A discrete numeric choice is written as its float (0.1 for the choice 1/10)."""
    if isinstance(v, str):
        return v
    c = ir.control(name)
    if isinstance(c, I.NumericChoice):
        for q in c.choices:
            if float(q) == v:
                return q
    return Fraction(v)
