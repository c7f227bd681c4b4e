"""`numerla lint --fix`: the safe fixes keep every decision, and only they are applied.

The differential property: for random rule files, the file after `apply_safe_fixes` decides every
mode exactly as before (same allowed masks and intervals), while its SSC101 / SSC103 findings are
gone. A gap's modes got the fallback before (no rule), the added `otherwise` gives them the same.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl.compiled import Ruleset
from numerla_dsl.fixes import apply, fixes_for
from numerla_dsl.frontend import parse
from numerla_dsl.lint import LintOptions, apply_safe_fixes, lint_text_result
from tests.strategies import ruleset_text, text_mode

GAP_AND_VACUOUS = """ruleset g
mode {
  x : real [0, 10]
  y : real [0, 10]
}
action a : {1, 0, -1}

# the low half
rule low:
  when x < 5
  allow a == 1
rule never:  # x cannot exceed 10
  when x > 20
  allow *

fallback a = -1
"""


def _same(a: Ruleset, b: Ruleset, m: dict) -> None:
    da, db = a.decide(m), b.decide(m)
    assert da.masks.keys() == db.masks.keys()
    for k in da.masks:
        assert np.array_equal(da.masks[k], db.masks[k]), (m, k)
    assert da.intervals == db.intervals, m


def test_gap_and_vacuous_rule_are_fixed_and_decisions_kept() -> None:
    before = lint_text_result(GAP_AND_VACUOUS, "g.ssc")
    assert {d.code for d in before.diagnostics} == {"SSC101", "SSC103"}
    fixed, applied = apply_safe_fixes(before, LintOptions())
    assert len(applied) == 2 and fixed.diagnostics == []
    assert "rule never" not in fixed.text and "# x cannot exceed 10" not in fixed.text
    assert "# the low half" in fixed.text  # comments above the kept rule stay
    assert "otherwise allow a == -1" in fixed.text
    old, new = parse(GAP_AND_VACUOUS), parse(fixed.text)
    for x in (0.0, 4.99, 5.0, 7.5, 10.0):
        _same(old, new, {"x": x, "y": 1.0})


def test_a_requirement_the_fallback_breaks_stays_broken_after_the_fix_and_nothing_new() -> None:
    # The requirement is checked where the fallback decides too, so the `otherwise` (the same
    # action) neither hides the violation nor adds one.
    text = GAP_AND_VACUOUS.replace("fallback a = -1", "fallback a = -1\nrequire up: x >= 5 => a >= 0")
    before = lint_text_result(text, "g.ssc")
    assert {d.code for d in before.diagnostics} == {"SSC101", "SSC103", "SSC105"}
    fixed, applied = apply_safe_fixes(before, LintOptions())
    assert len(applied) == 2
    assert [d.code for d in fixed.diagnostics] == ["SSC105"]


def test_did_you_mean_is_a_suggestion_never_applied_by_fix() -> None:
    text = GAP_AND_VACUOUS.replace("when x < 5", "when xx < 5")
    result = lint_text_result(text, "g.ssc")
    [(d, fix)] = fixes_for(text, result.diagnostics)
    assert d.code == "SSC002" and not fix.safe
    assert "when x < 5" in apply(text, [fix])
    assert apply_safe_fixes(result, LintOptions())[1] == []


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(text=ruleset_text(), modes=st.lists(text_mode(), min_size=20, max_size=20))
def test_safe_fixes_never_change_a_decision(text: str, modes: list[dict]) -> None:
    before = lint_text_result(text, "r.ssc")
    fixed, applied = apply_safe_fixes(before, LintOptions())
    if not applied:
        return
    if any(t.startswith("add `otherwise") for t in applied):
        assert "SSC101" not in {d.code for d in fixed.diagnostics}
    old, new = parse(text), parse(fixed.text)
    for m in modes:
        _same(old, new, m)
