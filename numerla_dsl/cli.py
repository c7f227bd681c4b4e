"""The rule-language commands of `numerla`: lint, fmt, explain, compile.

Exit codes (the contract): 0 clean, 1 errors (or warnings with --strict), 2 usage error,
unreadable file or internal failure. No input produces a traceback.
"""

from __future__ import annotations

import functools
import sys
from typing import Any, Callable, Optional

import typer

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


def register(app: typer.Typer) -> None:
    @app.command("lint")
    @_no_traceback
    def lint_command(
        paths: Optional[list[str]] = typer.Argument(None, help="Rule files or folders (every .ssc under a folder)."),
        fmt: str = typer.Option("text", "--format", help="Output format: text, json, sarif or github."),
        strict: bool = typer.Option(False, "--strict", help="Warnings count as errors."),
        timeout: float = typer.Option(10.0, "--timeout", help="Solver time limit per file, in seconds."),
        explain: Optional[str] = typer.Option(None, "--explain", help="Print the documentation of a code and exit."),
    ) -> None:
        """Parse, type-check and analyse rule files."""
        from numerla_dsl.codes import CODES
        from numerla_dsl.lint import LintOptions, exit_code, expand_paths, lint_paths
        from numerla_dsl.render import FORMATS, render

        if explain is not None:
            entry = CODES.get(explain.strip().upper())
            if entry is None:
                typer.echo(f"error: unknown code {explain!r}; codes are {', '.join(CODES)}", err=True)
                raise typer.Exit(2)
            typer.echo(f"{entry.code} [{entry.severity}] {entry.title}\n")
            typer.echo(entry.doc.strip() or "(no documentation yet)")
            raise typer.Exit(0)
        if fmt not in FORMATS:
            typer.echo(f"error: unknown format {fmt!r}; choose one of {', '.join(FORMATS)}", err=True)
            raise typer.Exit(2)
        if not paths:
            typer.echo("error: give at least one rule file or folder", err=True)
            raise typer.Exit(2)
        if not timeout > 0:
            typer.echo("error: --timeout must be a positive number of seconds", err=True)
            raise typer.Exit(2)
        files, problems = expand_paths(paths)
        for p in problems:
            typer.echo(f"error: {p}", err=True)
        results = lint_paths(files, LintOptions(timeout=timeout, strict=strict))
        out = render(results, fmt)
        if fmt == "text":
            _print(out)
        else:
            sys.stdout.write(out)
        raise typer.Exit(exit_code(results, strict, len(problems)))

    @app.command("fmt")
    @_no_traceback
    def fmt_command(
        paths: Optional[list[str]] = typer.Argument(None, help="Rule files or folders (every .ssc under a folder)."),
        check: bool = typer.Option(False, "--check", help="Only report files that would change (exit 1 if any)."),
    ) -> None:
        """Rewrite rule files in canonical form (atomically)."""
        from numerla_dsl.atomic_write import atomic_write_text
        from numerla_dsl.formatter import FormatError, format_text
        from numerla_dsl.frontend import read_source
        from numerla_dsl.lint import FileResult, expand_paths
        from numerla_dsl.render import render_text

        if not paths:
            typer.echo("error: give at least one rule file or folder", err=True)
            raise typer.Exit(2)
        files, problems = expand_paths(paths)
        for p in problems:
            typer.echo(f"error: {p}", err=True)
        failed = bool(problems)
        changed: list[str] = []
        for path in files:
            text, diags = read_source(path)
            if text is None:
                sys.stderr.write(render_text([FileResult(path, None, diags)], summary=False))
                failed = True
                continue
            try:
                out = format_text(text, path)
            except FormatError as e:
                if e.diagnostics:
                    sys.stderr.write(render_text([FileResult(path, text, e.diagnostics)], summary=False))
                typer.echo(f"error: {path}: {e}", err=True)
                failed = True
                continue
            if out == text:
                continue
            changed.append(path)
            if check:
                typer.echo(f"would reformat {path}")
            else:
                atomic_write_text(path, out)
                typer.echo(f"reformatted {path}")
        unchanged = len(files) - len(changed)
        verb = "would be reformatted" if check else "reformatted"
        typer.echo(f"{len(changed)} file{'s' if len(changed) != 1 else ''} {verb}, {unchanged} left unchanged", err=True)
        if failed:
            raise typer.Exit(2)
        raise typer.Exit(1 if check and changed else 0)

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
        from numerla_dsl.frontend import check, read_source
        from numerla_dsl.lint import FileResult
        from numerla_dsl.render import render_text

        text, diags = read_source(file)
        if text is None:
            sys.stderr.write(render_text([FileResult(file, None, diags)], summary=False))
            raise typer.Exit(2)
        ir, diags = check(text, file)
        if ir is None:
            sys.stderr.write(render_text([FileResult(file, text, diags)]))
            raise typer.Exit(2 if any(d.code == "SSC000" for d in diags) else 1)
        if target != "json":
            from numerla_dsl.target.cli import compile_target

            raise typer.Exit(compile_target(ir, text, file, target, output, prefix))
        doc = ir.model_dump_json(indent=2) + "\n"
        if output:
            atomic_write_text(output, doc)
        else:
            sys.stdout.write(doc)
