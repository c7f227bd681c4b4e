"""The Z3 analyses of a ruleset: SSC101..SSC108.

`run_all(ir, options)` runs them all in one incremental solver pass (`ordered_pass`); each check
lives in its own module with its contract ("unsat iff the property holds") in the docstring:

| code   | module                  |
|--------|-------------------------|
| SSC101 | `coverage_gap`          |
| SSC102 | `shadowed`              |
| SSC103 | `vacuous`               |
| SSC104 | `empty_set`             |
| SSC105 | `requirements`          |
| SSC106 | `unreachable_otherwise` |
| SSC107 | `inconclusive`          |
| SSC108 | `no_mode`               |
| SSC110 | `first_match_trap`      |
| SSC140 | `float_ranges` (no solver) |
| SSC141 | `float_free_ranges` (no solver) |

The symbolic compiler is `smt`, the interval prefilters `bounds`, the solver session with deadline
and witness search `session`, and the counterexamples and their replay `witness`. Importing this
package does not import z3; `run_all` does. The lint pipeline takes `run_all` as one of its
analyses (`numerla_dsl.lint.standard_analyses`); this package knows nothing of lint.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from numerla_dsl.diagnostics import Diagnostic
    from numerla_dsl.ir import RulesetIR


def run_all(ir: "RulesetIR", options: object = None) -> list["Diagnostic"]:
    """Every analysis of one ruleset; `options.timeout` (seconds, per file) bounds its wall time,
    the compiled function built for the witness replays included (`numerla_dsl.deadline`)."""
    from numerla_dsl.analysis import ordered_pass

    from numerla_dsl import deadline

    timeout = getattr(options, "timeout", None)
    timeout = 10.0 if timeout is None else max(0.0, float(timeout))
    left = deadline.remaining()  # under lint, what the front end left of the file's time-out
    if left is not None:
        timeout = max(0.0, min(timeout, left))
    from numerla_dsl.analysis import float_free_ranges, float_ranges
    from numerla_dsl.gc_pause import paused

    # (see gc_pause: the collector rescanning the live IR cost ~12 % of a 1000-rule pass); the
    # deadline also bounds the compiled function built for the witness replays
    with paused(), deadline.bounded(time.monotonic() + timeout):
        found = ordered_pass.run(ir, timeout) + float_ranges.check(ir) + float_free_ranges.check(ir)
        return sorted(found, key=_sort_key)


def _sort_key(d: "Diagnostic") -> tuple:
    from numerla_dsl.diagnostics import Diagnostic

    return Diagnostic.sort_key(d)
