"""`numerla conform FILE --env ID --steps N`: check the rule file's `dynamics` against the simulator.

Exit codes: 0 every observed transition lies inside the declared dynamics, 1 violations (each one
listed with its policy, seed and step), 2 usage error or a rule file with errors / without a
`dynamics` block.
"""

from __future__ import annotations

import json
import sys
from typing import Optional

import typer


def _seeds(text: str) -> list[int]:
    """`0-9`, `1,5,7` or `3`."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part[1:]:
            lo, hi = part.split("-", 1)
            out.extend(range(int(lo), int(hi) + 1))
        elif part:
            out.append(int(part))
    if not out:
        raise ValueError("no seeds")
    return out


def register(app: typer.Typer) -> None:
    @app.command("conform")
    def conform_command(
        file: str = typer.Argument(..., help="The rule file with a `dynamics` block."),
        env: str = typer.Option("numerla/Crosswalk-v0", "--env", help="The gymnasium id of the environment."),
        steps: int = typer.Option(10000, "--steps", help="Transitions to check."),
        seeds: str = typer.Option("0-9", "--seeds", help="Seeds: `0-9`, `1,5,7`."),
        policy: Optional[list[str]] = typer.Option(None, "--policy", help="random and/or full-throttle (repeat; default both)."),
        tolerance: float = typer.Option(1e-9, "--tolerance", help="Absolute tolerance on real values (float64 rounding)."),
        fmt: str = typer.Option("text", "--format", help="Output format: text or json."),
        output: Optional[str] = typer.Option(None, "-o", "--output", help="Also write the JSON report here (atomically)."),
        limit: int = typer.Option(20, "--limit", help="Show at most this many violations in the text output."),
    ) -> None:
        """Drive the environment and check every observed transition against the declared dynamics."""
        from numerla_dsl.diagnostics import RulesetError

        if fmt not in ("text", "json"):
            typer.echo(f"error: unknown format {fmt!r}; choose text or json", err=True)
            raise typer.Exit(2)
        policies = policy or ["random", "full-throttle"]
        from runtime.applications.conform import POLICIES, conform

        unknown = [p for p in policies if p not in POLICIES]
        if unknown or steps < 1 or not tolerance >= 0:
            typer.echo(f"error: policies are {', '.join(POLICIES)}; --steps >= 1; --tolerance >= 0", err=True)
            raise typer.Exit(2)
        try:
            seed_list = _seeds(seeds)
        except ValueError:
            typer.echo(f"error: bad --seeds {seeds!r}; write 0-9 or 1,5,7", err=True)
            raise typer.Exit(2)
        from rich.progress import Progress

        try:
            with Progress(transient=True, disable=not sys.stderr.isatty()) as bar:
                task = bar.add_task("checking transitions", total=steps)
                report = conform(file, env, steps, seed_list, policies, tolerance,
                                 progress=lambda n: bar.update(task, completed=n))
        except RulesetError as e:
            from numerla_dsl.frontend import read_source
            from numerla_dsl.lint import FileResult
            from numerla_dsl.render import render_text

            text, _ = read_source(file)
            sys.stderr.write(render_text([FileResult(file, text, e.diagnostics)]))
            raise typer.Exit(2)
        except ValueError as e:
            typer.echo(f"error: {e}", err=True)
            raise typer.Exit(2)
        doc = report.to_json() | {"file": file}
        if output:
            from numerla_dsl.atomic_write import atomic_write_text

            atomic_write_text(output, json.dumps(doc, indent=2) + "\n")
        if fmt == "json":
            sys.stdout.write(json.dumps(doc, indent=2) + "\n")
        else:
            per = ", ".join(f"{k} {v}" for k, v in report.per_policy.items())
            typer.echo(f"{file} against {env}: {report.transitions} transitions ({per}), {report.episodes} episodes, "
                       f"{report.collisions} collisions; {len(report.violations)} violations")
            for v in report.violations[:limit]:
                typer.echo(f"  {v.policy} seed {v.seed} step {v.step}: {v.mode} --{v.action}--> {v.next_mode}; "
                           f"unexplained: {', '.join(v.unexplained)}")
            if len(report.violations) > limit:
                typer.echo(f"  ... and {len(report.violations) - limit} more (--format json lists all)")
        raise typer.Exit(1 if report.violations else 0)
