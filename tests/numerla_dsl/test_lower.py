"""Lowering to the IR: the conventions of ir.py, exact numbers, and the front-end checks."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl import ir
from numerla_dsl.frontend import check, parse_ir
from numerla_dsl.diagnostics import RulesetError

ROOT = Path(__file__).resolve().parents[2]
HEAD = """ruleset t
mode {
  d : real [0, 100]
  v : real [0, 20]
  light : {red, yellow, green}
}
action throttle : {1.0, 0.5, 0.0, -0.5, -1.0}
action lane : {LEFT, IDLE, RIGHT}
param speed : real [0, 15]
let gap = d - 40
let gap2 = 2 * gap + v / 4
"""
TAIL = "fallback throttle = -1.0, lane = IDLE, speed = 0\n"


def lower(body: str) -> ir.RulesetIR:
    return parse_ir(HEAD + body + TAIL)


def codes(body: str) -> list[str]:
    result, diags = check(HEAD + body + TAIL)
    assert result is None or not any(d.severity == "error" for d in diags)
    return [d.code for d in diags]


def test_example_file_lowers_to_the_expected_ir() -> None:
    r = parse_ir((ROOT / "rules" / "example.ssc").read_text())
    assert r.name == "crosswalk" and [v.name for v in r.mode] == ["d_car", "v_car", "d_ped", "v_ped", "light"]
    assert r.mode[4].members == ["unseen", "red", "yellow", "green"]
    throttle = r.control("throttle")
    assert throttle.choices[2] == Fraction(1, 4) and throttle.role == "action"
    assert r.control("target_speed").role == "param"
    far, walk, slow = r.rules
    # lets inlined, comparisons normalised to `expr OP 0`
    assert far.when == ir.Cmp(expr=ir.Linear(coeffs={"d_car": Fraction(1)}, const=Fraction(-70)), op=">",
                              span=far.when.span, text="to_crossing > 30")
    assert isinstance(slow.when, ir.And) and len(slow.when.args) == 2
    chain = slow.when.args[0]
    assert isinstance(chain, ir.And) and [a.op for a in chain.args] == ["<=", "<"]
    assert chain.args[0].expr == ir.Linear(coeffs={"d_car": Fraction(-1)}, const=Fraction(40))
    assert walk.allow.constraints[0] == ir.Bound(control="throttle", op="<=", bound=ir.Linear(const=Fraction(-1, 4)),
                                                 span=walk.allow.constraints[0].span, text="throttle <= -0.25")
    assert r.otherwise.allow.constraints[0].values == [Fraction(x) for x in ("0.5", "0.25", "0", "-0.25", "-0.5", "-1")]
    assert r.fallback.values == {"throttle": Fraction(-1), "target_speed": Fraction(0)}
    (assume,) = r.assumes
    assert isinstance(assume.pred, ir.Or) and isinstance(assume.pred.args[0], ir.Not)
    (req,) = r.requires
    assert req.name == "no_push_on_green" and isinstance(req.constraint, ir.CtlCmp)
    assert req.constraint.control == "throttle" and req.constraint.op == "<="


def test_numbers_are_exact_rationals_from_the_decimal_text() -> None:
    r = lower("rule a: when d > 0.1 + 0.2 and v < 1e-3 * 3 allow *\n")
    a, b = r.rules[0].when.args
    assert a.expr.const == -Fraction(3, 10)  # not 0.30000000000000004
    assert b.expr.const == -Fraction(3, 1000)


def test_enum_inequality_and_not_in_lower_to_the_complement() -> None:
    r = lower("rule a: when light != red allow *\nrule b: when light not in {red, green} allow *\n")
    assert r.rules[0].when == ir.EnumIn(var="light", members=["yellow", "green"], span=r.rules[0].when.span,
                                        text="light != red")
    assert r.rules[1].when.members == ["yellow"]


def test_implies_lowers_to_or_not() -> None:
    r = lower("assume light == red => v == 0\n")
    p = r.assumes[0].pred
    assert isinstance(p, ir.Or) and isinstance(p.args[0], ir.Not) and p.args[0].arg.kind == "enum_in"


def test_lets_chain_and_linear_arithmetic() -> None:
    r = lower("rule a: when gap2 - (d - v) / 2 >= 3 allow *\n")
    lin = r.rules[0].when.expr
    # 2(d - 40) + v/4 - d/2 + v/2 - 3
    assert lin.coeffs == {"d": Fraction(3, 2), "v": Fraction(3, 4)} and lin.const == Fraction(-83)


def test_allowed_set_forms() -> None:
    r = lower(
        "rule a: when true allow throttle != 0.5, lane != LEFT, 1 >= speed, -0.5 <= throttle <= 0.5\n"
        "rule b: when true allow throttle == 0.0, speed == 5, lane in {LEFT, RIGHT}, speed <= v - 1\n"
    )
    a, b = (rule.allow.constraints for rule in r.rules)
    assert a[0] == ir.Member(control="throttle", values=[Fraction(1), Fraction(0), Fraction(-1, 2), Fraction(-1)],
                             span=a[0].span, text=a[0].text)
    assert a[1].values == ["IDLE", "RIGHT"]
    assert (a[2].control, a[2].op, a[2].bound.const) == ("speed", "<=", 1)  # flipped
    assert [(c.op, c.bound.const) for c in a[3:]] == [(">=", Fraction(-1, 2)), ("<=", Fraction(1, 2))]
    assert b[0].kind == "member" and b[0].values == [Fraction(0)]
    assert b[1] == ir.Bound(control="speed", op="==", bound=ir.Linear(const=Fraction(5)), span=b[1].span, text="speed == 5")
    assert b[2].values == ["LEFT", "RIGHT"]
    assert b[3].bound == ir.Linear(coeffs={"v": Fraction(1)}, const=Fraction(-1))


def test_require_forms() -> None:
    r = lower(
        "require a: light == red => throttle <= 0 and lane != LEFT\n"
        "require b: throttle in {0.0, -1.0} or speed < v\n"
        "require c: (light == red => v < 1) => throttle == 0.0\n"
    )
    a, b, c = r.requires
    assert a.pred.kind == "enum_in" and a.constraint.kind == "and"
    assert a.constraint.args[1] == ir.CtlIn(control="lane", values=["IDLE", "RIGHT"], span=a.constraint.args[1].span,
                                            text="lane != LEFT")
    assert b.pred == ir.Const(value=True, span=b.pred.span, text="true")
    assert b.constraint.args[0].values == [Fraction(0), Fraction(-1)]
    assert b.constraint.args[1].bound.coeffs == {"v": Fraction(1)}
    assert c.pred.kind == "or" and c.constraint.kind == "ctl_cmp"


def test_spans_and_texts_point_into_the_source() -> None:
    text = HEAD + "rule a:\n  when d > 1 and light == red\n  allow *\n" + TAIL
    r = parse_ir(text)
    lines = text.split("\n")
    when = r.rules[0].when
    for node in [when, *when.args]:
        s = node.span
        assert lines[s.line - 1][s.column - 1 : s.end_column - 1] == node.text


@pytest.mark.parametrize(
    "body, code",
    [
        ("rule a: when dd > 1 allow *\n", "SSC002"),
        ("rule a: when d > 1 allow throtle <= 0\n", "SSC002"),
        ("rule a: when throttle > 0 allow *\n", "SSC003"),
        ("rule a: when d > 1 allow v <= 0\n", "SSC003"),
        ("rule a: when light == 2 allow *\n", "SSC003"),
        ("rule a: when light > red allow *\n", "SSC003"),
        ("rule a: when d > 1 allow speed != 3\n", "SSC003"),
        ("rule a: when d > 1 allow lane <= 3\n", "SSC003"),
        ("rule a: when d > 1 allow throttle in {LEFT}\n", "SSC003"),
        ("rule a: when d > 1 allow speed in {1}\n", "SSC003"),
        ("let bad = speed + 1\n", "SSC003"),
        ("assume throttle == 0\n", "SSC003"),
        ("rule a: when d / v > 1 allow *\n", "SSC004"),
        ("rule a: when gap ^ 9 > 1 allow *\n", "SSC004"),
        ("rule a: when d / (v - 1) > 1 allow *\n", "SSC004"),
        ("rule a: when d / (3 - 3) > 1 allow *\n", "SSC004"),
        ("let gap = 3\n", "SSC005"),
        ("rule a: when true allow *\nrule a: when true allow *\n", "SSC005"),
        ("rule a: when light == blue allow *\n", "SSC006"),
        ("rule a: when d > 1 allow throttle == 0.25\n", "SSC006"),
        ("rule a: when d > 1 allow lane == UP\n", "SSC006"),
        ("rule a: when d > 1 allow speed == 20\n", "SSC006"),
        ("rule a: when d == 101 allow *\n", "SSC006"),
        ("rule a: when d > 1e99999 allow *\n", "SSC006"),
        ("rule a: when d > 1 allow throttle in {}\n", "SSC008"),
    ],
)
def test_front_end_codes(body: str, code: str) -> None:
    assert code in codes(body)


def test_undefined_name_suggests_a_close_one() -> None:
    _, diags = check(HEAD + "rule a: when gapp > 1 allow *\n" + TAIL)
    (d,) = diags
    assert d.code == "SSC002" and "did you mean `gap`?" in d.notes
    assert (d.line, d.column, d.end_column) == (12, 14, 18)


@pytest.mark.parametrize(
    "fallback, fragment",
    [
        ("", "no `fallback`"),
        ("fallback throttle = -1.0, lane = IDLE\n", "no value for `speed`"),
        ("fallback throttle = 0.3, lane = IDLE, speed = 0\n", "not a choice"),
        ("fallback throttle = 1.0, lane = IDLE, speed = 16\n", "outside the range"),
    ],
)
def test_fallback_checks(fallback: str, fragment: str) -> None:
    result, diags = check(HEAD + fallback)
    assert result is None
    assert any(d.code == "SSC007" and fragment in d.message for d in diags)


def test_parse_raises_one_exception_with_all_diagnostics() -> None:
    with pytest.raises(RulesetError) as info:
        parse_ir(HEAD + "rule a: when dd > 1 allow *\nrule b: when d / v > 0 allow *\nrule c: when (d > allow *\n" + TAIL)
    assert [d.code for d in info.value.diagnostics] == ["SSC002", "SSC004", "SSC001"]


def test_documented_choices_where_the_contract_is_silent() -> None:
    r = parse_ir(
        "ruleset t\nmode { a : real [0, 1] }\nparam gain : {1, 2, 4}\nmode { b : {p, q} }\n"
        "rule r: when a > 0.5 and b == p allow gain in {2, 4}\nfallback gain = 1\n"
        "let late = a * 2\n"  # a let may come after the rules that do not use it
    )
    assert [v.name for v in r.mode] == ["a", "b"]  # mode blocks merge in order
    gain = r.control("gain")
    assert isinstance(gain, ir.NumericChoice) and gain.role == "param"
    assert r.rules[0].allow.constraints[0].values == [Fraction(2), Fraction(4)]
    # a real expression in a set of numbers is a disjunction of equalities
    r = lower("rule a: when d in {1, 2} and v not in {0} allow *\n")
    in_set, not_in = r.rules[0].when.args
    assert isinstance(in_set, ir.Or) and [c.op for c in in_set.args] == ["==", "=="]
    assert isinstance(not_in, ir.And) and [c.op for c in not_in.args] == ["!="]


# -- grammar version 2: named predicates, polynomials, min / max / abs ------------------------


def test_named_predicate_is_inlined_with_the_use_span_around_the_definition() -> None:
    r = lower("let fast = v > 10 and light != red\nrule a: when fast and d < 5 allow *\n")
    use = r.rules[0].when.args[0]
    assert isinstance(use, ir.And) and use.text == "fast" and use.span.line == 13
    inner = use.args[0]
    assert isinstance(inner, ir.And) and inner.span.line == 12 and inner.args[0].text == "v > 10"
    assert [l.name for l in r.lets][-1] == "fast" and r.lets[-1].pred is not None and r.lets[-1].expr is None


def test_polynomials_lower_to_poly_and_linear_stays_linear() -> None:
    r = lower("rule a: when v * v / 16 <= d - 2.9 and 2 * 3 * v > 1 allow speed <= min(15, v^2)\n")
    poly, lin = r.rules[0].when.args
    assert isinstance(poly.expr, ir.Poly) and isinstance(lin.expr, ir.Linear)
    (m,) = [t for t in poly.expr.terms if len(t.factors) == 2]
    assert m.factors == ["v", "v"] and m.coeff == Fraction(1, 16)
    bound = r.rules[0].allow.constraints[0].bound
    assert isinstance(bound, ir.Poly) and bound.terms[0].factors[0].fn == "min"


@pytest.mark.parametrize(
    "body, code, fragment",
    [
        ("rule a: when sqrt(d) > 1 allow *\n", "SSC002", "unknown function `sqrt`"),
        ("rule a: when abs(d, v) > 1 allow *\n", "SSC003", "takes one argument"),
        ("rule a: when min(d) > 1 allow *\n", "SSC003", "takes two or more"),
        ("rule a: when v allow *\n", "SSC003", "is a number, not a condition"),
        ("let p = d > 1\nrule a: when p + 1 > 2 allow *\n", "SSC003", "used where a number is needed"),
        ("rule a: when (d > 1) * 2 > 1 allow *\n", "SSC003", "used where a number is needed"),
        ("rule a: when light allow *\n", "SSC003", "used where a condition is needed"),
        ("rule a: when d / v > 1 allow *\n", "SSC004", "depends on the mode"),
        ("rule a: when v^-1 > 1 allow *\n", "SSC001", ""),
    ],
)
def test_v2_mistakes_say_what_to_write(body: str, code: str, fragment: str) -> None:
    result, diags = check(HEAD + body + TAIL)
    assert result is None and [d.code for d in diags] == [code], [d.message for d in diags]
    assert fragment in diags[0].message
    assert diags[0].notes  # every one says what to write instead


def test_version_1_files_lower_to_linear_ir_only() -> None:
    v1 = [ROOT / "rules" / "example.ssc", ROOT / "tests" / "numerla_dsl" / "analysis" / "crosswalk_v1.ssc"]
    for path in v1:
        r = parse_ir(path.read_text(), str(path))
        dump = r.model_dump_json()
        assert '"kind":"poly"' not in dump and '"kind":"call"' not in dump, path


# -- grammar version 2: rule families ---------------------------------------------------------


def test_rule_family_expands_in_order_with_the_index_as_a_constant() -> None:
    r = lower("rule band[k in 0..2] \"bands\": when 5 * k <= v < 5 * k + 5 allow throttle <= 1 - k / 2\n"
              "rule grid[i in 0..1, j in 1..2]: when d > 10 * i + j allow *\n")
    assert [x.name for x in r.rules] == ["band[0]", "band[1]", "band[2]", "grid[0,1]", "grid[0,2]", "grid[1,1]", "grid[1,2]"]
    b2 = r.rules[2]
    assert b2.description == "bands" and b2.span.line == 12
    lo, hi = b2.when.args
    assert lo.expr == ir.Linear(coeffs={"v": Fraction(-1)}, const=Fraction(10)) and lo.text == "5 * 2 <= v"
    assert b2.allow.constraints[0].bound == ir.Linear(const=Fraction(0)) and b2.allow.constraints[0].op == "<="


def test_a_diagnostic_in_an_instance_points_at_the_family_and_names_it_once() -> None:
    result, diags = check(HEAD + "rule r[k in 0..5]: when d == 30 * k and dd > 1 allow *\n" + TAIL)
    assert result is None
    by_code = {d.code: d for d in diags}
    assert sorted(d.code for d in diags) == ["SSC002", "SSC006", "SSC006"]  # dd once; 120 and 150
    assert by_code["SSC002"].notes[0] == "in the instance `r[0]` of the rule family `r`"
    assert [d.rule for d in diags if d.code == "SSC006"] == ["r[4]", "r[5]"]
    assert all(d.line == 12 for d in diags)


@pytest.mark.parametrize(
    "family, code",
    [("k in 3..1", "SSC009"), ("k in 0..2.5", "SSC009"), ("k in 0..99999", "SSC009"), ("d in 0..2", "SSC005"),
     ("k in 0..2, k in 0..1", "SSC005")],
)
def test_bad_family_ranges(family: str, code: str) -> None:
    result, diags = check(HEAD + f"rule r[{family}]: when d > 1 allow *\n" + TAIL)
    assert result is None and [d.code for d in diags] == [code]


# -- grammar version 2: forbid -----------------------------------------------------------------


def test_forbid_lowers_to_the_complement_of_each_forbidden_constraint() -> None:
    r = lower("forbid no_push \"never towards red\": throttle > 0, lane == LEFT when light == red\n"
              "forbid cap: speed > v when v > 10\nrule a: when true allow *\n")
    f, g = r.forbids
    assert f.name == "no_push" and f.description == "never towards red" and f.when.text == "light == red"
    assert [c.values for c in f.allow.constraints] == [[Fraction(0), Fraction(-1, 2), Fraction(-1)], ["IDLE", "RIGHT"]]
    (c,) = g.allow.constraints
    assert (c.control, c.op, c.bound) == ("speed", "<=", ir.Linear(coeffs={"v": Fraction(1)}))


@pytest.mark.parametrize("forbidden", ["speed == 3", "1 <= speed <= 2", "throttle <= v - 3 and x"])
def test_what_has_no_complement_cannot_be_forbidden(forbidden: str) -> None:
    result, diags = check(HEAD + f"forbid f: {forbidden}\nrule a: when true allow *\n" + TAIL)
    assert result is None and diags and diags[0].code in ("SSC003", "SSC001")


def _diags(body: str) -> list[tuple[str, int, str]]:
    _, diags = check(HEAD + body + TAIL)
    return [(d.code, d.line, d.message) for d in diags]


def test_every_otherwise_after_the_first_is_an_ssc005() -> None:
    body = ("rule a: when d > 1 allow *\n"
            "otherwise allow *\n"
            "otherwise allow throttle <= 0\n"
            "otherwise allow throttle <= 0.5\n")
    first = HEAD.count("\n") + 2
    found = [(c, line) for c, line, m in _diags(body) if "otherwise" in m]
    assert found == [("SSC005", first + 1), ("SSC005", first + 2)]


def test_an_otherwise_after_a_late_rule_is_still_an_ssc005() -> None:
    body = ("otherwise allow *\n"
            "rule late: when d > 1 allow *\n"
            "otherwise allow throttle <= 0\n")
    first = HEAD.count("\n") + 1
    diags = _diags(body)
    assert ("SSC001", first + 1, "rule `late` comes after `otherwise`") in diags
    assert ("SSC005", first + 2, "a second `otherwise`") in diags
    # a second late rule is not reported again: the fix (move `otherwise` down) is one edit
    more = _diags(body + "rule later: when d > 2 allow *\n")
    assert [c for c, _, m in more if "comes after `otherwise`" in m] == ["SSC001"]


def test_the_first_otherwise_stays_the_files_otherwise() -> None:
    # with the duplicates removed, the file's `otherwise` is the first one written
    text = HEAD + "rule a: when d > 1 allow *\notherwise allow throttle <= 0\n" + TAIL
    assert [c.op for c in parse_ir(text).otherwise.allow.constraints] == ["<="]


@settings(max_examples=400, deadline=None)
@given(whole=st.text("0123456789", max_size=6), frac=st.none() | st.text("0123456789", max_size=6),
       sign=st.sampled_from(["", "-", "+"]), exp=st.none() | st.integers(-40, 40))
def test_the_fast_decimal_reading_equals_fractions(whole: str, frac: str | None, sign: str, exp: int | None) -> None:
    from numerla_dsl.lower.scope import _NUMBER, _decimal

    text = sign + whole + ("" if frac is None else "." + frac) + ("" if exp is None else f"e{exp}")
    m = _NUMBER.match(text)
    if not (whole + (frac or "")):
        return  # no digits: not a number literal (the lexer gives none)
    assert m is not None
    got = _decimal(text, m.group("mant"), int(m.group("exp") or 0))
    assert type(got) is Fraction and got == Fraction(text)
