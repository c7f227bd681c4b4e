from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.synthesis.ssca.confidence import binomial_cdf, clopper_pearson_upper, hoeffding_upper


def test_zero_events_closed_form():
    # (1 - p)^n = delta  =>  p = 1 - delta^(1/n); the "rule of three" for delta = 0.05
    ub = clopper_pearson_upper(0, 100, 0.05)
    assert math.isclose(ub, 1 - 0.05 ** (1 / 100))
    assert 0.029 < ub < 0.030


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 400), data=st.data(), delta=st.sampled_from([0.01, 0.05, 0.2]))
def test_upper_bound_is_the_binomial_quantile(n, data, delta):
    k = data.draw(st.integers(0, n))
    ub = clopper_pearson_upper(k, n, delta)
    assert k / n <= ub <= 1.0
    if k < n:
        assert math.isclose(binomial_cdf(k, n, ub), delta, rel_tol=1e-6, abs_tol=1e-9)


def test_exact_bound_beats_hoeffding_with_no_events():
    for n in (10, 100, 1000):
        assert clopper_pearson_upper(0, n, 0.05) < hoeffding_upper(0, n, 0.05)


def test_bound_shrinks_with_more_clean_rollouts():
    assert clopper_pearson_upper(0, 400, 0.05) < clopper_pearson_upper(0, 100, 0.05)
    assert clopper_pearson_upper(3, 100, 0.05) > clopper_pearson_upper(0, 100, 0.05)
