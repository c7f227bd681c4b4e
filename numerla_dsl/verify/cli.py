"""`numerla verify FILE`: prove the rules keep the declared dynamics out of the hazard.

Exit codes: 0 proved, 1 counterexample or unknown (or the file has errors), 2 usage error or an
unreadable file. Output formats: text (diagnostics with snippets, the verdict, the trace), json,
sarif (the diagnostics, like `numerla lint`).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import typer

FORMATS = ("text", "json", "sarif")


def run(path: str, horizon: int, k: int, timeout: float, fmt: str, onward: int = 0, falsify: int = 200,
        seed: int = 0) -> tuple[int, str, str]:
    """(exit code, stdout, stderr)."""
    from numerla_dsl.frontend import check_with_safety, read_source
    from numerla_dsl.lint import FileResult
    from numerla_dsl.render import diagnostic_json, render_sarif, render_text
    from numerla_dsl.verify.pipeline import VerifyOptions, verify

    text, diags = read_source(path)
    if text is None:
        return 2, "", render_text([FileResult(path, None, diags)], summary=False)
    ruleset, model, diags = check_with_safety(text, path)
    if ruleset is None:
        return (2 if any(d.code == "SSC000" for d in diags) else 1), "", render_text([FileResult(path, text, diags)])
    result = verify(ruleset, model, path, VerifyOptions(horizon=horizon, k=k, timeout=timeout, onward=onward,
                                                                   falsify=falsify, seed=seed))
    if result.method == "incomplete model":
        return 2, "", render_text([FileResult(path, text, result.diagnostics)], summary=False)
    code = 0 if result.verdict == "proved" else 1
    file_result = FileResult(path, text, result.diagnostics)
    if fmt == "sarif":
        return code, render_sarif([file_result]), ""
    if fmt == "json":
        doc: dict[str, Any] = {
            "file": path,
            "verdict": result.verdict,
            "method": result.method,
            "bmc_depth": result.depth,
            "seconds": round(result.seconds, 3),
            "solver_checks": result.checks,
            "diagnostics": [diagnostic_json(d) | {"notes": list(d.notes)} for d in result.diagnostics],
            "trace": result.trace.to_json() if result.trace is not None else None,
        }
        return code, json.dumps(doc, indent=2) + "\n", ""
    out = render_text([file_result], summary=False) if result.diagnostics else ""
    out += f"{path}: {result.verdict} ({result.method}; {result.checks} solver checks, {result.seconds:.2f} s)\n"
    return code, out, ""


def register(app: typer.Typer) -> None:
    from numerla_dsl.cli import _no_traceback, _print

    @app.command("verify")
    @_no_traceback
    def verify_command(
        file: str = typer.Argument(..., help="The rule file, with `dynamics`, `init` and `hazard` (or `safe`)."),
        horizon: int = typer.Option(30, "--horizon", help="Bounded model checking depth, in decision steps."),
        k: int = typer.Option(10, "--k", help="The largest k tried by k-induction."),
        timeout: float = typer.Option(60.0, "--timeout", help="Solver time limit for the file, in seconds."),
        fmt: str = typer.Option("text", "--format", help="Output format: text, json or sarif."),
        onward: int = typer.Option(0, "--onward", help="Search this many steps on from an SSC109 counterexample for the hazard (SSC117)."),
        falsify: int = typer.Option(200, "--falsify", help="Random runs of the model from `init` before bounded model checking (0: none)."),
        seed: int = typer.Option(0, "--seed", help="The falsification's random seed."),
    ) -> None:
        """Prove that the rules keep the declared dynamics out of the hazard (or give a counterexample)."""
        if fmt not in FORMATS:
            typer.echo(f"error: unknown format {fmt!r}; choose one of {', '.join(FORMATS)}", err=True)
            raise typer.Exit(2)
        if horizon < 0 or k < 1 or onward < 0 or falsify < 0 or not timeout > 0:
            typer.echo("error: --horizon, --onward and --falsify must be >= 0, --k >= 1 and --timeout a positive number of seconds", err=True)
            raise typer.Exit(2)
        code, out, err = run(file, horizon, k, timeout, fmt, onward, falsify, seed)
        if err:
            sys.stderr.write(err)
        if out:
            (_print if fmt == "text" else sys.stdout.write)(out)
        raise typer.Exit(code)
