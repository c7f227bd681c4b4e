"""SSC104: an empty allowed set, including bounds that move with the mode.

Contract: `space and assumes and (rule i decides) and (some control's set is empty at the mode)` is
unsat iff rule i never allows nothing; for `otherwise` "rule i decides" is "no rule holds".
An interval that is not empty but holds no float (`p > x, p < x + 1e-20`) is empty to the monitor
(`numerla_dsl.float_sets`), so it is SSC104 too: where the exact query finds nothing, the solver
looks for a mode where some interval is narrower than a few ulps and not empty, and reports it if
the compiled function, fed that mode, falls back with "empty_set" (a witness or nothing).
"Some control's set is empty" is the exact quantifier-free predicate of `empty_predicate.empty_pred`.
Prefilters: if that predicate is false on the whole box of the rule's guard (`bounds.truth`), no
solver call is made; a point search (sample points, then random points of the narrowed box) may find
a witness without the solver. A witness is replayed: the compiled function must decide by that rule
(or `otherwise`) and show an empty set at the witness mode.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.empty_predicate import allow_key, empty_controls, empty_pred, narrow_pred, no_float_pred
from numerla_dsl.interpreter import holds
from numerla_dsl.analysis.reporting import diagnostic, mode_text, replay_note
from numerla_dsl.analysis.piece_search import find_in_pieces
from numerla_dsl.analysis.session import Witness
from numerla_dsl.analysis.witness import (
    assumptions_hold,
    counterexample,
    float_point,
    decide,
    tidy,
)
from numerla_dsl.diagnostics import Code, Diagnostic
from numerla_dsl.ir import AllowSet, And, Const, Interval, Not, Span

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC104`).
CODE = Code(
    "SSC104",
    "error",
    "empty allowed set",
    """
What it finds: a rule (or `otherwise`) that, in some mode where it decides, allows nothing for some
action or param: every choice of a discrete action is filtered out, or an interval's lower bound
passes its upper bound. Bounds that move with the mode are checked exactly, so a set that is empty
in only part of the rule's region is found; the diagnostic gives such a mode. An interval that is
not empty but holds no float is empty to the monitor, whose actions are floats, so it is SSC104
too: `p > x, p < x + 1e-20`, `p == 0.1` (1/10 is no float), or the declared range alone
(`param p : real [2.64, 2.64]` under `allow *`; SSC141 says so at the declaration). Such a
report is made only when the compiled function, fed the mode given, falls back.

Why it matters: there is no action the shield could allow; the compiled function falls back
(reason "empty_set"), so the rule silently does not do what it says.

Example:
    param speed : real [0, 20]
    rule creep: when x < 6 allow speed <= x - 4      # SSC104: empty for x < 4
    rule stop:  when x >= 6 allow throttle < v - 3   # SSC104: no choice is below v - 3 when v <= 3

Fix: split the rule where the set becomes empty (give `x < 4` its own rule and allowed set),
loosen the bound, or narrow the `when`. `numerla explain FILE --mode ...` shows the set at the mode.
""",
)


def _empty(p: "Pass", allow: AllowSet):
    """`empty_pred` of an allowed set, built once per set (rules often share the same text)."""
    key = allow_key(allow)
    emp = p.empty_preds.get(key)
    if emp is None:
        emp = p.empty_preds[key] = empty_pred(p.ir, allow)
    return emp


def _report(p: "Pass", index: int | None, allow: AllowSet, span: Span | None, name: str | None,
            region, box: bounds.Box) -> list[Diagnostic]:
    return _report_exact(p, index, allow, span, name, region, box) or _report_no_float(p, index, allow, span, name, region, box)


def _point_witness(p: "Pass", index: int | None, pred, box: bounds.Box, shows) -> Witness | None:
    """A witness without the solver: a point where rule `index` decides and `pred` holds
    (`Pass.find_point`, then the pieces of the rule's box outside its prefix,
    `piece_search.find_in_pieces`, except in the reference pass), if its float replay `shows`
    the problem; else None."""
    point = p.find_point(index, pred, box)
    for attempt in range(2):
        if point is not None:
            cex = counterexample({v.name: point[v.name] for v in p.ir.mode})
            if shows(cex):
                return Witness(tidy(cex, shows), True, Fraction(0))
        if attempt or index is None or not p.reduce_prefix:
            return None
        point = find_in_pieces(p, index, pred, bounds.pred_box(pred, box))
    return None


def _report_no_float(p: "Pass", index: int | None, allow: AllowSet, span: Span | None, name: str | None,
                     region, box: bounds.Box) -> list[Diagnostic]:
    """An interval whose exact set is not empty but holds no float (`p > x, p < x + 1e-20`): the
    compiled function falls back ("empty_set") there, so it is SSC104 too. The solver looks for a
    mode where the set is narrower than a few ulps (`narrow_pred`) and not exactly empty; the
    witness counts only if the compiled function, fed its floats, shows the empty set."""
    key = allow_key(allow)
    # First the pairs of bounds that can hold no float at all (`no_float_pred`, weaker than
    # `narrow`): a set over `[0, 15]` cut only by moving upper bounds always holds 0 where it is
    # not empty, so no mode shows the fallback and the solver is not asked (on the 1000-rule
    # `random` bench file, 19 of 19 such queries, all sat and none replayed).
    for kind, make in (("no float", no_float_pred), ("narrow", narrow_pred)):
        narrow = p.empty_preds.get((kind, key))
        if narrow is None:
            narrow = p.empty_preds[(kind, key)] = make(p.ir, allow)
        if (isinstance(narrow, Const) and not narrow.value) or bounds.truth(narrow, box) is False:
            return []
    # (`narrow` is now `narrow_pred`'s, the set the solver is asked about)
    emp = _empty(p, allow)
    who = f"rule `{name}`" if name is not None else "`otherwise`"
    c = p.compiler

    def shows(cex) -> bool:
        point = float_point(cex)
        if not assumptions_hold(p.ir, cex) or holds(emp, point):
            return False
        d = decide(p.compiled(), cex, index)
        if d is None or d.source != "fallback" or d.reason_code != "empty_set":
            return False
        return p.decides_at(index, point) and (index is not None or p.ir.otherwise is not None)

    # First a float point where the rule decides and the set is narrow (the sample, then random
    # points): the solver's model may sit where the rule holds only in rationals (`x == 3.86`), and
    # its replay then shows no fallback while a float mode elsewhere would.
    w = _point_witness(p, index, And.trusted(args=[narrow, Not.trusted(arg=emp)]), box, shows)
    if w is None:
        status, w = p.session.find(
            _with(p, region, lambda m: [c.pred(narrow, True, m), c.pred(emp, False, m)]),
            lambda model: counterexample(c.mode_of(model)),
            shows,
            check="SSC104",
            what=f"whether {who} can allow an interval that holds no float",
            rule=name,
            span=span,
        )
        if status != "sat" or w is None or not w.replayed:  # narrow is no proof: only a replay shows it
            return []
    shown, declared = _no_float_sets(p, w.counterexample)
    what_set = f"the allowed interval ({shown})" if shown else "an allowed interval"
    note = ("the declared range holds no float (SSC141 gives the range to declare instead)"
            if declared else
            "the interval is narrower than the spacing of floats there; widen it (its ends are exact "
            "rationals, the monitor's actions are floats)")
    return [
        diagnostic(
            CODE,
            f"{who} allows nothing at mode {mode_text(w.counterexample)}: {what_set} is not empty "
            "but holds no float, so the monitor falls back",
            span,
            path=p.path,
            rule=name,
            counterexample=w.counterexample,
            notes=[note],
        )
    ]


def _no_float_sets(p: "Pass", cex) -> tuple[str, bool]:
    """The interval controls whose exact set at the witness holds no float, as message text
    (`` `p` [2.64, 2.64] ``), and whether one of them is just its declared range."""
    from numerla_dsl.float_sets import float_interval
    from numerla_dsl.interpreter import Interpreter
    from numerla_dsl.rational import rational_text

    interp = Interpreter(p.ir)
    parts: list[str] = []
    declared = False
    for ctl in p.ir.controls:
        if not isinstance(ctl, Interval):
            continue
        got = interp.exact_interval(dict(cex.mode), ctl.name)
        if got is None or float_interval(*got) is not None:
            continue
        lo, lo_open, hi, hi_open = got
        parts.append(f"`{ctl.name}` in {'(' if lo_open else '['}{rational_text(lo)}, {rational_text(hi)}{')' if hi_open else ']'}")
        declared = declared or (lo, hi, lo_open, hi_open) == (ctl.lo, ctl.hi, False, False)
    return ", ".join(parts), declared


def _report_exact(p: "Pass", index: int | None, allow: AllowSet, span: Span | None, name: str | None,
                  region, box: bounds.Box) -> list[Diagnostic]:
    emp = _empty(p, allow)
    if isinstance(emp, Const) and not emp.value:
        return []
    if bounds.truth(emp, box) is False:
        p.session.stats.decided_by_bounds += 1
        return []
    who = f"rule `{name}`" if name is not None else "`otherwise`"
    what = f"whether {who} can allow nothing"
    c = p.compiler
    def shows(cex) -> bool:
        if not assumptions_hold(p.ir, cex) or not holds(emp, float_point(cex)):
            return False
        d = decide(p.compiled(), cex, index)
        # The compiled function answers an empty set with the fallback; the rule it was trying must
        # be this one (exactly: the first rule holding at the float point, `Pass.decides_at`).
        if d is None or d.source != "fallback" or d.reason_code != "empty_set":
            return False
        return p.decides_at(index, float_point(cex)) and (index is not None or p.ir.otherwise is not None)

    w = _point_witness(p, index, emp, box, shows)
    if w is not None:
        p.session.stats.decided_by_bounds += 1
    else:
        status, w = p.session.find(
            _with(p, region, lambda m: [c.pred(emp, True, m)]),
            lambda model: counterexample(c.mode_of(model)),
            shows,
            check="SSC104",
            what=what,
            rule=name,
            span=span,
        )
        if status != "sat" or w is None:
            return []
    point = float_point(w.counterexample)
    empties = [ctl for ctl, q in empty_controls(p.ir, allow).items() if holds(q, point)]
    sets = ", ".join(f"`{e}`" for e in empties) or "a control"
    return [
        diagnostic(
            CODE,
            f"{who} allows nothing at mode {mode_text(w.counterexample)}: the allowed set of {sets} is empty",
            span,
            path=p.path,
            rule=name,
            counterexample=w.counterexample,
            notes=replay_note(w.replayed, w.margin),
        )
    ]


def check_rule(p: "Pass", i: int) -> list[Diagnostic]:
    rule = p.ir.rules[i]
    return _report(p, i, rule.allow, rule.span, rule.name, p.region(i), p.boxes[i])


def check_otherwise(p: "Pass") -> list[Diagnostic]:
    """Called only when some mode reaches `otherwise` (the no-rule region is not empty)."""
    if p.ir.otherwise is None:
        return []
    o = p.ir.otherwise
    return _report(p, None, o.allow, o.span, None, p.region(None), p.space)


def _with(p: "Pass", region, extra):
    """The region and the `extra` formulas; the prefix grown lazily (`Session.find`) except in the
    reference pass (`reduce_prefix=False`), which asks the whole region."""
    if p.reduce_prefix:
        return region.plus(extra)
    return lambda m: [*region(m), *extra(m)]
