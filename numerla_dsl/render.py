"""Renderings of lint results: text (with snippet and caret), json, sarif 2.1.0, github annotations.

Each renderer takes the per-file results of `numerla_dsl.lint` and returns a string; the CLI only
prints it. Text is plain; `colorize` adds ANSI styles through rich when stdout is a terminal.
"""

from __future__ import annotations

from typing import Any

from numerla_dsl import strict_json
from numerla_dsl.diagnostics import Counterexample, Diagnostic
from numerla_dsl.lint import FileResult

FORMATS = ("text", "json", "sarif", "github")


def _summary(results: list[FileResult]) -> dict[str, int]:
    return {
        "files": len(results),
        "errors": sum(r.errors for r in results),
        "warnings": sum(r.warnings for r in results),
    }


def _value(v: float | str) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def counterexample_text(cx: Counterexample) -> list[str]:
    mode = ", ".join(f"{k}={_value(v)}" for k, v in cx.mode.items())
    lines = [f"counterexample: mode {mode}"]
    if cx.action:
        lines.append("                action " + ", ".join(f"{k}={_value(v)}" for k, v in cx.action.items()))
    return lines


def explain_command(path: str, cx: Counterexample) -> str:
    """The `numerla explain` call that replays a counterexample (reals in full precision)."""
    import shlex

    args = " ".join(f"--mode {shlex.quote(f'{k}={v!r}' if isinstance(v, float) else f'{k}={v}')}" for k, v in cx.mode.items())
    return f"numerla explain {shlex.quote(path)} {args}"


def _snippet(text: str | None, d: Diagnostic) -> list[str]:
    if text is None:
        return []
    lines = text.split("\n")
    if not (1 <= d.line <= len(lines)):
        return []
    source = lines[d.line - 1].rstrip("\r").replace("\t", " ")
    if len(source) > 200:  # keep a window around the column on very long lines
        start = max(0, d.column - 80)
        shown = source[start : start + 160]
        col = d.column - start
        if start > 0:
            shown, col = "..." + shown, col + 3
        if start + 160 < len(source):
            shown += "..."
    else:
        shown, col = source, d.column
    if d.end_line == d.line:
        width = d.end_column - d.column
    else:  # a multi-line span: underline to the end of its first line
        width = len(source) - d.column + 1
    width = max(1, min(width, len(shown) - col + 1))
    gutter = str(d.line)
    pad = " " * len(gutter)
    return [
        f" {gutter} | {shown}",
        f" {pad} | {' ' * (col - 1)}{'^' * width}",
    ]


def render_text(results: list[FileResult], summary: bool = True) -> str:
    out: list[str] = []
    for r in results:
        for d in r.diagnostics:
            out.append(f"{d.path or r.path}:{d.line}:{d.column}: {d.code} {d.message}")
            out.extend(_snippet(r.text, d))
            out.extend(f"   = note: {n}" for n in d.notes)
            if d.counterexample is not None:
                out.extend("   " + line for line in counterexample_text(d.counterexample))
                out.append("   reproduce: " + explain_command(d.path or r.path, d.counterexample))
        for n in r.notes:
            out.append(f"{r.path}: note: {n}")
    if summary:
        s = _summary(results)
        files = f"{s['files']} file" + ("s" if s["files"] != 1 else "")
        if s["errors"] or s["warnings"]:
            out.append(
                f"Found {s['errors']} error{'s' if s['errors'] != 1 else ''} and "
                f"{s['warnings']} warning{'s' if s['warnings'] != 1 else ''} in {files}."
            )
        else:
            out.append(f"All checks passed ({files}).")
    return "\n".join(out) + "\n"


def _json_counterexample(cx: Counterexample | None) -> dict[str, Any] | None:
    if cx is None:
        return None
    out: dict[str, Any] = {"mode": dict(cx.mode), "action": dict(cx.action) if cx.action is not None else None}
    if cx.exact is not None:  # the exact rational witness ("p/q"), where no float reproduces it
        out["exact"] = dict(cx.exact)
    return out


def diagnostic_json(d: Diagnostic) -> dict[str, Any]:
    return {
        "code": d.code,
        "severity": d.severity,
        "message": d.message,
        "line": d.line,
        "column": d.column,
        "end_line": d.end_line,
        "end_column": d.end_column,
        "rule": d.rule,
        "notes": list(d.notes),  # e.g. "no float reproduces this gap": the counterexample is not replayable
        "counterexample": _json_counterexample(d.counterexample),
    }


def render_json(results: list[FileResult]) -> str:
    doc = {
        "files": [
            {"path": r.path, "diagnostics": [diagnostic_json(d) for d in r.diagnostics], "notes": list(r.notes)}
            for r in results
        ],
        "summary": _summary(results),
    }
    return strict_json.dumps(doc, indent=2) + "\n"


def _uri(path: str) -> str:
    """A SARIF `artifactLocation.uri` (an RFC 3986 URI reference): a `file:` URI for an absolute path,
    a percent-encoded relative reference otherwise (a space is `%20`, a `#` `%23`, `\\` is `/`)."""
    from pathlib import PurePosixPath, PureWindowsPath
    from urllib.parse import quote

    win = PureWindowsPath(path)
    if win.drive and win.is_absolute():
        return win.as_uri()
    posix = path.replace("\\", "/")
    if PurePosixPath(posix).is_absolute():
        return PurePosixPath(posix).as_uri()
    return quote(posix, safe="/")


def render_sarif(results: list[FileResult]) -> str:
    from importlib.metadata import PackageNotFoundError, version

    from numerla_dsl.codes import CODES  # the registry imports every check: only where its docs are needed

    try:
        tool_version = version("numerla")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        tool_version = "0"
    used = sorted({d.code for r in results for d in r.diagnostics})
    rule_index = {code: i for i, code in enumerate(used)}
    rules = []
    for code in used:
        entry = CODES.get(code)
        title = entry.title if entry else "file cannot be read"
        rules.append(
            {
                "id": code,
                "name": "".join(w.capitalize() for w in title.replace("`", "").replace(",", "").split()),
                "shortDescription": {"text": title},
                "fullDescription": {"text": (entry.doc.strip().split("\n\n")[0] if entry and entry.doc else title)},
                "help": {"text": entry.doc.strip() if entry and entry.doc else title},
                "defaultConfiguration": {"level": entry.severity if entry else "error"},
            }
        )
    sarif_results = []
    for r in results:
        for d in r.diagnostics:
            message = d.message + "".join(f"\n{n}" for n in d.notes)
            if d.counterexample is not None:
                message += "\n" + "\n".join(counterexample_text(d.counterexample))
            item: dict[str, Any] = {
                "ruleId": d.code,
                "ruleIndex": rule_index[d.code],
                "level": d.severity,
                "message": {"text": message},
                "locations": [
                    {
                        "physicalLocation": {
                            "artifactLocation": {"uri": _uri(d.path or r.path)},
                            "region": {
                                "startLine": d.line,
                                "startColumn": d.column,
                                "endLine": d.end_line,
                                "endColumn": d.end_column,
                            },
                        }
                    }
                ],
            }
            if d.counterexample is not None:
                item["properties"] = {"counterexample": _json_counterexample(d.counterexample)}
            if d.rule is not None:
                item.setdefault("properties", {})["rule"] = d.rule
            sarif_results.append(item)
    doc = {
        "$schema": "https://json.schemastore.org/sarif-2.1.0.json",
        "version": "2.1.0",
        "runs": [
            {
                "tool": {
                    "driver": {
                        "name": "numerla",
                        "version": tool_version,
                        "informationUri": "https://arxiv.org/abs/2309.02328",
                        "rules": rules,
                    }
                },
                "columnKind": "unicodeCodePoints",  # our columns count characters, not UTF-16 units
                "results": sarif_results,
            }
        ],
    }
    return strict_json.dumps(doc, indent=2) + "\n"


def _gh_data(s: str) -> str:
    return s.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _gh_prop(s: str) -> str:
    return _gh_data(s).replace(":", "%3A").replace(",", "%2C")


def render_github(results: list[FileResult]) -> str:
    out: list[str] = []
    for r in results:
        for d in r.diagnostics:
            message = d.message + "".join(f"\n{n}" for n in d.notes)
            if d.counterexample is not None:
                message += "\n" + "\n".join(counterexample_text(d.counterexample))
            out.append(
                f"::{d.severity} file={_gh_prop(d.path or r.path)},line={d.line},col={d.column},"
                f"endLine={d.end_line},endColumn={d.end_column},title={_gh_prop(d.code)}::{_gh_data(message)}"
            )
    return "".join(line + "\n" for line in out)


def render(results: list[FileResult], fmt: str) -> str:
    if fmt == "text":
        return render_text(results)
    if fmt == "json":
        return render_json(results)
    if fmt == "sarif":
        return render_sarif(results)
    if fmt == "github":
        return render_github(results)
    raise ValueError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")


def colorize(text: str) -> "Any":
    """A rich `Text` with the codes, carets and notes styled (for a terminal only)."""
    import re

    from rich.text import Text

    from numerla_dsl.codes import CODES

    header = re.compile(r"^(\S.*?:\d+:\d+: )(SSC\d{3})")
    caret = re.compile(r"^ +\| +\^+$")
    styled = Text()
    for line in text.splitlines(keepends=True):
        t = Text(line)
        m = header.match(line)
        stripped = line.strip()
        if m:
            entry = CODES.get(m.group(2))
            t.stylize("bold", 0, m.end(1))
            t.stylize("bold yellow" if entry and entry.severity == "warning" else "bold red", m.start(2), m.end(2))
        elif caret.match(line.rstrip("\n")):
            t.stylize("bold red", line.index("^"))
        elif stripped.startswith("= note:"):
            t.stylize("cyan")
        elif stripped.startswith(("counterexample:", "action ")):
            t.stylize("magenta")
        elif stripped.startswith(("Found ", "All checks passed")):
            t.stylize("bold")
        styled.append(t)
    return styled
