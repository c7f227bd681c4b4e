"""Verify-then-adopt: the candidate file, its placement, its verification, and the swap."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import numerla_dsl
from numerla_dsl import frontend
from numerla_dsl.lint import LintOptions, lint_text
from runtime.embedding.monitor import Monitor
from runtime.synthesis.ssca.adopt import (
    NewRule,
    adopt,
    control_allow_source,
    place,
    plan_widening,
    render_candidate,
    verify,
    widened_ir,
)
from runtime.synthesis.ssca.guard import synthesize_guard

BASE = """\
# a crosswalk in miniature
ruleset mini "a car and a pedestrian"

mode {
  d_car : real [0, 100]   # m to the destination
  v_car : real [0, 20]
  v_ped : real [0, 1.4]   # m/s; runners are not expected
  light : {red, green}
}

action throttle : {0.0, 1.0, 0.5, -0.5, -1.0}

let to_crossing = d_car - 20

rule far "far from the crossing":
  when to_crossing > 30
  allow *

rule walk:
  when v_ped > 0 and to_crossing <= 30
  allow throttle <= 0

otherwise allow throttle <= 0.5

fallback throttle = -1.0

require stop_for_walkers: v_ped > 0 and to_crossing <= 30 => throttle <= 0
"""

NOVEL = [{"d_car": 20.0 + i, "v_car": 5.0 + i / 10, "v_ped": 4.5, "light": "red"} for i in range(30)]
KNOWN = [{"d_car": float(i), "v_car": float(i % 20), "v_ped": (i % 3) * 0.7, "light": "green"} for i in range(100)]


def _candidate(allow: str):
    ir, _ = frontend.check(BASE, "mini.ssc")
    widenings = plan_widening(ir, NOVEL)
    guard = synthesize_guard(ir, NOVEL, KNOWN)
    wide = widened_ir(ir, widenings)
    index, _why = place(wide, guard.to_pred())
    rule = NewRule("ssca_1", "runners", guard.to_source(), allow, ("SSCA: test provenance",))
    return ir, widenings, guard, render_candidate(BASE, ir, widenings, [rule], index)


def test_candidate_widens_the_range_visibly_and_passes_the_full_lint():
    base_ir = frontend.check(BASE)[0]
    ir, widenings, guard, text = _candidate(control_allow_source(base_ir, "throttle", [Fraction(-1), Fraction(-1, 2)]))
    assert [w.var for w in widenings] == ["v_ped"] and widenings[0].new == (0, 5)
    assert "v_ped : real [0, 5]" in text
    assert "# SSCA widened v_ped from [0, 1.4] to [0, 5]" in text
    assert "# SSCA: test provenance" in text
    assert text.index("rule ssca_1") < text.index("rule far")  # `far` meets the guard: before it
    v = verify(text, "mini_runner.ssc", ["ssca_1"])
    assert v.ok, v.reasons
    assert not [d for d in lint_text(text, "mini_runner.ssc", LintOptions()) if d.severity == "error"]
    rs = v.ruleset
    d = rs.decide({"d_car": 25.0, "v_car": 6.0, "v_ped": 4.5, "light": "red"})
    assert d.rule == "ssca_1" and not d.out_of_space
    assert "# a crosswalk in miniature" in text  # the user's comments survive


def test_a_planted_unsafe_candidate_is_rejected_and_the_old_ruleset_stays():
    _, _, _, text = _candidate("*")  # breaks `stop_for_walkers` for runners near the crossing
    v = verify(text, "mini_runner.ssc", ["ssca_1"])
    assert not v.ok
    assert any(r.startswith("SSC105") for r in v.reasons), v.reasons
    assert any(d.code == "SSC105" and d.counterexample is not None for d in v.diagnostics)
    old = numerla_dsl.parse(BASE, "mini.ssc")
    monitor = Monitor(old)
    assert adopt(monitor, v) is False
    assert monitor.ruleset is old
    assert monitor.decide({"d_car": 25.0, "v_car": 6.0, "v_ped": 4.5, "light": "red"}).out_of_space


def test_a_candidate_with_a_syntax_error_is_rejected_with_positions():
    _, _, _, text = _candidate("throttle <=")  # a broken allowed set
    v = verify(text, "mini_runner.ssc", ["ssca_1"])
    assert not v.ok and v.ruleset is None
    assert any(d.code == "SSC001" and d.line > 1 for d in v.diagnostics)


@settings(max_examples=60, deadline=None)
@given(
    d_car=st.floats(0, 100), v_car=st.floats(0, 20), v_ped=st.floats(0, 1.4),
    light=st.sampled_from(["red", "green"]),
)  # fmt: skip
def test_adoption_never_changes_a_decision_on_the_old_mode_space(d_car, v_car, v_ped, light):
    """The guard lies beyond the old ranges, so the old function is kept on its old domain."""
    new = _adopted(_safe_text())
    old = _old()
    mode = {"d_car": d_car, "v_car": v_car, "v_ped": v_ped, "light": light}
    a, b = old.decide(mode), new.decide(mode)
    assert (a.rule, a.source) == (b.rule, b.source)
    assert np.array_equal(a.masks["throttle"], b.masks["throttle"])


_CACHE: dict[str, object] = {}


def _safe_text() -> str:
    if "safe" not in _CACHE:
        _CACHE["safe"] = _candidate("throttle <= -0.5")[3]
    return _CACHE["safe"]  # type: ignore[return-value]


def _adopted(text: str):
    if text not in _CACHE:
        _CACHE[text] = numerla_dsl.parse(text, "mini_runner.ssc")
    return _CACHE[text]


def _old():
    return _adopted(BASE)


def test_tightening_an_old_rule_edits_only_its_allowed_set():
    ir = frontend.check(BASE, "mini.ssc")[0]
    far = [r.name for r in ir.rules].index("far")
    text = render_candidate(BASE, ir, [], [], len(ir.rules), [(far, "throttle <= 0.5", ["SSCA tightened: test"])])
    v = verify(text, "mini_tight.ssc", [])
    assert v.ok, v.reasons
    new = v.ruleset
    mode = {"d_car": 80.0, "v_car": 5.0, "v_ped": 0.0, "light": "red"}
    assert new.decide(mode).rule == "far"
    assert list(new.decide(mode).masks["throttle"]) == [True, False, True, True, True]
    assert "# SSCA tightened: test\nrule far" in text
    old = _old()
    other = {"d_car": 30.0, "v_car": 5.0, "v_ped": 1.0, "light": "red"}
    assert np.array_equal(old.decide(other).masks["throttle"], new.decide(other).masks["throttle"])
