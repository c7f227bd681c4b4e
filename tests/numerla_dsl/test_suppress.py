"""`# noqa`, `--select` / `--ignore`, SSC030 and SSC107 failing the lint."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from numerla_dsl.lint import LintOptions, exit_code, lint_text_result
from numerla_dsl.suppress import comment_start, selected

BASE = """ruleset s
mode {
  x : real [0, 10]
}
action a : {1, 0}

rule wide:
  when x >= 0
  allow *
rule late:LATE
  when x > 5WHEN
  allow a == 1

fallback a = 0
"""


def variant(late: str = "", when: str = "") -> str:
    return BASE.replace("LATE", late).replace("WHEN", when)


def codes(text: str, **options) -> list[str]:
    return [d.code for d in lint_text_result(text, "s.ssc", LintOptions(**options)).diagnostics]


def test_shadowed_rule_is_reported_then_dropped_by_a_line_or_rule_noqa() -> None:
    assert "SSC102" in codes(variant())
    on_rule = variant("  # noqa: SSC102", "")
    assert "SSC102" not in codes(on_rule)
    # on the `when` line: the diagnostic starts on the rule's header, so a line noqa there does not apply
    on_when = variant("", "  # noqa: SSC102")
    assert "SSC102" in codes(on_when) and "SSC030" in codes(on_when)


def test_noqa_for_another_code_is_unused_and_bare_noqa_drops_all() -> None:
    assert "SSC102" in codes(variant("  # noqa: SSC103", ""))
    assert "SSC030" in codes(variant("  # noqa: SSC103", ""))
    assert "SSC102" not in codes(variant("  # noqa", ""))


def test_front_end_errors_are_never_dropped() -> None:
    text = variant("", "").replace("when x > 5", "when xx > 5  # noqa: SSC002")
    assert codes(text, ignore=("SSC002",)) == ["SSC002"]


def test_select_and_ignore_are_prefixes() -> None:
    text = variant("", "")
    assert all(c.startswith("SSC10") for c in codes(text, select=("SSC10",)))
    assert "SSC102" not in codes(text, ignore=("SSC102",))
    assert selected("SSC103", ("SSC1",), ("SSC103",)) is False
    assert selected("SSC103", (), ()) is True


def test_inconclusive_fails_by_default_and_allow_unknown_restores_a_warning() -> None:
    big = "ruleset t\nmode {\n  x : real [0, 100]\n  y : real [0, 100]\n}\naction a : {1, 0}\n" + "".join(
        f"rule r{i}:\n  when x + {i} * y < {i + 3} and y - x > {i}\n  allow a == {i % 2}\n" for i in range(60)
    ) + "fallback a = 0\n"
    strict_result = lint_text_result(big, "t.ssc", LintOptions(timeout=1e-9))
    inconclusive = [d for d in strict_result.diagnostics if d.code == "SSC107"]
    assert inconclusive and all(d.severity == "error" for d in inconclusive)
    assert exit_code([strict_result]) == 1
    lenient = lint_text_result(big, "t.ssc", LintOptions(timeout=1e-9, allow_unknown=True))
    assert all(d.severity == "warning" for d in lenient.diagnostics if d.code == "SSC107")
    assert exit_code([lenient]) == (1 if lenient.errors else 0)


@given(st.text(alphabet='ab "\\#', max_size=30))
def test_comment_start_skips_hashes_inside_strings(line: str) -> None:
    i = comment_start(line)
    # before the comment's `#`, the quotes (not escaped) are balanced: it is outside any string
    prefix = line[: i if i is not None else len(line)]
    unescaped = 0
    k = 0
    while k < len(prefix):
        if prefix[k] == "\\" and unescaped % 2 == 1:
            k += 2
            continue
        if prefix[k] == '"':
            unescaped += 1
        k += 1
    if i is not None:
        assert line[i] == "#" and unescaped % 2 == 0


def _reference_filter(diagnostics, text, ir):
    """The first, brute-force reading of `noqa` (every rule header per diagnostic), to compare
    the linear one with."""
    from numerla_dsl.suppress import _matching, _rule_lines, noqa_directives

    directives = noqa_directives(text)
    by_line = {d.line: d for d in directives}
    rule_at_header = {start: (name, start, end) for name, (start, end) in _rule_lines(ir).items()}
    kept = []
    for d in diagnostics:
        directive = _matching(by_line.get(d.line), d.code)
        if directive is None:
            for line, (name, start, end) in rule_at_header.items():
                if d.rule == name or start <= d.line <= end:
                    directive = _matching(by_line.get(line), d.code)
                    if directive is not None:
                        break
        if directive is None:
            kept.append(d)
    return kept


_COPY = """rule r{i}:{h}
  when x >= {lo}{w}
  allow a == {v}
"""
_DIRECTIVES = ["", "  # noqa", "  # noqa: SSC102", "  # noqa: SSC103, SSC110"]


@given(st.lists(st.tuples(st.integers(0, 3), st.sampled_from(_DIRECTIVES), st.sampled_from(_DIRECTIVES),
                          st.integers(0, 1)), min_size=1, max_size=10),
       st.lists(st.tuples(st.integers(1, 60), st.sampled_from(["SSC102", "SSC103", "SSC104", "SSC110"]),
                          st.integers(-1, 9)), max_size=30))
def test_noqa_drops_what_the_brute_force_reading_drops(rules, placed):
    """Directives on rule headers and guard lines, diagnostics anywhere (on a line, about a rule):
    the linear filter keeps exactly what looking at every rule for every diagnostic keeps."""
    from numerla_dsl.diagnostics import Diagnostic
    from numerla_dsl.frontend import check
    from numerla_dsl.suppress import filter_diagnostics

    body = "".join(_COPY.format(i=i, lo=lo, h=h, w=w, v=v) for i, (lo, h, w, v) in enumerate(rules))
    text = "ruleset m\nmode {\n  x : real [0, 10]\n}\naction a : {1, 0}\n\n" + body + "\nfallback a = 0\n"
    ir, _ = check(text, "m.ssc")
    assert ir is not None
    found = [Diagnostic(code=code, severity="warning", message="m", path="m.ssc", line=line, column=1,
                        rule=f"r{k}" if 0 <= k < len(rules) else None) for line, code, k in placed]
    kept = [d for d in filter_diagnostics(found, text, ir, "m.ssc") if d.code != "SSC030"]
    key = lambda d: (d.code, d.line, d.rule or "")  # noqa: E731
    assert sorted(map(key, kept)) == sorted(map(key, _reference_filter(found, text, ir)))
