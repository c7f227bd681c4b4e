"""The parser: spans, SSC001 messages in human terms, recovery, and limits."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings

from numerla_dsl import cst
from numerla_dsl.frontend import check
from numerla_dsl.parser import MAX_DEPTH, parse_module
from tests.strategies import rulesets

GOOD = """ruleset t
mode { x : real [0, 10]  light : {red, green} }
action a : {1, 0}
fallback a = 0
"""


def test_every_node_has_a_span_matching_its_text() -> None:
    text = GOOD + "rule r:\n  when x + 1 < 3 and light == red\n  allow a == 1\n"
    module = parse_module(text).module
    rule = module.items[-1]
    assert isinstance(rule, cst.RuleDecl)
    assert text[rule.when.span.start : rule.when.span.end] == "x + 1 < 3 and light == red"
    compare = rule.when.args[0]
    assert text[compare.operands[0].span.start : compare.operands[0].span.end] == "x + 1"
    assert (rule.name.span.line, rule.name.span.column) == (5, 6)


def test_syntax_error_names_token_expected_and_position() -> None:
    _, diags = check(GOOD + "rule r: when x < allow *\n")
    (d,) = diags
    assert d.code == "SSC001"
    assert d.message == "unexpected keyword `allow`; expected an expression"
    assert (d.line, d.column, d.end_line, d.end_column) == (5, 18, 5, 23)
    assert "NAME" not in d.message and "__ANON" not in d.message


def test_recovery_reports_every_broken_item() -> None:
    text = GOOD + (
        "rule a: when x < allow *\n"
        "rule b when x > 1 allow *\n"
        "let k = (x + \n"
        "rule c: when x $ 2 allow *\n"
        "rule d: when x > 1 allow *\n"
    )
    _, diags = check(text)
    assert [(d.code, d.line) for d in diags] == [("SSC001", 5), ("SSC001", 6), ("SSC001", 8), ("SSC001", 8)]
    assert "unexpected character `$`" in diags[3].message or "unexpected character `$`" in diags[2].message


def test_keyword_used_as_a_name_is_one_error() -> None:
    _, diags = check(GOOD + "rule mode: when x > 1 allow *\n")
    (d,) = diags
    assert "`mode` is a reserved keyword and cannot be used as a name" in d.notes


def test_missing_header_and_empty_file() -> None:
    _, diags = check("")
    assert [d.code for d in diags] == ["SSC001"] and "empty" in diags[0].message
    _, diags = check("# only a comment\n")
    assert [d.code for d in diags] == ["SSC001"]
    _, diags = check("mode { x : real [0, 1] }\n")
    assert diags[0].code == "SSC001" and "`ruleset`" in diags[0].message


def test_deep_nesting_is_a_diagnostic_not_a_recursion_error() -> None:
    for opener, closer in (("(", ")"), ("not (", ")"), ("-(", ")")):
        n = 5000
        body = opener * n + "x" + (" > 1" if opener == "-(" else " > 1") + closer * n
        if opener == "-(":
            body = "-(" * n + "x" + ")" * n + " > 1"
        _, diags = check(GOOD + f"assume {body}\n")
        assert any(d.code == "SSC001" and "nested too deeply" in d.message for d in diags), diags[:2]
    # just under the limit is fine
    _, diags = check(GOOD + "assume " + "(" * (MAX_DEPTH - 5) + "x > 1" + ")" * (MAX_DEPTH - 5) + "\n")
    assert diags == []


def test_long_flat_chains_do_not_nest() -> None:
    _, diags = check(GOOD + "assume " + " and ".join(["x > 1"] * 3000) + "\n" + "let s = " + " + ".join(["x"] * 3000) + "\n")
    assert diags == []


def test_unknown_characters_are_skipped_once_per_run() -> None:
    _, diags = check(GOOD + "rule r: when x > 1 && x < 2 allow *\n")
    (d,) = diags
    assert d.message == "unexpected character `&&`" and d.notes == ["use `and` for conjunction"]


def test_unterminated_string() -> None:
    _, diags = check('ruleset t "oops\n' + GOOD.split("\n", 1)[1])
    assert diags[0].code == "SSC001" and "unterminated string" in diags[0].message


# -- grammar version 2 -----------------------------------------------------------------------


def test_v2_powers_calls_and_bare_names_parse_with_spans() -> None:
    text = GOOD + "let p = x^2 > 3\nrule r:\n  when p and -x^2 + min(x, 2) * abs(x - 1) < 4\n  allow a == 1\n"
    module = parse_module(text).module
    let, rule = module.items[-2], module.items[-1]
    assert isinstance(let, cst.LetDecl) and isinstance(let.expr, cst.Compare)
    assert isinstance(let.expr.operands[0], cst.Power) and let.expr.operands[0].exponent.text == "2"
    bare, cmp_ = rule.when.args
    assert isinstance(bare, cst.Ref) and bare.name == "p"
    signed = cmp_.operands[0].first
    assert isinstance(signed, cst.Signed) and isinstance(signed.arg, cst.Power)  # -x^2 is -(x^2)
    call = cmp_.operands[0].rest[0][1].first
    assert isinstance(call, cst.Call) and call.name.text == "min" and len(call.args) == 2
    assert text[call.span.start : call.span.end] == "min(x, 2)"


def test_double_slash_is_one_diagnostic_and_the_rest_of_the_line_is_skipped() -> None:
    _, diags = check(GOOD + "rule r: when x > 1 allow *  // stop here (a comment in C)\n")
    assert [(d.code, d.message) for d in diags] == [("SSC001", "`//` does not start a comment")]
    assert "`#`" in diags[0].notes[0]


# -- recovery: one diagnostic per real error (no cascades) -------------------------------------

CASCADE = """ruleset t
mode {
  x : real [0, 10]
  light : {red, green}
}
action a : real [-1, 1]
%s
rule r: when x > 1 and light == red allow -1 <= a <= 0
rule s: when light != green allow -0.5 <= a
fallback a = 0
"""


@pytest.mark.parametrize(
    "stray, note",
    [("bogus", None), ("const X = 1", "let NAME"), ("elif x > 3 allow *", "no `elif`"), ("else allow *", "otherwise")],
)
def test_a_stray_top_level_token_is_one_diagnostic(stray: str, note: str | None) -> None:
    _, diags = check(CASCADE % stray)
    assert [d.code for d in diags] == ["SSC001"], [d.message for d in diags]
    assert diags[0].line == 7 and (note is None or note in " ".join(diags[0].notes))


def test_a_syntax_error_inside_mode_is_one_diagnostic() -> None:
    text = (CASCADE % "").replace("  x : real [0, 10]\n", "  x : real [0, 10]\n  y : real [0, ]\n")
    _, diags = check(text)
    assert [(d.code, d.line) for d in diags] == [("SSC001", 4)], [d.message for d in diags]
    # a broken enumeration: its members are not reported as undefined either
    _, diags = check((CASCADE % "").replace("{red, green}", "{red, green,}"))
    assert [d.code for d in diags] == ["SSC001"], [d.message for d in diags]


def test_a_broken_control_declaration_is_one_diagnostic() -> None:
    _, diags = check((CASCADE % "").replace("real [-1, 1]", "real [-1, ]"))
    assert [d.code for d in diags] == ["SSC001"], [d.message for d in diags]


# --- the fast path (issue 20): `descent` builds the CST Lark's path builds, and rejects what it rejects ---


def _both(text: str):
    from numerla_dsl.descent import parse_clean
    from numerla_dsl.parser import parse_with_lark

    return parse_clean(text), parse_with_lark(text, "t.ssc")


def _same(text: str) -> bool:
    """The fast path's module equals Lark's when Lark finds no syntax error, and is None otherwise.
    Returns whether the fast path took the text."""
    fast, lark = _both(text)
    if lark.diagnostics:
        assert fast is None, lark.diagnostics[0].message
        return False
    if fast is not None:
        assert fast == lark.module
    return fast is not None


def test_the_fast_path_equals_lark_on_every_shipped_file() -> None:
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    files = [p for p in root.rglob("*.ssc") if ".git" not in p.parts]
    assert len(files) > 20
    taken = sum(_same(p.read_text(encoding="utf-8", errors="replace")) for p in files)
    assert taken > 20  # the clean files take it (a broken one, or one nested too deeply, does not)


def test_the_fast_path_tokens_equal_larks() -> None:
    from pathlib import Path

    from numerla_dsl.descent import tokens
    from numerla_dsl.lexer import _lex, _Lines

    root = Path(__file__).resolve().parents[2]
    for path in root.rglob("*.ssc"):
        text = path.read_text(encoding="utf-8", errors="replace")
        fast = tokens(text)
        lark, comments, diags = _lex(text, _Lines(text), None)
        if diags:
            continue
        assert fast is not None, path
        assert fast[0] == [(t.type, t.value, t.start_pos, t.end_pos, t.line, t.column) for t in lark], path
        assert all(t.end_line == t.line and t.end_column == t.column + len(t.value) for t in lark)
        assert fast[1] == comments


_ODD = [
    "allow (a < 1)", "allow a", "allow *, a < 1", "when (x < 1) < 2", "when x ^ 2 ^ 3 > 1", "when f(x)(y) > 1",
    "when x in {a} in {b}", "when x < y in {a}", "when not x in {a}", "when x not in {a}", "when a not b",
    "when (a or b) or c", "when a or (b or c)", "when (a and b) and (c and d)", "when (x + 1) + 2 > 0",
    "when x + (1 + 2) > 0", "when (x * 2) * 3 > 0", "when - - x > 1", "when -x^2 > 1", "when 2 * -x > 1",
    "when a => b => c", "when (a => b) => c", "when min() > 1", "when min(x, y < 2) > 1", "when true < 1",
    "when ((x)) > 1", "when x > .5e3", "when x > 1..2", "when x > 1.e5", "when x == 1.", "when x = 1",
    "when x <= y < z >= w", "when x > 1 allow a in {}", "when x > 1 allow a in {-1, +2, b}",
]


@pytest.mark.parametrize("piece", _ODD)
def test_the_fast_path_on_odd_rules(piece: str) -> None:
    rule = f"rule r: {piece}" if piece.startswith("when") else f"rule r: when x > 1 {piece}"
    if " allow " not in rule:
        rule += " allow *"
    _same(GOOD + rule + "\n")


@pytest.mark.parametrize("text", [
    GOOD + "rule band[k in 0..3, j in -1..+1] \"d\\n\\\"q\\\"\": when k <= x allow a == 1\n",
    GOOD + 'forbid f "why": a == 1, a in {0} when x > 1\nforbid g: a == 0\nrequire q: x > 1 => a == 0\n',
    GOOD + "dynamics {\n  dt = 0.1\n  w : real [-1, 1]\n  x' = if x > 1 then x - dt else x + w * dt\n"
    "  light' in {red, green}\n}\ninit x == 0\nhazard x > 9\nsafe x < 9\ninvariant inv: x <= 10\n",
    GOOD + "let k = (x + \n", GOOD + "rule r: when x // 2 > 1 allow *\n", GOOD + 'ruleset q "open\n',
    "# c\n" + GOOD + "  # own line\nlet k = x # trailing\n", GOOD.replace("ruleset t", "ruleset"),
    GOOD + "assume " + "(" * 40 + "x > 1" + ")" * 40 + "\n", GOOD + "assume " + "not " * 30 + "x > 1\n",
    "mode { x : real [0, 1] }\n" + GOOD, "",
])
def test_the_fast_path_on_odd_files(text: str) -> None:
    _same(text)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(gen=rulesets(max_rules=8, v2=True))
def test_the_fast_path_equals_lark_on_random_files(gen) -> None:
    assert _same(gen.text)


def test_the_fast_path_on_the_bench_shapes() -> None:
    from runtime.applications.bench.lint_shapes import SHAPES

    for make in SHAPES.values():
        assert _same(make(40))


def test_an_item_cut_short_leaves_the_fast_path_and_is_a_syntax_error() -> None:
    # the fmt fuzzer's finding (fuzz/corpus/fmt/descent_item_cut_short.ssc): `fallback` with
    # nothing after it (or `fallback a = 1,`, `rule r[`) made the fast path index past its tokens,
    # an internal error; it now hands the text to Lark's path, which reports SSC001
    from pathlib import Path

    from numerla_dsl.descent import parse_clean, tokens

    for cut in ("fallback", "fallback a = 1,", "rule r[", "fallback # c\nruleset y"):
        text = f"ruleset x\n{cut}\n"
        assert parse_clean(text) is None
        _, diags = check(text, "t.ssc")
        assert diags and all(d.code in ("SSC001", "SSC005", "SSC007") for d in diags), [d.message for d in diags]
    # every cut of a shipped file at a token boundary: the fast path parses it or declines, and
    # the front end never reports an internal error
    text = (Path(__file__).resolve().parents[2] / "rules" / "example.ssc").read_text()
    for tok in tokens(text)[0]:
        cut = text[: tok[3]]
        parse_clean(cut)
        _, diags = check(cut, "cut.ssc")
        assert not any("internal" in d.message for d in diags), (cut[-40:], [d.message for d in diags])
