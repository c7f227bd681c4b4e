"""Counterexamples and their replay through the compiled SSC function.

A counterexample's `mode` holds floats (what a user feeds back to `numerla explain`), `exact` the
solver's rationals. Replay feeds the *float* mode to `Ruleset.decide` and checks that the decision
shows the problem; the point checked is the exact rational value of those floats, so the assumptions
and the requirement are evaluated exactly at the very point the compiled function saw.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Callable, Mapping

from numerla_dsl.interpreter import holds
from numerla_dsl.diagnostics import Counterexample
from numerla_dsl.ir import NumericChoice, Pred, RulesetIR


def _exact_text(q: Fraction) -> str:
    return f"{q.numerator}/{q.denominator}"


def counterexample(
    mode: Mapping[str, Fraction | str], action: Mapping[str, Fraction | str] | None = None
) -> Counterexample:
    exact = {n: _exact_text(v) for n, v in mode.items() if not isinstance(v, str)}
    act = None
    if action is not None:
        act = {n: (v if isinstance(v, str) else float(v)) for n, v in action.items()}
        exact.update({n: _exact_text(v) for n, v in action.items() if not isinstance(v, str)})
    return Counterexample(
        mode={n: (v if isinstance(v, str) else float(v)) for n, v in mode.items()},
        action=act,
        exact=exact or None,
    )


def float_point(cex: Counterexample) -> dict[str, Fraction | str]:
    """The exact rational value of the floats the compiled function is fed."""
    return {n: (v if isinstance(v, str) else Fraction(v)) for n, v in cex.mode.items()}


def float_action(cex: Counterexample, ir: RulesetIR | None = None) -> dict[str, Fraction | str]:
    """The action's exact values: a discrete numeric choice is the choice whose float was written
    (0.1 stands for the choice 1/10), a continuous value the exact rational of its float."""
    out: dict[str, Fraction | str] = {}
    for n, v in (cex.action or {}).items():
        if isinstance(v, str):
            out[n] = v
            continue
        out[n] = Fraction(v)
        if ir is not None:
            c = ir.control(n)
            if isinstance(c, NumericChoice):
                out[n] = next((q for q in c.choices if float(q) == v), Fraction(v))
    return out


def assumptions_hold(ir: RulesetIR, cex: Counterexample) -> bool:
    point = float_point(cex)
    return all(holds(a.pred, point) for a in ir.assumes)


def decide(ruleset, cex: Counterexample, last: int | None = None):
    """The compiled function's decision at the float witness; with `last`, None where no rule up
    to rule `last` decides (`Ruleset.decide_within`: the rest of the file is not compiled for it)."""
    return ruleset.decide(dict(cex.mode)) if last is None else ruleset.decide_within(dict(cex.mode), last)


def decided_by(decision, index: int | None) -> bool:
    """The decision came from rule `index` (None: from `otherwise`)."""
    if index is None:
        return decision.source == "otherwise"
    return decision.source == "rule" and decision.index == index


def action_allowed(ruleset, decision, action: Mapping[str, Fraction | str]) -> bool:
    """Every control value given lies in the decision's allowed set (masks, intervals with open ends)."""
    for name, v in action.items():
        if not ruleset.allows(decision, name, v):
            return False
    return True


def requirement_broken(ir: RulesetIR, pred: Pred, constraint: Pred, cex: Counterexample) -> bool:
    """At the float point, the requirement's premise holds and the offending action breaks it."""
    point = float_point(cex)
    return holds(pred, point) and not holds(constraint, point, float_action(cex, ir))


TIDY_DECIMALS = (0, 2, 6)


def tidy(cex: Counterexample, shows: Callable[[Counterexample], bool]) -> Counterexample:
    """The counterexample with its real mode values rounded to as few decimals as still reproduce
    the problem (`x=6` rather than `x=6.000000008` from an interior witness); `exact` then holds the
    exact values of those floats. Unchanged if no rounding reproduces it."""
    reals = {n: v for n, v in cex.mode.items() if not isinstance(v, str)}
    if not reals:
        return cex
    for d in TIDY_DECIMALS:
        mode = {n: (round(v, d) + 0.0 if not isinstance(v, str) else v) for n, v in cex.mode.items()}
        if mode == cex.mode:
            return cex
        exact = dict(cex.exact or {})
        exact.update({n: _exact_text(Fraction(v)) for n, v in mode.items() if not isinstance(v, str)})
        candidate = Counterexample(mode=mode, action=cex.action, exact=exact)
        if shows(candidate):
            return candidate
    return cex
