"""The one rational formatter: exact, shortest decimal when there is one, readable back."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl.frontend import parse_ir
from numerla_dsl.rational import rational_text

rationals = st.fractions(max_denominator=10**6) | st.builds(
    lambda n, k: Fraction(n, 2**k * 5 ** (k // 2)), st.integers(-(10**30), 10**30), st.integers(0, 60)
)


def test_examples() -> None:
    assert rational_text(Fraction(7)) == "7"
    assert rational_text(Fraction(-3, 4)) == "-0.75"
    assert rational_text(Fraction(1, 10)) == "0.1"  # not 1/10, and not the float 0.1000000000000000055...
    assert rational_text(Fraction(1, 2**40)) == "0.0000000000009094947017729282379150390625"  # no rounding
    assert rational_text(Fraction(-1, 3)) == "-1/3"
    assert rational_text(Fraction(-1, 3), source=True) == "(-1 / 3)"
    assert rational_text(Fraction(5, 2), source=True) == "2.5"


@given(rationals)
def test_the_text_reads_back_as_the_same_number(q: Fraction) -> None:
    text = rational_text(q)
    assert Fraction(text) == q
    if "." in text:
        assert not text.endswith("0") and not text.endswith(".")  # the shortest decimal
    else:
        assert ("/" in text) == (q.denominator != 1)


@settings(deadline=None, max_examples=40)
@given(st.fractions(min_value=-1000, max_value=1000, max_denominator=2000))  # within SSC's 50 digits
def test_the_source_form_means_the_same_number_in_a_rule_file(q: Fraction) -> None:
    text = rational_text(q, source=True)
    ir = parse_ir(f"ruleset t\nmode {{ x : real [-1, 1] }}\naction a : {{0, 1}}\n"
                  f"rule r: when x < {text} allow *\nfallback a = 0\n")
    # `x < q` lowers to `x - q < 0`
    assert ir.rules[0].when.expr.const == -q
