"""The emptiness predicates of allowed sets (`analysis.empty_predicate`).

`no_float_pred` is SSC104's prefilter for the no-float search: where it is false, no mode may show
the runtime's "empty_set" fallback on a set that is exactly not empty, so the solver is not asked.
The property tests hold it to that contract at the grid modes of the float-hostile files (every
mode where the decider's exact set is not empty and holds no float satisfies it, and it implies
`narrow_pred`), and check that lint gives the same verdicts with the prefilter and without it.
"""

from __future__ import annotations

from fractions import Fraction

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from numerla_dsl import ir as I
from numerla_dsl.analysis import empty_predicate, run_all
from numerla_dsl.analysis.empty_predicate import narrow_pred, no_float_pred
from numerla_dsl.float_sets import float_interval
from numerla_dsl.frontend import check
from numerla_dsl.interpreter import Decision, Interpreter, holds
from numerla_dsl.lint import LintOptions
from tests.numerla_dsl.analysis.test_float_empty import _grid, float_hostile_files
from tests.strategies import GeneratedRuleset


def _ir(text: str) -> I.RulesetIR:
    ir, diags = check(text, "f.ssc")
    assert ir is not None, [d.message for d in diags]
    return ir


def _allow(ir: I.RulesetIR, name: str) -> I.AllowSet:
    return next(r.allow for r in ir.rules if r.name == name)


HEAD = 'ruleset f "no-float sets"\n\nmode {\n  x : real [0, 10]\n}\n\nparam p : real [0, 15]\n\n'


def test_a_set_with_a_closed_float_end_never_holds_no_float() -> None:
    # [0, x + 1] always holds 0 where it is not empty; p >= 2.5 holds 2.5 below any upper bound that
    # leaves the set not empty; only open or non-float ends can leave a non-empty set without a float
    ir = _ir(HEAD + "rule up: when x > 1 allow p <= x + 1\n"
                    "rule low: when x > 2 allow p >= 2.5, p <= x / 4\n"
                    "rule open: when x > 3 allow p > 2.5, p <= x / 4\n"
                    "rule odd: when x > 4 allow p >= 0.1, p <= x / 4\n"
                    "rule tiny: when x > 5 allow p > x, p < x + 0.00000000000000000001\n"
                    "otherwise allow *\nfallback p = 0\n")
    never = I.Const(value=False)
    assert no_float_pred(ir, _allow(ir, "up")) == never
    assert no_float_pred(ir, _allow(ir, "low")) == never
    assert no_float_pred(ir, ir.otherwise.allow) == never  # [0, 15]
    for name in ("open", "odd", "tiny"):
        assert no_float_pred(ir, _allow(ir, name)) != never, name
        assert narrow_pred(ir, _allow(ir, name)) != never, name
    # narrow_pred keeps every pair: `up` is narrow near x = -1 (outside the space, but not constant)
    assert narrow_pred(ir, _allow(ir, "up")) != never


def _decider_allow(ir: I.RulesetIR, interp: Interpreter, mode: dict) -> I.AllowSet | None:
    values = interp.read(mode)
    if isinstance(values, Decision):  # a fallback: out of the space
        return None
    k = interp.deciding_index(values)
    if k is not None:
        return ir.rules[k].allow
    return ir.otherwise.allow if ir.otherwise is not None else None


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(gen=float_hostile_files())
def test_no_float_pred_holds_wherever_a_set_is_not_empty_and_holds_no_float(gen: GeneratedRuleset) -> None:
    _check_no_float_pred(gen)


def _check_no_float_pred(gen: GeneratedRuleset) -> None:
    """At every grid mode: where the decider's exact set on `p` is not empty and holds no float,
    `no_float_pred` of its allowed set holds; and wherever it holds, `narrow_pred` does."""
    ir = gen.ir
    interp = Interpreter(ir)
    names = [v.name for v in ir.mode]
    p = ir.control("p")
    for row in _grid(gen):
        mode = dict(zip(names, row.tolist()))
        allow = _decider_allow(ir, interp, mode)
        if allow is None:
            continue
        point = {n: Fraction(v) for n, v in mode.items()}
        got, narrow = holds(no_float_pred(ir, allow), point), holds(narrow_pred(ir, allow), point)
        assert not got or narrow, (gen.text, mode)  # no_float_pred implies narrow_pred
        exact = interp.exact_interval(mode, "p")
        if exact is None:
            continue
        lo, lo_open, hi, hi_open = exact
        not_empty = lo < hi or (lo == hi and not lo_open and not hi_open)
        if not_empty and float_interval(lo, lo_open, hi, hi_open) is None:
            assert got, (gen.text, mode, exact, p)


# constant ends that are floats (0.5, 1, 2.64 is not) and the same plus or minus a tiny step (no
# float), moving ends that are floats at some grid modes and not at others
_ENDS = ["0.5", "1", "2.64", "0.1", "0.5 + 0.00000000000000000001", "1 - 0.00000000000000000001",
         "x / 10", "x / 10 + 0.00000000000000000001", "x / 4", "x - 5"]


@st.composite
def one_rule_sets(draw) -> GeneratedRuleset:
    """One rule deciding everywhere, its set on `p` cut by two to four bounds drawn from `_ENDS`
    (open or closed, or `p == END`), over a declared range that may itself hold no float."""
    lo, hi = draw(st.sampled_from([("0", "15"), ("0.5", "1"), ("2.64", "2.64"), ("0.5", "0.5"),
                                   ("1.00000000000000001", "1.00000000000000002")]))
    cons = []
    for _ in range(draw(st.integers(1, 4))):
        cons.append(f"p {draw(st.sampled_from(['>', '>=', '<', '<=', '==']))} {draw(st.sampled_from(_ENDS))}")
    forbid = ""
    if draw(st.booleans()):
        forbid = f"forbid f: p {draw(st.sampled_from(['>', '<']))} {draw(st.sampled_from(_ENDS))} when x > 5\n\n"
    text = (f'ruleset f "one set"\n\nmode {{\n  x : real [0, 10]\n}}\n\nparam p : real [{lo}, {hi}]\n\n{forbid}'
            f"rule r: when x >= 0 allow {', '.join(cons)}\nfallback p = {lo}\n")
    ir, diags = check(text, "f.ssc")
    assume(ir is not None)  # (`p == x / 4` is no allowed set: a point must be a number)
    return GeneratedRuleset(ir=ir, text=text, thresholds={"x": [Fraction(5)], "y": []})


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(gen=one_rule_sets())
def test_no_float_pred_holds_wherever_one_rules_set_holds_no_float(gen: GeneratedRuleset) -> None:
    _check_no_float_pred(gen)


def _verdicts(found: list) -> list[tuple]:
    return sorted((d.code, d.rule or "", d.line) for d in found)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(gen=float_hostile_files())
def test_the_no_float_prefilter_changes_no_verdict(gen: GeneratedRuleset) -> None:
    with_filter = run_all(gen.ir, LintOptions(timeout=20.0))
    original = empty_predicate.no_float_pred
    from numerla_dsl.analysis import empty_set

    empty_set.no_float_pred = empty_predicate.narrow_pred  # the filter off: the old, weaker one
    try:
        without = run_all(gen.ir, LintOptions(timeout=20.0))
    finally:
        empty_set.no_float_pred = original
    assert _verdicts(with_filter) == _verdicts(without), gen.text
