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
