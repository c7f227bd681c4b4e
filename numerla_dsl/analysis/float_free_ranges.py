"""SSC141: an action's or param's declared range that holds no float.

Contract: for each interval control `p : real [lo, hi]` (action or param), the warning is reported
iff no float lies in [lo, hi] (`float_sets.float_interval` is None: `[2.64, 2.64]`, or
`[1.00000000000000001, 1.00000000000000002]`). The monitor's allowed sets are the floats of the
exact sets, all inside the declared range, so every decision by a rule or `otherwise` is then the
fallback ("empty_set"), and the fallback's own value is a float outside the range. The witness is
the pair of floats either side of the range; the fix widens the range to the nearer one, written as
the shortest decimal that takes it in (`float_ranges.covering_decimal`). No solver: a few exact
comparisons per declaration. (Where a rule or `otherwise` decides, SSC104 reports the same with a
replayed mode.)
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

from numerla_dsl.analysis.float_ranges import covering_decimal
from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Code, Diagnostic
from numerla_dsl.float_sets import float_interval
from numerla_dsl.ir import Interval, RulesetIR
from numerla_dsl.rational import rational_text

# The code this check reports and its doc (`numerla lint --explain SSC141`).
CODE = Code(
    "SSC141",
    "warning",
    "an action's or param's range that holds no float",
    """
What it finds: an action's or param's declared range that holds no float: `param p : real [2.64,
2.64]` (2.64 is no float: the floats nearest it are 2.6399999999999996803... and
2.6400000000000001243...), or a range narrower than the spacing of the floats around it.

Why it matters: the monitor's actions are floats, and every allowed set it gives lies inside the
declared range, so every decision by a rule or `otherwise` is empty: the monitor always falls back
(reason "empty_set"), and even the fallback's value, a float, lies outside the range. SSC104
reports each rule where this happens, with a mode.

Example:
    param p : real [2.64, 2.64]     # SSC141: declare it as [2.64, 2.6400000000000002]

Fix: widen the range to take in the nearer float (the note gives the range to write).
""",
)


def check(ir: RulesetIR, path: str | None = None) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    for c in ir.controls:
        if not isinstance(c, Interval) or float_interval(c.lo, False, c.hi, False) is not None:
            continue
        try:
            below = float(c.lo)
        except OverflowError:
            continue
        if Fraction(below) > c.lo:
            below = math.nextafter(below, -math.inf)
        above = math.nextafter(below, math.inf)  # no float in the range: the next one is above it
        if c.lo - Fraction(below) <= Fraction(above) - c.hi:
            nearer, fix = below, f"[{covering_decimal(below, 'lower')}, {rational_text(c.hi)}]"
        else:
            nearer, fix = above, f"[{rational_text(c.lo)}, {covering_decimal(above, 'upper')}]"
        out.append(diagnostic(
            CODE,
            f"the range [{rational_text(c.lo)}, {rational_text(c.hi)}] of `{c.name}` holds no float: every "
            "decision by a rule or `otherwise` falls back (empty_set)",
            c.span,
            path=path,
            notes=[f"the floats nearest it are {_digits(below)} below and {_digits(above)} above; declare it "
                   f"as {fix} to take {_digits(nearer)} in"],
        ))
    return out


def _digits(f: float) -> str:
    """A float as its exact decimal, cut to 20 significant digits (`repr` would write 2.64 for the
    float just above 2.64, which is the point of the message)."""
    exact = Decimal(f)
    short = format(exact, ".20g")
    return short if Decimal(short) == exact else short + "..."
