"""The lint-cli bench's judgement of its own figures: verdicts read from lint's JSON, goals met
only by conclusive runs, growth exponents that a cut run cannot pass."""

from __future__ import annotations

import json
import math

from hypothesis import given, strategies as st

from runtime.applications.bench.lint_cli import _growth_results, conclusive, front_end_cpu, growth, verdict


def _doc(codes: list[str]) -> str:
    return json.dumps({"files": [{"path": "f.ssc", "diagnostics": [{"code": c} for c in codes]}]})


def test_verdict_counts_codes_and_says_clean():
    assert verdict(_doc([]), 0) == "clean"
    assert verdict(_doc(["SSC110", "SSC102", "SSC110"]), 1) == "SSC102x1 SSC110x2"
    assert verdict("Traceback ...", 2) == "exit 2, no JSON"


def test_a_time_out_or_a_crash_is_not_conclusive():
    assert conclusive("clean") and conclusive("SSC102x975 SSC110x6")
    assert not conclusive("SSC102x237 SSC107x1")
    assert not conclusive("exit 2, no JSON")


@given(st.floats(0.5, 2.0), st.floats(1e-3, 10.0))
def test_growth_recovers_a_power_law(k, scale):
    sizes = [100, 1000, 10000]
    assert math.isclose(growth(sizes, [scale * n ** k for n in sizes]), k, rel_tol=1e-9)


def test_a_cut_run_cannot_meet_the_growth_goal():
    sizes, times = [100, 1000, 10000], [0.5, 1.0, 10.0]  # slope 1 over the last decade
    whole, last = _growth_results("slabs", sizes, times, cut=False)
    assert last.met and math.isclose(last.value, 1.0)
    assert whole.met
    for r in _growth_results("slabs", sizes, times, cut=True):
        assert r.met is False and "lower bound" in r.name


def test_front_end_figure_times_a_real_file():
    text = "ruleset t\nmode { x : real [0, 1] }\naction a : {0, 1}\nrule r: when x < 0.5 allow a == 1\nfallback a = 0\n"
    fe, lex = front_end_cpu(text, repeat=1)
    assert fe >= 0 and lex >= 0
