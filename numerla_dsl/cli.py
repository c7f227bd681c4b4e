"""The rule-language commands of `numerla`: lint, fmt, explain, compile."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    @app.command("lint")
    def lint_command(paths: list[str] = typer.Argument(..., help="Rule files or folders.")) -> None:
        """Parse, type-check and analyse rule files."""
        typer.echo("lint: not implemented yet", err=True)
        raise typer.Exit(2)
