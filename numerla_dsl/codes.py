"""The diagnostic codes: one entry per code, with its severity and its documentation.

Codes are stable (see `docs/codes.md` and `../shared/spec/ssc-language.md`); messages may improve.
`numerla lint --explain CODE` prints `CODES[code].doc`. Each doc says what the check finds, why it
matters, an example, and how to fix it, the way ruff documents its rules.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class Code:
    code: str
    severity: Literal["error", "warning"]
    title: str
    doc: str = ""


_ENTRIES = [
    Code("SSC000", "error", "file cannot be read"),
    Code("SSC001", "error", "syntax error"),
    Code("SSC002", "error", "undefined name"),
    Code("SSC003", "error", "type error"),
    Code("SSC004", "error", "non-linear expression"),
    Code("SSC005", "error", "duplicate name"),
    Code("SSC006", "error", "value outside its declared domain"),
    Code("SSC007", "error", "fallback missing, incomplete, or outside the declared domain"),
    Code("SSC008", "error", "empty or inverted domain"),
    Code("SSC101", "error", "coverage gap"),
    Code("SSC102", "warning", "shadowed rule"),
    Code("SSC103", "warning", "vacuous rule"),
    Code("SSC104", "error", "empty allowed set"),
    Code("SSC105", "error", "requirement violated"),
    Code("SSC106", "warning", "otherwise never decides"),
    Code("SSC107", "warning", "analysis inconclusive"),
    Code("SSC108", "error", "the assumptions leave no mode at all"),
]

CODES: dict[str, Code] = {c.code: c for c in _ENTRIES}
