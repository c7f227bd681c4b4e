"""The registry of diagnostic codes: every code, gathered from the module that reports it.

Each check documents its code beside itself, the way ruff documents its rules: a module-level
`Code` (code, severity, title, and a doc that says what the check finds, why it matters, an
example, and how to fix it) next to the check that reports it, which takes its severity from it.
Codes are stable; messages may improve. This module only gathers them:

| codes                   | documented in                                                           |
|-------------------------|-------------------------------------------------------------------------|
| SSC000                  | `numerla_dsl.frontend` (reading the file)                               |
| SSC001-SSC009           | `numerla_dsl.lower.language_codes` (beside the parser and the lowering) |
| SSC020-SSC024           | `numerla_dsl.safety_codes` (beside `lower_dynamics`)                    |
| SSC030                  | `numerla_dsl.suppress`                                                  |
| SSC040, SSC042 / SSC041 | `numerla_dsl.target.c` / `numerla_dsl.target.onnx_graph`                |
| SSC101-108,110,140,141  | each check's module in `numerla_dsl.analysis` (`ANALYSES`)              |
| SSC109, SSC111-SSC117   | `numerla_dsl.verify.pipeline`                                           |

`numerla lint --explain CODE` prints `CODES[code].doc`; SARIF output takes its rule descriptions
from it; the table of all codes in `docs/language.md` is generated from it
(tests/numerla_dsl/test_codes_doc.py). Importing this module imports the checks (and so z3 and
numpy): import it where a code's doc or severity is needed, not at the top of a light module.
"""

from __future__ import annotations

from numerla_dsl import frontend, safety_codes, suppress
from numerla_dsl.analysis import (
    coverage_gap,
    empty_set,
    first_match_trap,
    float_free_ranges,
    float_ranges,
    inconclusive,
    no_mode,
    requirements,
    shadowed,
    unreachable_otherwise,
    vacuous,
)
from numerla_dsl.diagnostics import Code
from numerla_dsl.lower import language_codes as language
from numerla_dsl.target import c, onnx_graph
from numerla_dsl.verify import pipeline

FRONT_END: tuple[Code, ...] = (frontend.UNREADABLE, *language.CODES, *safety_codes.CODES)
"""The codes of the front ends (the rule language's and the safety model's)."""

ANALYSES: tuple[Code, ...] = tuple(
    m.CODE
    for m in (coverage_gap, shadowed, vacuous, empty_set, requirements, unreachable_otherwise, inconclusive, no_mode,
              first_match_trap, float_ranges, float_free_ranges)
)
"""The codes of `numerla lint`'s analyses (`numerla_dsl.analysis`), one per check module."""

TOOLING: tuple[Code, ...] = (suppress.CODE, c.INEXACT_IN_C, onnx_graph.INEXACT_IN_ONNX, c.NOT_A_C_NAME)
"""The codes of the rule-author tools: suppressions and the compile targets."""

SAFETY_PROOF: tuple[Code, ...] = pipeline.CODES
"""The codes of `numerla verify`'s safety proof."""


def _registry(*groups: tuple[Code, ...]) -> dict[str, Code]:
    entries = sorted((c for group in groups for c in group), key=lambda c: c.code)
    twice = sorted({a.code for a, b in zip(entries, entries[1:]) if a.code == b.code})
    if twice:  # one number given to two checks: `--explain` and the severity would pick one of them
        raise ValueError(f"diagnostic codes defined twice: {', '.join(twice)}")
    return {c.code: c for c in entries}


CODES: dict[str, Code] = _registry(FRONT_END, ANALYSES, TOOLING, SAFETY_PROOF)
"""Every diagnostic code, by code, in order."""
