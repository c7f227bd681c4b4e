"""`numerla bench`: every performance figure next to a baseline measured in the same run."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def register(app: typer.Typer) -> None:
    @app.command("bench")
    def bench_command(
        only: Optional[list[str]] = typer.Option(
            None, "--only", help="Run only these groups (dsl, analysis, env, overhead, cola, sumo, verify, codegen, startup, lint-cli)."
        ),
        json_path: Optional[Path] = typer.Option(None, "--json", help="Also write the figures as JSON."),
        quick: bool = typer.Option(False, "--quick", help="Fewer repetitions, for a smoke run."),
    ) -> None:
        """Measure the hot paths; print each figure with the ratio to its in-run baseline."""
        from runtime.applications.bench import run_groups

        code = run_groups(only or None, json_path, quick)
        raise typer.Exit(code)
