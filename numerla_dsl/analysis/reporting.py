"""Diagnostics of the analyses: code and severity (the check's `Code`), position and text of a mode."""

from __future__ import annotations

from numerla_dsl.diagnostics import Code, Counterexample, Diagnostic
from numerla_dsl.ir import Span


def diagnostic(
    code: Code,
    message: str,
    span: Span | None,
    *,
    path: str | None = None,
    rule: str | None = None,
    counterexample: Counterexample | None = None,
    notes: list[str] | None = None,
) -> Diagnostic:
    s = span or Span(line=1, column=1, end_line=1, end_column=1)
    return Diagnostic(
        code=code.code,
        severity=code.severity,
        message=message,
        path=path,
        line=s.line,
        column=s.column,
        end_line=s.end_line,
        end_column=s.end_column,
        rule=rule,
        counterexample=counterexample,
        notes=notes or [],
    )


def mode_text(cex: Counterexample) -> str:
    return ", ".join(f"{n}={_value(v)}" for n, v in cex.mode.items())


def action_text(cex: Counterexample) -> str:
    return ", ".join(f"{n}={_value(v)}" for n, v in (cex.action or {}).items())


def _value(v: float | str) -> str:
    if isinstance(v, str):
        return v
    f = float(v)
    return str(int(f)) if f.is_integer() and abs(f) < 1e16 else repr(f)


NOT_REPLAYED = (
    "no float mode near this witness reproduces the problem in the compiled function (it lies on an "
    "exact boundary such as `x == 0.99`, which no float satisfies); the exact witness is in `exact`"
)


def replay_note(replayed: bool, margin) -> list[str]:
    if not replayed:
        return [NOT_REPLAYED]
    return []
