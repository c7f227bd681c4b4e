"""Exact rationals as text: the one formatter of the numbers of a rule file.

Messages, explanations, the reasons of a fallback, hover texts and generated SSC source all write
a rational the way a user writes it: an integer (`40`), else a terminating decimal when there is
one (`0.1`, `-2.5`, exact to the last digit), else a fraction (`1/3`; in SSC source the
parenthesised division `(1 / 3)`, which the language reads back as the same number). No float
is involved, so nothing is rounded. (`fractions` and `decimal` print `1/10` and a rounded
quotient; neither gives the shortest exact form.)
"""

from __future__ import annotations

from fractions import Fraction


def rational_text(q: Fraction | int, *, source: bool = False) -> str:
    """`q` exactly: an integer, a terminating decimal, or a fraction (`(p / q)` when `source`)."""
    q = Fraction(q)
    if q.denominator == 1:
        return str(q.numerator)
    d = q.denominator
    twos = fives = 0
    while d % 2 == 0:
        d //= 2
        twos += 1
    while d % 5 == 0:
        d //= 5
        fives += 1
    if d != 1:
        return f"({q.numerator} / {q.denominator})" if source else f"{q.numerator}/{q.denominator}"
    places = max(twos, fives)
    digits = str(abs(q.numerator) * 10**places // q.denominator).rjust(places + 1, "0")
    sign = "-" if q < 0 else ""
    return f"{sign}{digits[:-places]}.{digits[-places:]}".rstrip("0")
