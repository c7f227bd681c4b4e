"""The rule-language commands of `numerla`: lint, fmt, explain, compile.

Exit codes (the contract): 0 clean, 1 errors (or warnings with --strict), 2 usage error,
unreadable file or internal failure. No input produces a traceback.
"""

from __future__ import annotations

import functools
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, NoReturn, Optional

import typer

if TYPE_CHECKING:
    from numerla_dsl.config import Settings
    from numerla_dsl.lint import FileResult, LintOptions

# typer >= 0.2x vendors click (`typer._click`) and older typer uses click itself: take the base of
# usage errors from typer's own BadParameter, so both kinds pass through untouched.
_CLICK_EXCEPTION = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def _no_traceback(fn: Callable[..., Any]) -> Callable[..., Any]:
    """A bug in a command ends in a one-line message and exit 2, never a Python traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (typer.Exit, typer.Abort, _CLICK_EXCEPTION, KeyboardInterrupt):
            raise
        except ModuleNotFoundError as e:
            from numerla_dsl.extras import missing_extra

            message = missing_extra(e)
            if message is None:
                typer.echo(f"internal error: {type(e).__name__}: {e} (please report this)", err=True)
                raise typer.Exit(2) from None
            typer.echo(f"error: {message}", err=True)
            raise typer.Exit(2) from None
        except Exception as e:
            typer.echo(f"internal error: {type(e).__name__}: {e} (please report this)", err=True)
            raise typer.Exit(2) from None

    return wrapper


def _print(text: str) -> None:
    if sys.stdout.isatty():
        from rich.console import Console

        from numerla_dsl.render import colorize

        Console(highlight=False, soft_wrap=True).print(colorize(text), end="")
    else:
        sys.stdout.write(text)


def _usage(message: str) -> NoReturn:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def _settings(config: Optional[Path]) -> "Settings":
    from numerla_dsl.config import ConfigError, load_settings

    try:
        return load_settings(config=config)
    except ConfigError as e:
        _usage(str(e))


def _codes(values: Optional[list[str]], option: str) -> Optional[tuple[str, ...]]:
    """`--select SSC1,SSC2 --select SSC030` -> ("SSC1", "SSC2", "SSC030"); None when not given."""
    if not values:
        return None
    import re

    codes = tuple(c.strip().upper() for v in values for c in v.split(",") if c.strip())
    bad = [c for c in codes if not re.fullmatch(r"SSC\d{0,3}", c)]
    if bad:
        _usage(f"{option}: {', '.join(bad)} is not a code or a code prefix (e.g. SSC103, SSC1)")
    return codes


def _fix(results: list["FileResult"], options: "LintOptions", write: bool, stdin: bool) -> tuple[list["FileResult"], int]:
    """Apply the safe fixes: written atomically (`--fix`), or printed as a diff (`--diff`).

    Returns the results to report (re-linted after `--fix`) and the number of fixes."""
    from numerla_dsl.fixes import unified_diff
    from numerla_dsl.lint import apply_safe_fixes

    out: list[FileResult] = []
    total = 0
    for r in results:
        fixed, applied = apply_safe_fixes(r, options)
        total += len(applied)
        if not write:
            if applied:
                assert r.text is not None and fixed.text is not None
                sys.stdout.write(unified_diff(r.text, fixed.text, r.path))
            out.append(r)
            continue
        if stdin:
            sys.stdout.write(fixed.text if fixed.text is not None else "")
        elif applied:
            assert fixed.text is not None and r.text is not None
            if not _write(r.path, fixed.text, r.text):
                out.append(r)
                continue
        for title in applied:
            fixed.notes.append(f"fixed: {title}")
        out.append(fixed)
    verb = "Fixed" if write else "Would fix"
    typer.echo(f"{verb} {total} problem{'s' if total != 1 else ''}.", err=True)
    return out, total


def _write(path: str, text: str, read: str) -> bool:
    """Write a rule file the command read as `read` (see `atomic_write` for what is refused); on
    failure print `error: PATH: why` and return False, so that the command goes on to the next file."""
    import os

    from numerla_dsl.atomic_write import atomic_write_text

    try:
        written = atomic_write_text(path, text, expected=read)
    except OSError as e:
        typer.echo(f"error: {path}: not written: {e.strerror or e}", err=True)
        return False
    if os.path.islink(path):
        typer.echo(f"note: {path} is a symlink; wrote its target {written}", err=True)
    return True


def _formatted(text: str, name: str, width: int) -> str | None:
    """`numerla fmt`'s output for one text; None (the diagnostics printed) if it cannot be formatted."""
    from numerla_dsl.formatter import FormatError, format_text
    from numerla_dsl.lint import FileResult
    from numerla_dsl.render import render_text

    try:
        return format_text(text, name, line_width=width)
    except FormatError as e:
        if e.diagnostics:
            sys.stderr.write(render_text([FileResult(name, text, e.diagnostics)], summary=False))
        typer.echo(f"error: {name}: {e}", err=True)
        return None


def register(app: typer.Typer) -> None:
    @app.command("lint")
    @_no_traceback
    def lint_command(
        paths: Optional[list[str]] = typer.Argument(None, help="Rule files or folders (every .ssc under a folder); `-` reads stdin."),
        fmt: str = typer.Option("text", "--format", help="Output format: text, json, sarif or github."),
        strict: Optional[bool] = typer.Option(None, "--strict/--no-strict", help="Warnings count as errors."),
        timeout: Optional[float] = typer.Option(None, "--timeout", help="Solver time limit per file, in seconds [default: 10]."),
        select: Optional[list[str]] = typer.Option(None, "--select", help="Report only these codes or prefixes (comma-separated, e.g. SSC1); with no SSC1xx code left, the analyses do not run."),
        ignore: Optional[list[str]] = typer.Option(None, "--ignore", help="Do not report these codes or prefixes (comma-separated)."),
        allow_unknown: Optional[bool] = typer.Option(
            None, "--allow-unknown/--no-allow-unknown", help="An inconclusive analysis (SSC107) is a warning, not an error."
        ),
        fix: bool = typer.Option(False, "--fix", help="Apply the safe fixes (SSC101 otherwise, SSC103 deletion), atomically."),
        diff: bool = typer.Option(False, "--diff", help="Print the safe fixes as a unified diff; write nothing."),
        stdin_filename: Optional[str] = typer.Option(None, "--stdin-filename", help="The name to report for `-` (stdin)."),
        config: Optional[Path] = typer.Option(None, "--config", help="A numerla.toml or pyproject.toml to read instead of the nearest one."),
        explain: Optional[str] = typer.Option(None, "--explain", help="Print the documentation of a code and exit."),
    ) -> None:
        """Parse, type-check and analyse rule files."""
        from numerla_dsl.lint import LintOptions, exit_code, expand_paths, lint_paths, lint_text_result
        from numerla_dsl.render import FORMATS, render

        if explain is not None:
            from numerla_dsl.codes import CODES  # imports every check: only to explain a code

            entry = CODES.get(explain.strip().upper())
            if entry is None:
                _usage(f"unknown code {explain!r}; codes are {', '.join(CODES)}")
            typer.echo(f"{entry.code} [{entry.severity}] {entry.title}\n")
            typer.echo(entry.doc.strip() or "(no documentation yet)")
            raise typer.Exit(0)
        if fmt not in FORMATS:
            _usage(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
        if not paths:
            _usage("give at least one rule file or folder (or `-` for stdin)")
        if timeout is not None and not 0 < timeout < math.inf:
            _usage("--timeout must be a positive, finite number of seconds")
        if fix and diff:
            _usage("--fix and --diff exclude each other (--diff shows what --fix would write)")
        settings = _settings(config).override(
            timeout=timeout, strict=strict, select=_codes(select, "--select"), ignore=_codes(ignore, "--ignore"),
            allow_unknown=allow_unknown,
        )
        options = LintOptions.from_settings(settings)
        problems: list[str] = []
        if paths == ["-"]:
            from numerla_dsl.frontend import read_stream
            from numerla_dsl.lint import FileResult

            shown = stdin_filename or "-"
            text, read_diags = read_stream(sys.stdin.buffer, shown)
            results = [lint_text_result(text, shown, options) if text is not None else FileResult(shown, None, read_diags)]
        elif "-" in paths:
            _usage("`-` (stdin) cannot be mixed with files")
        else:
            files, problems = expand_paths(paths)
            for p in problems:
                typer.echo(f"error: {p}", err=True)
            results = lint_paths(files, options)
        if fix or diff:
            results, fixed = _fix(results, options, write=fix, stdin=paths == ["-"])
            if diff:
                raise typer.Exit(2 if problems else (1 if fixed else 0))
        out = render(results, fmt)
        if fix and paths == ["-"]:
            sys.stderr.write(out)  # stdout carries the fixed text
        elif fmt == "text":
            _print(out)
        else:
            sys.stdout.write(out)
        raise typer.Exit(exit_code(results, settings.strict, len(problems)))

    @app.command("fmt")
    @_no_traceback
    def fmt_command(
        paths: Optional[list[str]] = typer.Argument(None, help="Rule files or folders (every .ssc under a folder); `-` reads stdin, writes stdout."),
        check: bool = typer.Option(False, "--check", help="Only report files that would change (exit 1 if any)."),
        diff: bool = typer.Option(False, "--diff", help="Print the changes as a unified diff; write nothing (exit 1 if any)."),
        line_width: Optional[int] = typer.Option(None, "--line-width", help="Wrap lines longer than this [default: 100]."),
        stdin_filename: Optional[str] = typer.Option(None, "--stdin-filename", help="The name to report for `-` (stdin)."),
        config: Optional[Path] = typer.Option(None, "--config", help="A numerla.toml or pyproject.toml to read instead of the nearest one."),
    ) -> None:
        """Rewrite rule files in canonical form (atomically)."""
        from numerla_dsl.fixes import unified_diff
        from numerla_dsl.frontend import read_source
        from numerla_dsl.lint import FileResult, expand_paths
        from numerla_dsl.render import render_text

        if not paths:
            _usage("give at least one rule file or folder (or `-` for stdin)")
        if line_width is not None and line_width < 40:
            _usage("--line-width must be at least 40")
        width = _settings(config).override(line_width=line_width).line_width
        if paths == ["-"]:
            name = stdin_filename or "-"
            text = sys.stdin.read()
            out = _formatted(text, name, width)
            if out is None:
                raise typer.Exit(2)
            if diff:
                sys.stdout.write(unified_diff(text, out, name))
            elif not check:
                sys.stdout.write(out)
            raise typer.Exit(1 if (check or diff) and out != text else 0)
        if "-" in paths:
            _usage("`-` (stdin) cannot be mixed with files")
        files, problems = expand_paths(paths)
        for p in problems:
            typer.echo(f"error: {p}", err=True)
        failed = bool(problems)
        changed: list[str] = []
        unwritten = 0
        for path in files:
            text, diags = read_source(path)
            if text is None:
                sys.stderr.write(render_text([FileResult(path, None, diags)], summary=False))
                failed = True
                continue
            out = _formatted(text, path, width)
            if out is None:
                failed = True
                continue
            if out == text:
                continue
            changed.append(path)
            if diff:
                sys.stdout.write(unified_diff(text, out, path))
            elif check:
                typer.echo(f"would reformat {path}")
            elif _write(path, out, text):
                typer.echo(f"reformatted {path}")
            else:
                changed.pop()
                unwritten += 1
                failed = True
        unchanged = len(files) - len(changed) - unwritten
        verb = "would be reformatted" if check or diff else "reformatted"
        summary = f"{len(changed)} file{'s' if len(changed) != 1 else ''} {verb}, {unchanged} left unchanged"
        if unwritten:
            summary += f", {unwritten} could not be written"
        typer.echo(summary, err=True)
        if failed:
            raise typer.Exit(2)
        raise typer.Exit(1 if (check or diff) and changed else 0)

    @app.command("explain")
    @_no_traceback
    def explain_command(
        file: str = typer.Argument(..., help="The rule file."),
        mode: Optional[list[str]] = typer.Option(None, "--mode", help="NAME=VALUE for a mode variable (repeat)."),
        fmt: str = typer.Option("text", "--format", help="Output format: text or json."),
        step: bool = typer.Option(False, "--step", help="Replay one transition of the file's `dynamics` (with --action, --input)."),
        action: Optional[list[str]] = typer.Option(None, "--action", help="With --step: NAME=VALUE for an action or param (repeat)."),
        inputs: Optional[list[str]] = typer.Option(None, "--input", help="With --step: NAME=VALUE (or NAME@J=VALUE) for an input (repeat)."),
    ) -> None:
        """Which rule decides this mode, why the earlier ones did not, and the allowed set."""
        from numerla_dsl import explain as explaining

        if fmt not in ("text", "json"):
            typer.echo(f"error: unknown format {fmt!r}; choose text or json", err=True)
            raise typer.Exit(2)
        if step:
            from numerla_dsl.verify import step as stepping

            code, out, err = stepping.run(file, mode or [], action or [], inputs or [], fmt)
        else:
            code, out, err = explaining.run(file, mode or [], fmt)
        if err:
            sys.stderr.write(err)
        if out:
            sys.stdout.write(out)
        raise typer.Exit(code)

    @app.command("compile")
    @_no_traceback
    def compile_command(
        file: str = typer.Argument(..., help="The rule file."),
        output: Optional[str] = typer.Option(None, "-o", "--output", help="Write the JSON here (atomically) instead of stdout; with --target c the folder for the .h/.c, with --target onnx the .onnx file."),
        target: str = typer.Option("json", "--target", help="json (the IR), c (C99 header and source) or onnx (a mask graph)."),
        prefix: Optional[str] = typer.Option(None, "--prefix", help="--target c: the C name prefix (default: the ruleset's name)."),
    ) -> None:
        """The compiled function as JSON (schema: numerla_dsl/schema/ruleset.schema.json), C99 or ONNX."""
        from numerla_dsl.atomic_write import atomic_write_text
        from numerla_dsl.frontend import check_with_safety, read_source
        from numerla_dsl.lint import FileResult
        from numerla_dsl.render import render_text

        text, diags = read_source(file)
        if text is None:
            sys.stderr.write(render_text([FileResult(file, None, diags)], summary=False))
            raise typer.Exit(2)
        ir, model, diags = check_with_safety(text, file)
        if ir is None:
            sys.stderr.write(render_text([FileResult(file, text, diags)]))
            raise typer.Exit(2 if any(d.code == "SSC000" for d in diags) else 1)
        if target != "json":
            from numerla_dsl.target.cli import compile_target

            raise typer.Exit(compile_target(ir, text, file, target, output, prefix))
        doc = ir.model_dump_json(indent=2) + "\n"
        if model is not None and not model.empty:  # the safety model rides along (schema: `safety_model`)
            import json

            doc = json.dumps({**json.loads(doc), "safety_model": json.loads(model.model_dump_json())}, indent=2) + "\n"
        if output:
            try:
                atomic_write_text(output, doc)
            except OSError as e:
                _usage(f"{output}: not written: {e.strerror or e}")
        else:
            sys.stdout.write(doc)

    @app.command("lsp")
    @_no_traceback
    def lsp_command() -> None:
        """Run the language server (LSP over stdio) for editors."""
        from numerla_dsl.extras import require

        require("numerla lsp", "pygls", "lsprotocol")
        from numerla_dsl.lsp.server import main

        main()

    @app.command("diff")
    @_no_traceback
    def diff_command(
        old: str = typer.Argument(..., help="The original rule file."),
        new: str = typer.Argument(..., help="The rewritten rule file."),
        fmt: str = typer.Option("text", "--format", help="Output format: text or json."),
        timeout: float = typer.Option(120.0, "--timeout", help="Solver time limit in seconds."),
    ) -> None:
        """Where two rule files allow different actions (a Z3 equivalence check), with witnesses.

        Every mode region where the decisions differ gets a witness; exit 0 equivalent, 1 they
        differ (or the check is undecided), 2 unusable input."""
        from numerla_dsl.frontend import check, read_source
        from numerla_dsl.lint import FileResult
        from numerla_dsl.render import render_text

        if fmt not in ("text", "json"):
            typer.echo(f"error: unknown format {fmt!r}; choose text or json", err=True)
            raise typer.Exit(2)
        irs = []
        for path in (old, new):
            text, diags = read_source(path)
            ir = None
            if text is not None:
                ir, diags = check(text, path)
            if ir is None:
                sys.stderr.write(render_text([FileResult(path, text, diags)]))
                typer.echo(f"error: {path} does not compile; nothing to compare", err=True)
                raise typer.Exit(2)
            irs.append(ir)
        from numerla_dsl.analysis.equivalence import Incomparable, diff, render_text as render_diff

        try:
            result = diff(irs[0], irs[1], timeout=timeout)
        except Incomparable as e:
            typer.echo(f"error: {e}", err=True)
            raise typer.Exit(2) from None
        if fmt == "json":
            from numerla_dsl import strict_json

            sys.stdout.write(strict_json.dumps({"old": old, "new": new, **result.to_dict()}, indent=2) + "\n")
        else:
            _print(render_diff(result, old, new))
        raise typer.Exit(0 if result.equivalent else 1)
