"""`numerla fmt`: idempotent, keeps comments, never changes meaning (property tests)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl.compiled import Ruleset
from numerla_dsl.formatter import FormatError, format_text
from numerla_dsl.frontend import parse_ir
from tests.strategies import ruleset_text, text_mode

ROOT = Path(__file__).resolve().parents[2]
RULE_FILES = sorted((ROOT / "rules").rglob("*.ssc"))
CASE_FILES = [p for p in sorted((Path(__file__).parent / "cases").rglob("*.ssc")) if "SSC001" not in p.parts]


@pytest.mark.parametrize("path", RULE_FILES + CASE_FILES, ids=lambda p: p.name)
def test_idempotent_and_keeps_comments(path: Path) -> None:
    text = path.read_text()
    once = format_text(text)
    assert format_text(once) == once
    comments = sorted(line[line.index("#"):].rstrip() for line in text.splitlines() if "#" in line)
    assert sorted(line[line.index("#"):] for line in once.splitlines() if "#" in line) == comments


def test_canonical_layout() -> None:
    text = 'ruleset   x  # hi\nmode{a:real[0,1]b:{p,q}}action t:{1,2} param s:real[0,5]\n' \
           'rule r "why": when not(a>0.5 and b==p)or a<0.1 allow t in{1},s<=a*2\nfallback t=1,s=0'
    assert format_text(text) == (
        "ruleset x  # hi\n"
        "\n"
        "mode {\n"
        "  a : real [0, 1]\n"
        "  b : {p, q}\n"
        "}\n"
        "\n"
        "action t : {1, 2}\n"
        "param s : real [0, 5]\n"
        "\n"
        'rule r "why":\n'
        "  when not (a > 0.5 and b == p) or a < 0.1\n"
        "  allow t in {1}, s <= a * 2\n"
        "\n"
        "fallback t = 1, s = 0\n"
    )


def test_minimal_parentheses_keep_meaning() -> None:
    text = "ruleset x\nmode { a : real [0, 9] }\nlet k = a - (a - (1 + a)) * 2 / (4 * 2)\n" \
           "assume (a > 1 => a > 2) => (a > 3 or (a > 4 and a > 5))\n"
    out = format_text(text)
    assert "let k = a - (a - (1 + a)) * 2 / (4 * 2)" in out
    assert "assume (a > 1 => a > 2) => a > 3 or a > 4 and a > 5" in out


def test_syntax_errors_are_not_formatted() -> None:
    with pytest.raises(FormatError) as info:
        format_text("ruleset x\nrule r: when allow *\n")
    assert info.value.diagnostics[0].code == "SSC001"


def _same_decision(a, b) -> bool:
    if (a.rule, a.source, a.reason_code, a.out_of_space) != (b.rule, b.source, b.reason_code, b.out_of_space):
        return False
    if set(a.masks) != set(b.masks) or any((a.masks[k] != b.masks[k]).any() for k in a.masks):
        return False
    return all(
        all((x == y) or (math.isnan(x) and math.isnan(y)) for x, y in zip(a.intervals[k], b.intervals[k]))
        for k in a.intervals
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=ruleset_text(), modes=st.lists(text_mode(), min_size=5, max_size=5))
def test_fmt_preserves_meaning_and_is_idempotent(text: str, modes: list[dict]) -> None:
    formatted = format_text(text)
    assert format_text(formatted) == formatted
    before = Ruleset.from_ir(parse_ir(text))
    after = Ruleset.from_ir(parse_ir(formatted))
    for m in modes:
        assert _same_decision(before.decide(m), after.decide(m)), (m, formatted)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.data())
def test_v2_syntax_is_printed_back_with_the_same_meaning(data: st.DataObject) -> None:
    from tests.strategies import rulesets

    gen = data.draw(rulesets(v2=True))
    once = format_text(gen.text)  # raises if the meaning changed
    assert format_text(once) == once


def test_v2_canonical_spelling() -> None:
    text = ("ruleset t\nmode { x : real [0, 10] }\naction a : {1, 0}\nlet p = (x>1 and x^2<(9))\n"
            "rule r: when p and -x^2+min(x,2)*abs(x-1)<4 allow a <= max(0,x*x/16)\nfallback a = 0\n")
    out = format_text(text)
    assert "let p = x > 1 and x^2 < 9\n" in out
    assert "  when p and -x^2 + min(x, 2) * abs(x - 1) < 4\n  allow a <= max(0, x * x / 16)\n" in out
