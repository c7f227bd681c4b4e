"""Rule files that show each analysis code: the exact diagnostics (code, line, rule) are asserted."""

from __future__ import annotations

from pathlib import Path

import pytest

from numerla_dsl.frontend import check
from numerla_dsl.lint import SKIPPED_NOTE, LintOptions, lint_text_result, standard_analyses

CASES = Path(__file__).parent / "cases"

EXPECTED = {
    "ssc101_gap.ssc": [("SSC101", 19, None)],
    "ssc102_shadowed.ssc": [("SSC102", 23, "middle")],
    "ssc103_vacuous.ssc": [("SSC103", 14, "never"), ("SSC103", 18, "unseen_moving")],
    "ssc104_empty.ssc": [("SSC104", 13, "creep"), ("SSC104", 17, "stop")],
    "ssc105_violated.ssc": [("SSC105", 21, "go")],
    "ssc106_unreachable.ssc": [("SSC106", 18, None)],
    "ssc107_timeout.ssc": [("SSC107", 1, None)],
    "ssc108_no_mode.ssc": [("SSC108", 11, None)],
    "ssc110_first_match_trap.ssc": [("SSC110", 20, "emergency")],
    "ssc140_float_range.ssc": [("SSC140", 4, None), ("SSC140", 5, None)],
    "ssc141_float_free_range.ssc": [("SSC141", 8, None), ("SSC104", 11, "go"), ("SSC104", 13, None)],
    "clean.ssc": [],
}
TIMEOUTS = {"ssc107_timeout.ssc": 1e-9}


def lint_case(name: str) -> list:
    text = (CASES / name).read_text()
    result = lint_text_result(text, str(CASES / name), LintOptions(timeout=TIMEOUTS.get(name, 10.0)))
    return result.diagnostics


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_case_gives_exactly_its_diagnostics(name: str) -> None:
    found = [(d.code, d.line, d.rule) for d in lint_case(name)]
    assert found == EXPECTED[name]


def test_every_case_file_is_listed() -> None:
    assert sorted(p.name for p in CASES.glob("*.ssc")) == sorted(EXPECTED)


def test_every_analysis_code_has_a_case() -> None:
    # the rule analyses of the registry (not the safety proof's SSC1xx codes, which
    # tests/numerla_dsl/verify covers): a new analysis code without a case here fails
    from numerla_dsl.codes import ANALYSES, CODES, SAFETY_PROOF

    analyses = {c.code for c in ANALYSES}
    assert analyses == {c for c in CODES if c.startswith("SSC1")} - {c.code for c in SAFETY_PROOF}
    assert {c for exp in EXPECTED.values() for c, _, _ in exp} == analyses


def test_messages_name_the_culprits() -> None:
    (shadow,) = lint_case("ssc102_shadowed.ssc")
    assert "`left`" in shadow.message and "`right`" in shadow.message
    assert "unrelated" not in shadow.message  # a minimal set: `unrelated` is not needed
    (no_mode,) = lint_case("ssc108_no_mode.ssc")
    # both assumptions are needed for the contradiction, and each note names one by line and text
    assert no_mode.notes == ["assume at line 11: y < 5", "assume at line 12: y < 5 => x > 20"]
    (gap,) = lint_case("ssc101_gap.ssc")
    x = gap.counterexample.mode["x"]
    assert 5 < x <= 7 and gap.counterexample.mode["light"] == "green"
    (violated,) = lint_case("ssc105_violated.ssc")
    cex = violated.counterexample
    assert cex.mode["light"] == "green" and cex.mode["d"] < 10 and cex.action == {"throttle": 1.0}


def test_empty_set_with_a_moving_bound_is_only_where_it_is_empty() -> None:
    creep = next(d for d in lint_case("ssc104_empty.ssc") if d.rule == "creep")
    assert creep.counterexample.mode["x"] < 4  # speed <= x - 4 is empty only below 4


def test_front_end_errors_skip_the_analyses_and_say_so() -> None:
    text = (CASES / "ssc101_gap.ssc").read_text().replace("when x <= 5", "when x <= ")
    result = lint_text_result(text, "broken.ssc", LintOptions())
    assert any(d.code == "SSC001" for d in result.diagnostics)
    assert not any(d.code.startswith("SSC1") for d in result.diagnostics)
    assert SKIPPED_NOTE in result.notes


def test_lint_runs_the_analyses_it_is_given() -> None:
    from numerla_dsl.analysis import run_all

    assert standard_analyses() == (run_all,)
    text = (CASES / "ssc101_gap.ssc").read_text()
    standard = {d.code for d in lint_text_result(text, "g.ssc").diagnostics}
    assert "SSC101" in standard
    # no analyses: the front end only (the file is clean there)
    assert lint_text_result(text, "g.ssc", LintOptions(analyses=())).diagnostics == []
    # an analysis of one's own runs in their place, and its findings get the path
    seen: list[str] = []

    def mine(ir, options):  # noqa: ANN001, ANN202
        seen.append(ir.name)
        return [d for d in run_all(ir, options) if d.code == "SSC101"]

    result = lint_text_result(text, "g.ssc", LintOptions(analyses=(mine,)))
    assert seen and {d.code for d in result.diagnostics} == {"SSC101"}
    assert all(d.path == "g.ssc" for d in result.diagnostics)


def test_cases_parse_without_front_end_diagnostics() -> None:
    for name in EXPECTED:
        ir, diags = check((CASES / name).read_text(), name)
        assert ir is not None and not diags, (name, diags)


def test_ssc140_names_the_float_and_the_fix() -> None:
    first, second = lint_case("ssc140_float_range.ssc")
    assert "upper end 0.1 of `x`" in first.message and "x=0.1 falls back" in first.message
    assert "0.1000000000000000055511151231257827021181583404541015625" in first.notes[0]
    assert "write the upper end as 0.10000000000000001 " in first.notes[0]
    assert "lower end 0.3 of `y`" in second.message and "below" in second.message
    from numerla_dsl import parse

    rs = parse((CASES / "ssc140_float_range.ssc").read_text())
    assert rs.decide({"x": 0.1, "y": 0.5, "z": 1.0}).reason_code == "out_of_range"  # what it warns of
    fixed = (CASES / "ssc140_float_range.ssc").read_text().replace("[0, 0.1]", "[0, 0.10000000000000001]")
    assert parse(fixed).decide({"x": 0.1, "y": 0.5, "z": 1.0}).reason_code is None
