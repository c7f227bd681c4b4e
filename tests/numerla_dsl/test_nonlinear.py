"""`numerla_dsl.nonlinear`: the float error bound holds, float paths agree bit for bit, interval
ranges contain every value, and the Z3 translations mean the same as the exact evaluation."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl.nonlinear import Term, exact, float_error, np_value, py_code, to_z3, value_range

RANGES = {"x": (Fraction(-7), Fraction(12)), "y": (Fraction(-1, 3), Fraction(1e6))}
Q = st.fractions(min_value=-50, max_value=50, max_denominator=1000)

@st.composite
def terms(draw, depth: int = 3) -> Term:
    kind = draw(st.sampled_from(["var", "const", "sum", "prod", "pow", "call"] if depth else ["var", "const"]))
    if kind == "var":
        return Term.var(draw(st.sampled_from(sorted(RANGES)))).scaled(draw(Q))
    if kind == "const":
        return Term.number(draw(Q))
    if kind == "pow":
        return draw(terms(depth - 1)).power(draw(st.integers(0, 3)))
    if kind == "call":
        fn = draw(st.sampled_from(["min", "max", "abs"]))
        args = [draw(terms(depth - 1)) for _ in range(1 if fn == "abs" else draw(st.integers(2, 3)))]
        return Term.call(fn, args)
    a, b = draw(terms(depth - 1)), draw(terms(depth - 1))
    return a.plus(b) if kind == "sum" else a.times(b)

@settings(max_examples=300, deadline=None)
@given(terms(), st.lists(st.tuples(st.floats(-7, 12), st.floats(-1 / 3, 1e6)), min_size=1, max_size=20))
def test_float_value_is_within_the_bound_and_both_float_paths_agree(t: Term, pts) -> None:
    e = t.to_poly()
    mag = {n: float(max(abs(lo), abs(hi))) for n, (lo, hi) in RANGES.items()}
    bound = float_error(e, mag)
    X = np.array(pts, dtype=float)
    code = py_code(e, lambda n: n)
    batch = np_value(e, lambda n: X[:, "xy".index(n)], len(pts))
    for k, (x, y) in enumerate(pts):
        fast = eval(code, {"min": min, "max": max, "abs": abs}, {"x": x, "y": y})  # noqa: S307 - our own numbers
        assert fast == batch[k] or (fast != fast and batch[k] != batch[k])
        value = exact(e, {"x": Fraction(x), "y": Fraction(y)})
        if bound is not None:
            assert abs(Fraction(fast) - value) <= Fraction(bound[1]), (code, x, y)
            assert abs(value) <= Fraction(bound[0]) * (1 + Fraction(1, 10**9))
        lo, hi = value_range(e, {n: (a, False, b, False) for n, (a, b) in RANGES.items()})
        assert lo <= value <= hi

@settings(max_examples=100, deadline=None)
@given(terms(depth=2), st.tuples(st.fractions(-7, 12, max_denominator=50), st.fractions(Fraction(-1, 3), 100, max_denominator=50)))
def test_z3_term_has_the_exact_value(t: Term, point) -> None:
    e = t.to_poly()
    ctx = z3.Context()
    vals = {"x": point[0], "y": point[1]}
    term = to_z3(e, lambda n: z3.RealVal(str(vals[n]), ctx), lambda q: z3.RealVal(str(q), ctx))
    got = z3.simplify(term)
    assert Fraction(got.numerator_as_long(), got.denominator_as_long()) == exact(e, vals)


def test_minus_ir_is_the_difference_as_ir() -> None:
    from fractions import Fraction as F

    from numerla_dsl.nonlinear import Term

    x, y, two, half = Term.var("x"), Term.var("y"), Term.number(F(2)), Term.number(F(1, 2))
    terms = [x, y, two, half, Term.number(F(0)), x.plus(two), y.plus(x.scaled(F(3))), x.plus(half, -1), x.times(y),
             Term.call("abs", [x]), x.plus(y).plus(two)]
    for a in terms:
        for b in terms:
            got, want = a.minus_ir(b), a.plus(b, -1).to_ir()
            assert got == want and type(got) is type(want) and list(getattr(got, "coeffs", {})) == list(getattr(want, "coeffs", {}))
            assert got.model_dump_json() == want.model_dump_json()
