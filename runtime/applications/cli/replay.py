"""`numerla replay LOG RULES`: re-decide a recorded audit log with a rule file.

Exit codes: 0 no disagreement, 1 disagreements found, 2 bad input (an unreadable log or rule
file, a rule file with errors, malformed log lines, each reported with its number, or a log of
another ruleset or variable set, unless `--force`).
"""

from __future__ import annotations

import json
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    @app.command("replay")
    def replay_command(
        log: Path = typer.Argument(..., help="An audit log (JSONL) written by the runtime monitor."),
        rules: Path = typer.Argument(..., help="The rule file to re-decide the log with."),
        fmt: str = typer.Option("text", "--format", help="Output format: text or json."),
        limit: int = typer.Option(50, "--limit", help="Show at most this many disagreements in the table."),
        force: bool = typer.Option(False, "--force", help="Replay a log of another ruleset or variable set anyway."),
    ) -> None:
        """Re-decide every logged mode with RULES; report every disagreement with the log."""
        from rich.console import Console

        import sys

        # a table wider than the default 80 columns when piped (CI logs, files)
        console = Console(highlight=False, width=None if sys.stdout.isatty() else 160)
        err = Console(stderr=True, highlight=False, soft_wrap=True)
        if fmt not in ("text", "json"):
            err.print(f"error: unknown format {fmt!r}; choose text or json", markup=False)
            raise typer.Exit(2)
        ruleset = _load_rules(rules, err)
        if ruleset is None:
            raise typer.Exit(2)
        if not log.is_file():
            err.print(f"error: cannot read audit log {log}: no such file", markup=False)
            raise typer.Exit(2)
        from runtime.embedding.replay import ReplayMismatch, replay

        try:
            report = replay(log, ruleset, force=force)
        except ReplayMismatch as exc:
            err.print(f"error: {exc}", markup=False)
            raise typer.Exit(2)
        except OSError as exc:
            err.print(f"error: cannot read audit log {log}: {exc.strerror or exc}", markup=False)
            raise typer.Exit(2)
        if fmt == "json":
            from numerla_dsl import strict_json

            typer.echo(strict_json.dumps(_as_json(report, log), indent=2))
        else:
            _print_text(console, err, report, log, limit)
        raise typer.Exit(report.exit_code)


def _load_rules(path: Path, err) -> object | None:  # noqa: ANN001
    import numerla_dsl

    try:
        return numerla_dsl.load(path)
    except numerla_dsl.RulesetError as exc:
        for d in exc.diagnostics:
            err.print(f"{d.path or path}:{d.line}:{d.column}: {d.code} {d.message}", markup=False)
        return None
    except OSError as exc:
        err.print(f"error: cannot read rule file {path}: {exc.strerror or exc}", markup=False)
        return None


def _as_json(report, log: Path) -> dict:  # noqa: ANN001
    from dataclasses import asdict

    return {
        "log": str(log),
        "events": report.events,
        "compared": report.compared,
        "skipped": report.skipped,
        "disagreements": [asdict(d) for d in report.disagreements],
        "errors": [asdict(e) for e in report.errors],
    }


def _short(value: object, width: int = 60) -> str:
    text = json.dumps(value, separators=(",", ":"), default=repr) if not isinstance(value, str) else value
    return text if len(text) <= width else text[: width - 1] + "…"


def _print_text(console, err, report, log: Path, limit: int) -> None:  # noqa: ANN001
    from rich.table import Table

    for e in report.errors:
        err.print(f"{log}:{e.line}: error: {e.message}", markup=False)
    if report.disagreements:
        table = Table(title=f"{len(report.disagreements)} disagreement(s) in {log}")
        for col in ("line", "step", "what", "logged", "now", "applied still allowed", "mode"):
            table.add_column(col)
        for d in report.disagreements[: max(limit, 0)]:
            table.add_row(
                str(d.line),
                "" if d.step is None else str(d.step),
                d.what,
                f"{d.logged_rule or d.logged_source}: {_short(d.logged_allowed, 40)}",
                f"{d.new_rule or d.new_source}: {_short(d.new_allowed, 40)}",
                {True: "yes", False: "NO", None: ""}[d.applied_still_allowed],
                _short(d.mode),
            )
        console.print(table)
        if len(report.disagreements) > limit:
            console.print(f"... and {len(report.disagreements) - limit} more (raise --limit)", markup=False)
    console.print(
        f"{report.compared} decision(s) compared, {len(report.disagreements)} disagreement(s), "
        f"{report.skipped} skipped (no mode), {len(report.errors)} bad line(s)",
        markup=False,
    )
