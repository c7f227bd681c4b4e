"""The rule-language commands of `numerla`: lint, fmt, explain, compile.

Exit codes (the contract): 0 clean, 1 errors (or warnings with --strict), 2 usage error,
unreadable file or internal failure. No input produces a traceback.
"""

from __future__ import annotations

import sys
from typing import Optional

import typer


def _print(text: str) -> None:
    if sys.stdout.isatty():
        from rich.console import Console

        from numerla_dsl.render import colorize

        Console(highlight=False, soft_wrap=True).print(colorize(text), end="")
    else:
        sys.stdout.write(text)


def register(app: typer.Typer) -> None:
    @app.command("lint")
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
