"""SSC107: analysis inconclusive (the solver gave up, or the file's time-out ran out).

Contract: reported for every check whose query came back `unknown` or was not run before the
deadline; such a check is never counted as a pass. Checks cut off by the time-out are grouped in one
diagnostic so that a huge file gives one clear warning, not thousands.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Code, Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC107`).
CODE = Code(
    "SSC107",
    "error",
    "analysis inconclusive",
    """
What it finds: a check the solver could not decide: it answered "unknown", or the file's time-out
(`numerla lint --timeout SECONDS`, 10 s by default) ran out before the check was done. The message
names the check (and the rule) that stayed undecided; checks cut off by the time-out are grouped
into one diagnostic.

Why it matters: an undecided check is never reported as a pass: a file with SSC107 has not been
shown free of gaps, shadowed rules, empty sets or violated requirements.

Example:
    numerla lint --timeout 0.001 big.ssc
    big.ssc:1:1: SSC107 analysis inconclusive: the time-out of 0.001 s ran out; 212 checks undecided

It is an error: a safety file must not pass unverified, so `numerla lint` fails (exit 1).
`--allow-unknown` (or `allow-unknown = true` in `[tool.numerla]`) makes it a warning again, which
fails only with `--strict`.

Fix: raise `--timeout`; split very large files; simplify conditions with many multi-variable
comparisons.
""",
)


MAX_LISTED = 5


def report(p: "Pass") -> list[Diagnostic]:
    out: list[Diagnostic] = []
    timed_out = [x for x in p.session.inconclusive if x.reason == "timeout"]
    for x in p.session.inconclusive:
        if x.reason != "timeout":
            out.append(
                diagnostic(
                    CODE,
                    f"analysis inconclusive: the solver could not decide {x.what} ({x.check}; {x.reason})",
                    x.span,
                    path=p.path,
                    rule=x.rule,
                )
            )
    if timed_out:
        first = timed_out[0]
        rest = len(timed_out) - 1
        listed = [f"undecided: {x.what} ({x.check})" for x in timed_out[1:MAX_LISTED]]
        more = rest - len(listed)
        out.append(
            diagnostic(
                CODE,
                f"analysis inconclusive: the time-out of {p.session.timeout:g} s ran out; undecided: {first.what}"
                + (f" and {rest} more check{'s' if rest != 1 else ''}" if rest else ""),
                first.span,
                path=p.path,
                rule=first.rule,
                notes=listed + ([f"... and {more} more"] if more > 0 else [])
                + ["raise `--timeout SECONDS`, or split the file"],
            )
        )
    return out
