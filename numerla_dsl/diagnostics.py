"""Diagnostics: structured values with source spans, shared by the front end and the Z3 analyses.

Rendering (text with carets, json, sarif, github) lives in `numerla_dsl.render`; this module only
defines the values, so that every stage can produce them without importing the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Code:
    """One diagnostic code: its severity, title and the doc `numerla lint --explain` prints.

    Each check defines its `Code` beside itself and reports with it; the registry of all codes is
    `numerla_dsl.codes.CODES`."""

    code: str
    severity: Severity
    title: str
    doc: str = ""


# defer_build (both models): validators built on the first diagnostic, not at every start-up.
class Counterexample(BaseModel):
    """A witness that reproduces the problem when fed to the compiled function (and `numerla explain`).

    Reals are JSON numbers (floats nearest to the exact witness; `exact` keeps the rationals as
    "p/q" strings), enumeration members are strings.
    """

    model_config = ConfigDict(extra="forbid", defer_build=True)

    mode: dict[str, float | str]
    action: dict[str, float | str] | None = None
    exact: dict[str, str] | None = None


class Diagnostic(BaseModel):
    model_config = ConfigDict(extra="forbid", defer_build=True)

    code: str  # stable: SSC001..SSC008 front end, SSC101..SSC108 analyses, see docs/codes.md
    severity: Severity
    message: str
    path: str | None = None
    line: int = 1
    column: int = 1
    end_line: int = 1
    end_column: int = 1
    rule: str | None = None  # the rule the diagnostic is about, if any
    counterexample: Counterexample | None = None
    notes: list[str] = Field(default_factory=list)  # extra lines: "did you mean", "expected ...", ...

    def sort_key(self) -> tuple[int, int, str]:
        return (self.line, self.column, self.code)


class RulesetError(Exception):
    """Raised by `numerla_dsl.parse` / `numerla_dsl.load` when a file has errors; carries them all."""

    def __init__(self, diagnostics: list[Diagnostic]):
        self.diagnostics = sorted(diagnostics, key=Diagnostic.sort_key)
        first = self.diagnostics[0] if self.diagnostics else None
        head = (
            f"{first.path or '<text>'}:{first.line}:{first.column}: {first.code} {first.message}"
            if first
            else "invalid rule file"
        )
        more = len(self.diagnostics) - 1
        super().__init__(head + (f" (and {more} more)" if more > 0 else ""))
