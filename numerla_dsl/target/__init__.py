"""Code generators for the compiled SSC function: C99 (`numerla_dsl.target.c`) and ONNX
(`numerla_dsl.target.onnx_graph`).

Both translate `Ruleset.lowered()` (the rows, guard trees and allowed-set plans that the Python
evaluators run), never the IR directly, so that every target decides from the same compiled form.
The contract of each target: for every float64 mode, its decision equals `Ruleset.decide_batch`'s
bit for bit (rule index, reason code, allowed set). A construct a target cannot evaluate exactly is
refused at compile time with a diagnostic that names it (codes SSC040-SSC049), never approximated.
"""

from __future__ import annotations

from typing import Any

from numerla_dsl.diagnostics import Diagnostic, RulesetError


class TargetError(RulesetError):
    """A rule file that a target cannot express exactly; carries the diagnostics (SSC04x)."""


def refusal(code: str, message: str, node: Any = None, path: str | None = None, rule: str | None = None) -> Diagnostic:
    """An error diagnostic at `node`'s span (a rule, a constraint, a predicate; None: line 1)."""
    span = getattr(node, "span", None)
    where = {}
    if span is not None:
        where = dict(line=span.line, column=span.column, end_line=span.end_line, end_column=span.end_column)
    return Diagnostic(code=code, severity="error", message=message, path=path, rule=rule, **where)
