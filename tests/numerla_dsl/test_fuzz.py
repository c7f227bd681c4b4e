"""Fuzzing: mutated rule files never raise out of `numerla lint`, its renderers or `fmt`."""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl.formatter import FormatError, format_text
from numerla_dsl.lint import LintOptions, lint_text_result
from numerla_dsl.render import render_github, render_json, render_sarif, render_text
from tests.strategies import ruleset_text

EXAMPLE = (Path(__file__).resolve().parents[2] / "rules" / "example.ssc").read_text()
FRAGMENTS = [
    "rule", "when", "allow", "mode", "let", "=>", "==", "!=", "<=", "(", ")", "{", "}", "[", "]", ",", ":",
    "*", "/", "-", "not in", "in", "and", "or", "not", "1e999", "0.1", "-", "\"", "#", "\n", " ", "\x00",
    "é", "\t", "otherwise", "fallback x = 1", "require r:", "real", "d_car * v_car", "light", "throttle",
    "target_speed", "(((((", "}}}}", "ruleset", "1/0",
]


@st.composite
def mutated(draw) -> str:
    text = draw(st.one_of(st.just(EXAMPLE), ruleset_text()))
    for _ in range(draw(st.integers(1, 6))):
        n = len(text)
        i = draw(st.integers(0, n))
        j = draw(st.integers(i, min(n, i + 40)))
        op = draw(st.sampled_from(["delete", "insert", "replace", "duplicate_line", "swap_lines"]))
        if op == "delete":
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + draw(st.one_of(st.sampled_from(FRAGMENTS), st.text(max_size=5))) + text[i:]
        elif op == "replace":
            text = text[:i] + draw(st.sampled_from(FRAGMENTS)) + text[j:]
        else:
            lines = text.split("\n")
            a = draw(st.integers(0, len(lines) - 1))
            b = draw(st.integers(0, len(lines) - 1))
            if op == "duplicate_line":
                lines.insert(b, lines[a])
            else:
                lines[a], lines[b] = lines[b], lines[a]
            text = "\n".join(lines)
    return text


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated())
def test_mutated_files_never_raise(text: str) -> None:
    result = lint_text_result(text, "fuzz.ssc", LintOptions(timeout=2.0))
    assert all(d.code != "SSC000" or "internal" not in d.message for d in result.diagnostics), result.diagnostics
    for d in result.diagnostics:
        assert d.line >= 1 and d.column >= 1 and (d.end_line, d.end_column) > (d.line, d.column)
        assert "\n" not in d.message  # `file:line:col: CODE message` stays one line
    render_text([result])
    json.loads(render_json([result]))
    json.loads(render_sarif([result]))
    render_github([result])
    try:
        out = format_text(text)
    except FormatError as e:
        assert "internal" not in str(e), str(e)
    else:
        assert format_text(out) == out
