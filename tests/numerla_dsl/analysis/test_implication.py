"""`implication`'s index of a conjunction: its shortcuts against the plain arithmetic.

(Soundness of `implies` and `implies_conj` against points: `test_prefix_reduction.py`.)
"""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl.analysis import implication
from numerla_dsl.ir import Cmp, Linear

rationals = st.fractions(min_value=-50, max_value=50, max_denominator=1000)
units = st.sampled_from([Fraction(1), Fraction(-1)])


def _direction_reference(u) -> tuple:
    coeffs, k, strict = u
    if not coeffs:
        return ((), -k, strict)
    names = sorted(coeffs)
    scale = abs(coeffs[names[0]])
    return (tuple((n, coeffs[n] / scale) for n in names), -k / scale, strict)


@settings(max_examples=300, deadline=None)
@given(first=st.one_of(units, rationals.filter(lambda q: q != 0)),
       rest=st.lists(rationals.filter(lambda q: q != 0), max_size=3), k=rationals, strict=st.booleans())
def test_a_direction_is_the_coefficients_over_the_first_ones_size(first, rest, k, strict):
    coeffs = {"a": first, **{f"x{j}": q for j, q in enumerate(rest)}}
    u = (coeffs, k, strict)
    assert implication._direction(u) == _direction_reference(u)


@settings(max_examples=300, deadline=None)
@given(coeffs=st.dictionaries(st.sampled_from(["a", "b", "c"]), st.one_of(rationals, st.just(Fraction(0))),
                              min_size=1, max_size=3),
       k=rationals, op=st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
def test_the_upper_bounds_of_a_comparison_are_its_meaning(coeffs, k, op):
    # `c.x + k OP 0` as upper constraints `d.x + m < 0` / `<= 0` (zero coefficients dropped)
    ups = implication._uppers(Cmp(expr=Linear(coeffs=coeffs, const=k), op=op))
    nonzero = {n: q for n, q in coeffs.items() if q != 0}
    neg = {n: -q for n, q in nonzero.items()}
    expected = {"<": [(nonzero, k, True)], "<=": [(nonzero, k, False)], ">": [(neg, -k, True)],
                ">=": [(neg, -k, False)], "==": [(nonzero, k, False), (neg, -k, False)], "!=": None}[op]
    assert ups == expected
