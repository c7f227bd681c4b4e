"""SSC140: a mode range end whose nearest float lies outside the range.

Contract: for each real mode variable `x : real [lo, hi]` and each end, the warning is reported iff
the float nearest the end lies outside the range (`float(lo) < lo` or `float(hi) > hi`, compared
exactly). The compiled function reads a float input as the exact rational it is, so that float,
which is what a sensor or a parser gives for the decimal written, is out of the range and falls
back with "out_of_range". The witness is the float itself; the fix names the exact decimal of that
float, which as the range end takes the reading in. No solver: one comparison per end.
"""

from __future__ import annotations

from decimal import ROUND_CEILING, ROUND_FLOOR, Context, Decimal
from fractions import Fraction

from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Code, Diagnostic
from numerla_dsl.ir import RealVar, RulesetIR

# The code this check reports and its doc (`numerla lint --explain SSC140`).
CODE = Code(
    "SSC140",
    "warning",
    "a range end whose nearest float is outside the range",
    """
What it finds: a real mode variable's range end that is not a float and whose nearest float lies
outside the range: `x : real [0, 0.1]` (the float nearest 0.1 is 0.1000000000000000055..., above
1/10) or `[0.3, 1]` (the float nearest 0.3 is below 3/10).

Why it matters: the monitor reads a float input as the exact number it is. A sensor, or a parser
reading "0.1", gives that float; it is outside the range, so the mode falls back (reason
"out_of_range") exactly at the end of the range the rules were written for.

Example:
    mode { x : real [0, 0.1] }      # SSC140: x = 0.1 falls back

Fix: write the end as the float's exact decimal (the note gives it), which takes the reading in;
or keep the range where such a reading should fall back.
""",
)


def check(ir: RulesetIR, path: str | None = None) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    for v in ir.mode:
        if not isinstance(v, RealVar):
            continue
        for end, q in (("lower", v.lo), ("upper", v.hi)):
            try:
                f = float(q)
            except OverflowError:
                continue
            if (Fraction(f) < q) if end == "lower" else (Fraction(f) > q):
                side = "below" if end == "lower" else "above"
                out.append(diagnostic(
                    CODE,
                    f"the {end} end {f!r} of `{v.name}` is not a float, and the float nearest it is {side} it: "
                    f"a reading of {v.name}={f!r} falls back (out_of_range)",
                    v.span,
                    path=path,
                    notes=[f"the float is {Decimal(f)}; write the {end} end as {covering_decimal(f, end)} (that float "
                           "is then inside) to take the reading in, or keep the range if such a reading must fall back"],
                ))
    return out


def covering_decimal(f: float, end: str) -> str:
    """The shortest decimal beyond `f` (above it for an upper end, below for a lower) whose nearest
    float is `f`: as the range end, it admits `f`."""
    rounding = ROUND_CEILING if end == "upper" else ROUND_FLOOR
    for digits in range(1, 40):
        d = Context(prec=digits, rounding=rounding).create_decimal(Decimal(f))
        if float(d) == f:
            return str(d) if "E" not in str(d) else format(d, "f")
    return str(Decimal(f))
