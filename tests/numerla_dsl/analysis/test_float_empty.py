"""Allowed sets whose exact meaning is not empty but whose float meaning is (SSC104, SSC141).

The monitor's actions are floats, and its allowed sets are the floats of the exact sets
(`numerla_dsl.float_sets`), so an exact set that holds no float is empty to it ("empty_set"). The
kinds of allowed set, and where each can hold no float:
* an interval cut by bounds: `p > x, p < x + 1e-20`, `p == 0.1`, `p >= x / 10, p <= x / 10`;
* `*` (no constraint on the control): the declared range alone, `param p : real [2.64, 2.64]`;
* a forbid that narrows what a rule leaves wide (`forbid f: p > 2.64 when ...` over `p >= 2.64`);
* an enumerated set (a discrete action's choices): never, since its masks are exact (a choice is
  the exact number written, the float action picks the choice whose float it is).
The unit tests show each kind; the property test draws random files made of these pieces and
checks lint's SSC104 against the runtime's `empty_set` on a grid of modes, both ways
(`verdict_oracle.check_verdicts`): every decider that the runtime shows empty somewhere is
reported, and every report's witness replays to `empty_set` in the compiled function.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl import ir as I
from numerla_dsl.analysis import run_all
from numerla_dsl.compiled import Ruleset
from numerla_dsl.float_sets import float_interval
from numerla_dsl.frontend import check
from numerla_dsl.lint import LintOptions
from tests.numerla_dsl.analysis.verdict_oracle import check_verdicts
from tests.strategies import GeneratedRuleset


def _lint(text: str) -> tuple[I.RulesetIR, list]:
    ir, diags = check(text, "f.ssc")
    assert ir is not None, [d.message for d in diags]
    return ir, run_all(ir, LintOptions(timeout=20.0))


def _reported(found: list, code: str = "SSC104") -> set:
    return {d.rule for d in found if d.code == code}


HEAD = "ruleset f \"float-empty sets\"\n\nmode {\n  x : real [0, 10]\n}\n\n"


def test_a_declared_range_without_a_float_is_empty_for_every_decider() -> None:
    # the verdict fuzzer's finding (fuzz/corpus/verdict/float_free_declared_range): `otherwise allow *`
    # over `param p : real [2.64, 2.64]` was empty everywhere at runtime and clean in lint
    text = HEAD + "action u : {0, 1}\nparam p : real [2.64, 2.64]\n\nrule r1:\n  when x > 5\n  allow u == 1\n\n" \
                  "otherwise allow *\nfallback u = 0, p = 2.64\n"
    ir, found = _lint(text)
    assert _reported(found) == {"r1", None}
    (decl,) = [d for d in found if d.code == "SSC141"]
    assert decl.line == 8 and "[2.64, 2.6400000000000002]" in decl.notes[0]
    rs = Ruleset.from_ir(ir)
    for d in found:
        if d.code == "SSC104":
            got = rs.decide(dict(d.counterexample.mode))
            assert (got.source, got.reason_code) == ("fallback", "empty_set")
            assert "`p` in [2.64, 2.64]" in d.message and "SSC141" in d.notes[0]


def test_a_rule_whose_solver_model_holds_only_in_rationals_is_still_reported() -> None:
    # found by test_differential (random seed): r0 holds where `e2 == m2_0` and where `x0 == 3.86`
    # exactly, which no float is; the solver's model sat on x0 = 3.86, whose float replay decides no
    # rule, so r0 went unreported although every float mode with e2 == m2_0 falls back empty
    text = ('ruleset gen "a generated rule file"\n'
            '\n'
            'mode {\n'
            '  x0 : real [0, 16]\n'
            '  x1 : real [0, 1]\n'
            '  e2 : {m2_0, m2_1, m2_2}\n'
            '  x3 : real [0, 1]\n'
            '  x4 : real [0, 1]\n'
            '  e5 : {m5_0, m5_1}\n'
            '}\n'
            '\n'
            'action p0 : real [3.63, 3.63]\n'
            'action a1 : {0}\n'
            'assume e2 not in {m2_1}\n'
            '\n'
            'rule r0:\n'
            '  when not ((e2 not in {m2_0}) and (x0 - 4 != -0.14))\n'
            '  allow *\n'
            '\n'
            'fallback p0 = 3.63, a1 = 0\n')
    ir, found = _lint(text)
    assert _reported(found) == {"r0"}
    (d,) = [d for d in found if d.code == "SSC104"]
    got = Ruleset.from_ir(ir).decide(dict(d.counterexample.mode))
    assert (got.source, got.reason_code) == ("fallback", "empty_set")


def test_each_kind_of_float_empty_interval_is_reported_with_a_replayed_witness() -> None:
    text = HEAD + "param p : real [0, 5]\n\nforbid f: p > 2.64 when x > 8\n\n" \
                  "rule point: when x > 9.5 allow p == 2.64\n" \
                  "rule narrowed: when x > 8 allow p >= 2.64\n" \
                  "rule moving: when x > 4 allow p >= x / 10, p <= x / 10\n" \
                  "rule tiny: when x > 2 allow p > x / 4, p < x / 4 + 0.00000000000000000001\n" \
                  "otherwise allow p >= 1, p <= 2\nfallback p = 0\n"
    ir, found = _lint(text)
    assert _reported(found) == {"point", "narrowed", "moving", "tiny"}
    assert not _reported(found, "SSC141")  # [0, 5] holds floats
    rs = Ruleset.from_ir(ir)
    for d in found:
        got = rs.decide(dict(d.counterexample.mode))
        assert (got.source, got.reason_code) == ("fallback", "empty_set"), d.message


def test_enumerated_sets_are_exact_so_never_float_empty() -> None:
    # 0.1 is no float, but the choice is the number written: `a <= x / 10` at x = 1 keeps it
    text = HEAD + "action a : {0.1, 0.2}\n\nrule r: when x >= 1 allow a <= x / 10\notherwise allow *\nfallback a = 0.1\n"
    ir, found = _lint(text)
    assert not [d for d in found if d.code in ("SSC104", "SSC141")]
    d = Ruleset.from_ir(ir).decide({"x": 1.0})
    assert d.source == "rule" and d.masks["a"].tolist() == [True, False]


def test_a_fallback_value_that_is_no_float_is_applied_as_the_float_inside_the_range() -> None:
    from runtime.embedding.monitor import Monitor

    text = HEAD + "param p : real [0, 0.1]\n\nrule r: when x > 1 allow p >= 0.05\notherwise allow *\nfallback p = 0.1\n" \
                  "require q: x > 20 => p <= 0.1\n"
    ir, found = _lint(text)
    inside = math.nextafter(0.1, 0)  # float(0.1) is 5.5e-18 above 1/10, outside the range
    assert Fraction(inside) < Fraction(1, 10) < Fraction(0.1)
    d = Ruleset.from_ir(ir).decide({"x": math.nan})
    assert d.source == "fallback" and d.intervals["p"] == (inside, inside)
    from numerla_dsl.interpreter import Interpreter

    assert Interpreter(ir).decide({"x": math.nan}).intervals["p"] == (inside, inside)
    applied, rec = Monitor(Ruleset.from_ir(ir), action="p").filter({"x": math.nan}, 0.07, None)
    assert rec.source == "fallback" and applied == inside
    assert not [d for d in found if d.code == "SSC105"]


def test_a_requirement_is_checked_on_the_float_the_fallback_applies() -> None:
    # exactly, the fallback p = 0.1 meets `p >= 0.1`; the float applied (the one inside [0, 0.1]) does not
    text = HEAD + "param p : real [0, 0.1]\n\nrule r: when x > 1 allow p >= 0.05\nfallback p = 0.1\n" \
                  "require q: x <= 1 => p >= 0.1\n"
    _, found = _lint(text)
    (broken,) = [d for d in found if d.code == "SSC105"]
    assert "`q`" in broken.message and broken.counterexample.action == {"p": math.nextafter(0.1, 0)}


# ---------------------------------------------------------------------- the property test

# constants that are no float (2.64, 0.1, 1/3 as a bound), floats (0.5, 1), and tiny offsets
_POINTS = ["2.64", "0.1", "0.5", "1", "3.3"]
_RANGES = ["[0, 5]", "[2.64, 2.64]", "[0.5, 0.5]", "[1.00000000000000001, 1.00000000000000002]", "[-1, 1]",
           "[0.1, 0.3]"]


@st.composite
def float_hostile_files(draw) -> GeneratedRuleset:
    """A small rule file built from the pieces that can make an allowed set float-empty (see the
    module doc), with the thresholds of its guards for the grid of modes."""
    thresholds: list[Fraction] = []
    two = draw(st.booleans())
    mode = "  x : real [0, 10]\n" + ("  y : real [0, 4]\n" if two else "")
    p_range = draw(st.sampled_from(_RANGES))
    lines = [f'ruleset f "a float-hostile file"\n\nmode {{\n{mode}}}\n',
             f"param p : {p_range.join(['real ', ''])}"]
    has_a = draw(st.booleans())
    if has_a:
        lines.append("action a : {0.1, 0.2, 0.25}")
    lines.append("")
    plo, phi = (Fraction(e) for e in p_range.strip("[]").split(", "))

    def p_set() -> str:
        kind = draw(st.sampled_from(["star", "point", "moving", "tiny", "band", "half"]))
        c = draw(st.sampled_from(_POINTS))
        if kind == "star":
            return "*"
        if kind == "point":
            v = Fraction(c)
            return f"p == {c}" if plo <= v <= phi else "*"
        if kind == "moving":
            k = draw(st.sampled_from(["x / 10", "x / 3", "x - 2.64", "x / 4 + 0.1"] + (["y / 10", "(x + y) / 7"] if two else [])))
            return f"p >= {k}, p <= {k}"
        if kind == "tiny":
            k = draw(st.sampled_from(["x / 4", "x", "x / 10 + 0.1"]))
            return f"p > {k}, p < {k} + 0.00000000000000000001"
        if kind == "band":
            return f"p >= {c}, p <= {draw(st.sampled_from(_POINTS))}"
        return f"p {draw(st.sampled_from(['>=', '<=', '>', '<']))} {c}"

    def a_set() -> str:
        return draw(st.sampled_from(["a <= x / 10", "a == 0.1", "a >= x / 40", "a in {0.2, 0.25}"]))

    def allow() -> str:
        parts = [s for s in [p_set()] if s != "*"]
        if has_a and draw(st.booleans()):
            parts.append(a_set())
        return ", ".join(parts) or "*"

    if draw(st.booleans()):
        c = draw(st.sampled_from(["2.64", "1", "0.1"]))
        t = draw(st.integers(1, 9))
        thresholds.append(Fraction(t))
        lines.append(f"forbid f: p {draw(st.sampled_from(['>', '<']))} {c} when x > {t}\n")
    for k in range(draw(st.integers(0, 3))):
        t = draw(st.integers(1, 9))
        thresholds.append(Fraction(t))
        guard = f"x {draw(st.sampled_from(['>', '<=']))} {t}" + (f" and y < x" if two and draw(st.booleans()) else "")
        lines.append(f"rule r{k}: when {guard} allow {allow()}")
    if draw(st.booleans()):
        lines.append(f"otherwise allow {allow()}")
    fallback = f"fallback p = {p_range[1:].split(',')[0]}" + (", a = 0.1" if has_a else "")
    lines.append(fallback)
    text = "\n".join(lines) + "\n"
    ir, diags = check(text, "f.ssc")
    assert ir is not None, (text, [d.message for d in diags])
    return GeneratedRuleset(ir=ir, text=text, thresholds={"x": thresholds, "y": []})


def _grid(gen: GeneratedRuleset) -> np.ndarray:
    """Every threshold and the floats either side, the ends, the midpoints and the points where the
    moving bounds of `float_hostile_files` are floats or not (multiples of 1/10 and of 2.64)."""
    xs = {0.0, 10.0, 2.64, 5.28, 26.4 / 10, 1 / 3, 2.0, 3.3, 7.0}
    for t in gen.thresholds["x"]:
        f = float(t)
        xs |= {f, math.nextafter(f, math.inf), math.nextafter(f, -math.inf)}
    xs |= {k / 4 for k in range(41)}
    pts = sorted(x for x in xs if 0 <= x <= 10)
    pts += [(a + b) / 2 for a, b in zip(pts, pts[1:])]
    if len(gen.ir.mode) == 1:
        return np.array(sorted(set(pts)), dtype=float).reshape(-1, 1)
    ys = [0.0, 0.5, 1.0, 2.64, 3.3, 4.0]
    return np.array([(x, y) for x in sorted(set(pts)) for y in ys], dtype=float)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(gen=float_hostile_files())
def test_lint_says_ssc104_exactly_where_the_runtime_says_empty_set(gen: GeneratedRuleset) -> None:
    found = run_all(gen.ir, LintOptions(timeout=20.0))
    assert "SSC107" not in {d.code for d in found}, gen.text
    check_verdicts(gen, _grid(gen), found)  # empty_set at a grid mode => SSC104 for its decider; witnesses replay
    rs = Ruleset.from_ir(gen.ir)
    for d in found:
        if d.code == "SSC104":
            got = rs.decide(dict(d.counterexample.mode))
            assert (got.source, got.reason_code) == ("fallback", "empty_set"), (gen.text, d.message)
    p = gen.ir.control("p")
    assert ("SSC141" in {d.code for d in found}) == (float_interval(p.lo, False, p.hi, False) is None)
