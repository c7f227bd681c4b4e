"""Exact arithmetic (huge coefficients, tiny fractions), the time-out (SSC107, never a hang, never a
pass), and the diagnostics' positions."""

from __future__ import annotations

import time
from fractions import Fraction

from numerla_dsl.analysis import run_all
from numerla_dsl.frontend import check
from numerla_dsl.lint import LintOptions
from numerla_dsl.random_rules import generate

HEADER = """ruleset exact

mode {
  x : real [0, 10]
  y : real [0, 10]
}

action throttle : {1.0, 0.0, -1.0}

"""


def analyse(body: str, timeout: float = 20.0):
    ir, diags = check(HEADER + body, "exact.ssc")
    assert ir is not None, diags
    return run_all(ir, LintOptions(timeout=timeout))


def test_a_gap_narrower_than_any_float_is_found_exactly() -> None:
    found = analyse("""rule low:
  when x <= 0.1
  allow *

rule high:
  when x > 0.1000000000000000001
  allow *

fallback throttle = -1.0
""")
    (gap,) = [d for d in found if d.code == "SSC101"]
    q = Fraction(gap.counterexample.exact["x"])
    assert Fraction(1, 10) < q <= Fraction(1, 10) + Fraction(1, 10**19)
    assert gap.notes and "exact" in gap.notes[0]  # no float lies in the gap: said so, not hidden


def test_huge_coefficients_decide_shadowing_exactly() -> None:
    found = analyse("""rule big:
  when 1e40 * x > 5e40
  allow *

rule same:
  when x > 5 and y < 3
  allow *

rule barely_more:
  when 1e40 * y > 5e40 + 1
  allow *

rule later:
  when y > 5
  allow throttle == 0.0

otherwise allow *

fallback throttle = -1.0
""")
    assert [(d.code, d.rule) for d in found if d.code == "SSC102"] == [("SSC102", "same")]
    # `later` decides on 5 < y <= 5 + 1e-40 (and x <= 5): not shadowed, though no float shows it


def test_tiny_coefficients_keep_empty_sets_exact() -> None:
    found = analyse("""param speed : real [0, 1]

rule tiny:
  when x >= 0
  allow speed <= 1e-30 * x - 1e-30

fallback throttle = -1.0, speed = 0
""".replace("action throttle : {1.0, 0.0, -1.0}\n", ""))
    (empty,) = [d for d in found if d.code == "SSC104"]
    assert Fraction(empty.counterexample.exact["x"]) < 1  # empty exactly where x < 1


def test_time_out_gives_ssc107_stops_the_work_and_claims_nothing() -> None:
    # 1000 rules take about 0.7 s here: a 0.02 s time-out cannot be met on any machine this runs
    # on. Where the clock runs out varies with the machine's load, so the test asserts what is
    # claimed (nothing but SSC107, which says what was left undecided), not a wall-clock bound:
    # the time-out's cost is measured by `numerla bench --only analysis`.
    ir, _ = check(generate(1000, seed=5), "big.ssc")
    full = {d.code for d in run_all(ir, LintOptions(timeout=60.0))}
    assert "SSC107" not in full  # with time the file is decided, so SSC107 below is the time-out's
    found = run_all(ir, LintOptions(timeout=0.02))
    assert [d.code for d in found] == ["SSC107"]  # no SSC106 "otherwise is unreachable", no gap, ...
    (slow,) = found
    assert "the time-out of 0.02 s ran out; undecided: " in slow.message


def test_diagnostics_point_at_the_rule() -> None:
    found = analyse("""rule a:
  when x < 5
  allow *

rule b:
  when x < 3
  allow *

otherwise allow *

fallback throttle = -1.0
""")
    (d,) = found
    assert (d.code, d.rule, d.line, d.column) == ("SSC102", "b", 14, 1)
    assert d.end_line >= d.line


def test_an_interval_that_holds_no_float_is_ssc104_with_a_replayed_witness() -> None:
    """Issue 19: `allow p > x, p < x + 1e-20` linted clean, yet the monitor fell back at almost every
    mode: the exact set is not empty, but no float lies in it."""
    from numerla_dsl import frontend
    from numerla_dsl.analysis import run_all
    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.lint import LintOptions

    text = """ruleset nofloat
mode { x : real [0, 10] }
param p : real [0, 15]
fallback p = 0
rule thin: when x > 5 allow p > x, p < x + 1e-20
rule fine: when x > 2 allow p > x, p < x + 1e-3
otherwise allow p <= x / 10
"""
    ir, _ = frontend.check(text, "nofloat.ssc")
    found = run_all(ir, LintOptions(timeout=20.0))
    assert [(d.code, d.rule) for d in found] == [("SSC104", "thin")]
    d = Ruleset.from_ir(ir).decide(dict(found[0].counterexample.mode))
    assert (d.source, d.reason_code) == ("fallback", "empty_set")
