"""Exact rational intervals as float intervals: the ends the runtime reports (float-exactness).

An allowed interval is exact: `lo < p <= hi` with rational ends (`p > 15 - y` at y = 1e-17 has the
end 15 - 1e-17, no float). What the runtime reports is a float interval holding *exactly the floats
of the exact set*, and never an end outside it (a caller that ignores the open flags, or clips into
[lo, hi], must still land inside):

* an end that is a float keeps its open flag (`p > 1` is (1.0, open));
* an end that is not a float is rounded inwards to the nearest float inside the set, which is then
  a closed end (`p <= x / 10` at x = 1 has the end 0.09999999999999999, closed: float(0.1) is
  5.5e-18 above 1/10);
* an exact interval that holds no float (`p > x, p < x + 1e-20`) has no float interval (None): the
  runtime treats it as empty (fallback "empty_set"), and lint reports it (SSC104), with a witness.

`float(Fraction)` is correctly rounded, and the comparisons are on integers (as in
`compiled.float_threshold`): a Fraction comparison with a float costs ten times more.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction


def _cmp(f: float, q: Fraction) -> int:
    """The sign of f - q, exactly."""
    n, d = f.as_integer_ratio()
    a, b = n * q.denominator, q.numerator * d
    return (a > b) - (a < b)


def lower_end(lo: Fraction, lo_open: bool) -> tuple[float, bool]:
    """The float lower end of `lo < x` (open) or `lo <= x`: (end, open)."""
    try:
        f = float(lo)
    except OverflowError:
        return (math.inf, False) if lo > 0 else (-math.inf, False)
    c = _cmp(f, lo)
    if c == 0:
        return f, lo_open
    return (f if c > 0 else math.nextafter(f, math.inf)), False


def upper_end(hi: Fraction, hi_open: bool) -> tuple[float, bool]:
    """The float upper end of `x < hi` (open) or `x <= hi`: (end, open)."""
    try:
        f = float(hi)
    except OverflowError:
        return (math.inf, False) if hi > 0 else (-math.inf, False)
    c = _cmp(f, hi)
    if c == 0:
        return f, hi_open
    return (f if c < 0 else math.nextafter(f, -math.inf)), False


def float_interval(lo: Fraction, lo_open: bool, hi: Fraction, hi_open: bool) -> tuple[float, float, bool, bool] | None:
    """(lo, hi, lo_open, hi_open) in floats holding exactly the floats of the exact interval, or
    None when it holds no float (an empty exact interval included)."""
    flo, flo_open = lower_end(lo, lo_open)
    fhi, fhi_open = upper_end(hi, hi_open)
    if ends_empty(flo, fhi, flo_open, fhi_open):
        return None
    return flo, fhi, flo_open, fhi_open


def sum_end(a: float, b: float, strict: bool, lower: bool) -> tuple[float, bool]:
    """The float end (as `lower_end` / `upper_end`) of the exact sum `a + b` of two floats, without
    rationals: TwoSum gives the rounding error of `a + b` exactly (Knuth, TAOCP 4.2.2), and its sign
    says on which side of the float sum the exact one lies."""
    s = a + b
    if not math.isfinite(s):
        return s, strict
    bv = s - a
    err = (a - (s - bv)) + (b - bv)
    if err == 0:
        return s, strict
    if lower:
        return (math.nextafter(s, math.inf) if err > 0 else s), False
    return (math.nextafter(s, -math.inf) if err < 0 else s), False


def ends_empty(lo: float, hi: float, lo_open: bool, hi_open: bool) -> bool:
    """Whether float ends (from `lower_end` / `upper_end`) admit no float."""
    if lo > hi or (lo == hi and (lo_open or hi_open)):
        return True
    return lo_open and hi_open and math.nextafter(lo, math.inf) == hi


def linear_form(coeffs: dict[int, Fraction], const: Fraction) -> tuple[tuple[tuple[int, int], ...], int, int]:
    """`const + sum(c * x[p])` over one common denominator D: ((p, a_p), ...), a_0, D with
    c_p = a_p / D and const = a_0 / D (for `linear_end`)."""
    d = math.lcm(const.denominator, *(c.denominator for c in coeffs.values()))
    return tuple((p, int(c * d)) for p, c in coeffs.items()), int(const * d), d


def linear_end(form: tuple[tuple[tuple[int, int], ...], int, int], xs: Sequence[float], strict: bool,
               lower: bool) -> tuple[float, bool]:
    """The float end (as `lower_end` / `upper_end`) of the exact value of a linear form at the
    floats `xs`, in integers: a float is n / 2^k exactly, so the value is N / M with M = D * 2^K,
    `N / M` is correctly rounded (CPython's int division), and one cross product gives its side.
    About ten times faster than the same in Fractions (no gcd at every step)."""
    terms, a0, d = form
    parts = [(a, *xs[p].as_integer_ratio()) for p, a in terms]
    big = max((q for _, _, q in parts), default=1)
    n = a0 * big + sum(a * num * (big // q) for a, num, q in parts)
    m = d * big
    f = n / m
    fn, fd = f.as_integer_ratio()
    c = fn * m - n * fd  # the sign of f - value
    if c == 0:
        return f, strict
    if lower:
        return (f if c > 0 else math.nextafter(f, math.inf)), False
    return (f if c < 0 else math.nextafter(f, -math.inf)), False


def point_float(v: Fraction, lo: Fraction, hi: Fraction) -> float:
    """The float that stands for the exact point `v` of the range [lo, hi] (a fallback value): the
    float nearest `v` among the floats of the range, i.e. `float(v)` rounded inwards when it falls
    outside (`fallback p = 0.1` in `real [0, 0.1]` is 0.09999999999999999: float(0.1) is above
    1/10). A range that holds no float (SSC141) has no such float: then `float(v)`."""
    f = float(v)
    if _cmp(f, lo) >= 0 and _cmp(f, hi) <= 0:
        return f
    g = math.nextafter(f, -math.inf if _cmp(f, hi) > 0 else math.inf)
    return g if _cmp(g, lo) >= 0 and _cmp(g, hi) <= 0 else f


def fallback_point(control: object, v: Fraction | str) -> Fraction | str:
    """The exact value the monitor applies for the fallback value `v` of `control`: the value
    itself for a choice, the float of `point_float` (as a Fraction) for an interval control. The
    analyses check this, so that what lint proves of the fallback is what the monitor does."""
    from numerla_dsl.ir import Interval

    if isinstance(control, Interval) and not isinstance(v, str):
        return Fraction(point_float(Fraction(v), control.lo, control.hi))
    return v


def affine_interval(lo: float, hi: float, lo_open: bool, hi_open: bool, scale: float,
                    offset: float) -> tuple[float, float, bool, bool] | None:
    """The float interval of the exact image `scale * v + offset` of the float interval (lo, hi)
    (an env's units for a control, `Monitor(units=...)`), its ends rounded inwards: every float in
    it is, exactly, the image of a value of the interval. None when the image holds no float."""
    s, o = Fraction(scale), Fraction(offset)
    a, b = s * Fraction(lo) + o, s * Fraction(hi) + o
    if s < 0:
        a, b, lo_open, hi_open = b, a, hi_open, lo_open
    return float_interval(a, lo_open, b, hi_open)
