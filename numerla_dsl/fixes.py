"""Fixes for diagnostics, as text edits: the safe ones `numerla lint --fix` applies, and suggestions.

A fix is *safe* when applying it cannot change what the compiled function decides for any mode:

* SSC101 (coverage gap): add `otherwise allow <the fallback>`. The modes that no rule covers get
  the fallback today (the monitor's `no_rule`); the `otherwise` gives them that same action, now
  stated in the file and checked by the analyses.
* SSC103 (vacuous rule), in a file without `assume`: delete the rule. It holds for no mode of the
  mode space, so it never decides. Comments on their own lines above it are kept. With `assume`s
  the rule may only be vacuous *under the assumptions*, and the compiled function does not check
  assumptions at run time (a mode they rule out can still reach the rule), so there the deletion
  is a suggestion, not a safe fix (the property test found this).

Suggestions (never applied by `--fix`, offered by the language server as code actions): replace a
misspelt name by the one the diagnostic's "did you mean" names (SSC002, SSC006).

`apply_safe_fixes` re-lints the result and keeps a fix only if it removes its diagnostic and adds
no new error (an `otherwise` that would violate a `require` is not applied).
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

from numerla_dsl import cst
from numerla_dsl.diagnostics import Diagnostic

SAFE_CODES = ("SSC101", "SSC103")
_DID_YOU_MEAN = re.compile(r"did you mean `([^`]+)`\?")


@dataclass(frozen=True)
class Edit:
    start: int  # character offsets into the text; start == end inserts
    end: int
    new: str


@dataclass(frozen=True)
class Fix:
    code: str
    title: str
    edits: tuple[Edit, ...]
    safe: bool


def _line_start(text: str, offset: int) -> int:
    return text.rfind("\n", 0, offset) + 1


def _line_end(text: str, offset: int) -> int:
    end = text.find("\n", offset)
    return len(text) if end < 0 else end


def _offset(text: str, line: int, column: int) -> int:
    starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
    return min(len(text), starts[min(line, len(starts)) - 1] + column - 1)


def fallback_allowed(module: cst.Module) -> str | None:
    """`name == value, ...` for the fallback's values, as written; None without a fallback."""
    for item in module.items:
        if isinstance(item, cst.FallbackDecl) and item.items:
            return ", ".join(f"{i.name.text} == {i.value.text.replace(' ', '')}" for i in item.items)
    return None


def _otherwise_fix(text: str, module: cst.Module) -> Fix | None:
    if any(isinstance(i, cst.OtherwiseDecl) for i in module.items):
        return None
    allowed = fallback_allowed(module)
    if allowed is None:
        return None
    rules = [i for i in module.items if isinstance(i, cst.RuleDecl)]
    at = _line_end(text, rules[-1].span.end) if rules else len(text.rstrip("\n"))
    line = f"otherwise allow {allowed}  # the fallback, for the modes no rule covers"
    return Fix("SSC101", f"add `otherwise allow {allowed}` (the fallback) for the modes no rule covers",
               (Edit(at, at, "\n\n" + line),), safe=True)


def _delete_rule_fix(text: str, module: cst.Module, name: str) -> Fix | None:
    assumed = any(isinstance(i, cst.AssumeDecl) for i in module.items)
    rule = next((i for i in module.items if isinstance(i, cst.RuleDecl) and i.name.text == name), None)
    if rule is None:
        return None
    start, end = rule.span.start, rule.span.end
    if not text[_line_start(text, start):start].strip():
        start = _line_start(text, start)  # the rule starts its line: take the indentation too
    line_end = _line_end(text, end)
    rest = text[end:line_end]
    if not rest.strip() or rest.strip().startswith("#"):
        end = min(len(text), line_end + 1)  # its trailing comment and the newline go with it
    why = "the assumptions rule out every mode it covers" if assumed else "it never decides"
    return Fix("SSC103", f"delete the vacuous rule `{name}` ({why})", (Edit(start, end, ""),), safe=not assumed)


def _did_you_mean_fix(text: str, d: Diagnostic) -> Fix | None:
    for note in d.notes:
        m = _DID_YOU_MEAN.search(note)
        if m and d.line == d.end_line:
            start, end = _offset(text, d.line, d.column), _offset(text, d.end_line, d.end_column)
            return Fix(d.code, f"replace `{text[start:end]}` by `{m.group(1)}`", (Edit(start, end, m.group(1)),), safe=False)
    return None


def fixes_for(text: str, diagnostics: list[Diagnostic], path: str | None = None) -> list[tuple[Diagnostic, Fix]]:
    """Each diagnostic that has a fix, with it (safe fixes and suggestions)."""
    wanted = [d for d in diagnostics if d.code in SAFE_CODES or _DID_YOU_MEAN.search(" ".join(d.notes))]
    if not wanted:
        return []
    from numerla_dsl.parser import parse_module

    module = parse_module(text, path).module
    out: list[tuple[Diagnostic, Fix]] = []
    for d in wanted:
        fix: Fix | None = None
        if d.code == "SSC101":
            fix = _otherwise_fix(text, module)
        elif d.code == "SSC103" and d.rule is not None:
            fix = _delete_rule_fix(text, module, d.rule)
        else:
            fix = _did_you_mean_fix(text, d)
        if fix is not None and all(fix != f for _, f in out):
            out.append((d, fix))
    return out


def apply(text: str, fixes: list[Fix]) -> str:
    """`text` with the fixes' edits applied (overlapping edits: the later fix is skipped)."""
    edits = sorted((e for f in fixes for e in f.edits), key=lambda e: (e.start, e.end))
    out, pos = [], 0
    for e in edits:
        if e.start < pos:
            continue
        out.append(text[pos:e.start])
        out.append(e.new)
        pos = e.end
    out.append(text[pos:])
    return "".join(out)


def unified_diff(old: str, new: str, path: str) -> str:
    return "".join(difflib.unified_diff(old.splitlines(keepends=True), new.splitlines(keepends=True), f"a/{path}", f"b/{path}"))
