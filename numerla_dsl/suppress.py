"""Which diagnostics a lint reports: `--select` / `--ignore` and `# noqa` comments, as in ruff.

* `select` / `ignore` are code prefixes (`SSC1` is every analysis, `SSC103` one code); a code is
  reported when it matches a selected prefix (or nothing is selected) and no ignored one.
* `# noqa: SSC103` (several: `# noqa: SSC102, SSC103`) at the end of a line drops those codes for
  diagnostics that start on that line; on the header line of a rule (`rule NAME ...:`) it drops
  them for the whole rule (every diagnostic about that rule or inside its lines). A bare
  `# noqa` drops every code there.
* A directive that drops nothing is reported as SSC030 (unused `noqa`), so stale ones do not pile up.

What is never dropped: the errors of a file that does not lower (syntax, names, types: the
SSC001-SSC0xx errors of the front end). Such a file has no meaning yet, so the analyses did not run
and hiding its errors would let an unchecked file pass.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from numerla_dsl.diagnostics import Code, Diagnostic
from numerla_dsl.ir import RulesetIR

CODE = Code(
    "SSC030",
    "warning",
    "unused `noqa` directive",
    """
What it finds: a `# noqa` directive that drops no diagnostic: the codes it names are not reported
on its line (or, on a rule's header line, anywhere in that rule).

Why it matters: a stale `noqa` would silently hide the next real problem of that kind on the line;
ruff reports the same (RUF100).

Example:
    rule near: when d_car < 10 allow throttle <= 0   # noqa: SSC103   (the rule is not vacuous)

Fix: delete the directive, or correct the list of codes. `# noqa` only drops analysis findings and
warnings; the errors of a file that does not lower (syntax, names, types) always show.
""",
)
UNUSED_NOQA = CODE.code
_NOQA = re.compile(r"#\s*noqa\b(?P<colon>\s*:\s*(?P<codes>[A-Za-z]+\d+(?:\s*,\s*[A-Za-z]+\d+)*))?", re.IGNORECASE)


@dataclass
class Noqa:
    line: int
    column: int  # of the `#`
    end_column: int
    codes: frozenset[str] | None  # None: every code
    used: bool = False


def comment_start(line: str) -> int | None:
    """The index of the `#` that starts a comment on `line`, skipping `#` inside a string."""
    in_string = escaped = False
    for i, ch in enumerate(line):
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch == "#":
            return i
    return None


def noqa_directives(text: str) -> list[Noqa]:
    out: list[Noqa] = []
    for number, line in enumerate(text.split("\n"), start=1):
        if "#" not in line:  # (most lines: no comment, so no character-by-character scan)
            continue
        start = comment_start(line)
        if start is None:
            continue
        m = _NOQA.search(line, start)
        if m is None:
            continue
        codes = None
        if m.group("codes"):
            codes = frozenset(c.strip().upper() for c in m.group("codes").split(","))
        out.append(Noqa(number, m.start() + 1, m.end() + 1, codes))
    return out


def selected(code: str, select: tuple[str, ...] = (), ignore: tuple[str, ...] = ()) -> bool:
    if select and not any(code.startswith(p) for p in select):
        return False
    return not any(code.startswith(p) for p in ignore)


def _rule_lines(ir: RulesetIR | None) -> dict[str, tuple[int, int]]:
    if ir is None:
        return {}
    return {r.name: (r.span.line, r.span.end_line) for r in ir.rules if r.span is not None}


def filter_diagnostics(
    diagnostics: list[Diagnostic],
    text: str,
    ir: RulesetIR | None,
    path: str | None,
    select: tuple[str, ...] = (),
    ignore: tuple[str, ...] = (),
) -> list[Diagnostic]:
    """The diagnostics to report, plus SSC030 for each `noqa` that dropped nothing."""
    directives = noqa_directives(text)
    by_line = {d.line: d for d in directives}
    rules = _rule_lines(ir)
    # A rule suppresses from its header line only: the headers without a directive cannot match,
    # so they are left out (each diagnostic looked at every rule: 3.5 s on a 10,000-rule file).
    rule_at_header = {start: (name, start, end) for name, (start, end) in rules.items() if start in by_line}
    kept: list[Diagnostic] = []
    for d in diagnostics:
        if ir is None and d.severity == "error":
            kept.append(d)  # the file does not lower: its errors always show
            continue
        if not selected(d.code, select, ignore):
            continue
        directive = _matching(by_line.get(d.line), d.code)
        if directive is None:
            for line, (name, start, end) in rule_at_header.items():
                if d.rule == name or start <= d.line <= end:
                    directive = _matching(by_line.get(line), d.code)
                    if directive is not None:
                        break
        if directive is not None:
            directive.used = True
            continue
        kept.append(d)
    if ir is not None and selected(UNUSED_NOQA, select, ignore):
        for n in directives:
            if n.used or (n.codes is not None and not any(selected(c, select, ignore) for c in n.codes)):
                continue
            what = "every code" if n.codes is None else ", ".join(sorted(n.codes))
            kept.append(
                Diagnostic(code=UNUSED_NOQA, severity="warning", message=f"unused `noqa` directive ({what}): nothing is reported here",
                           path=path, line=n.line, column=n.column, end_line=n.line, end_column=n.end_column,
                           notes=["delete the directive, or fix the code list"])
            )
    return sorted(kept, key=Diagnostic.sort_key)


def _matching(directive: Noqa | None, code: str) -> Noqa | None:
    if directive is None or (directive.codes is not None and code not in directive.codes):
        return None
    return directive
