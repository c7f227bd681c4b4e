"""The `numerla` command line: a lazy registry of commands.

Each command lives in a module with `register(app)`. `COMMANDS` maps a command's name to that
module and to the one line `numerla --help` shows, so that starting the CLI imports typer and
nothing else: the named command's module is imported only when that command runs (or prints its
own help). This is click's documented "lazy group" (`list_commands` / `get_command` on a group
class), used through typer's `cls=`. `numerla lint` therefore never imports gymnasium or torch.

A command whose extra is not installed (`numerla train` without torch) ends with one line naming
the `pip install` to run, never an ImportError traceback (numerla_dsl/extras.py).

Adding a command: write its module with `register(app)`, add one line to `COMMANDS` (the test
tests/runtime/applications/cli/test_registry.py checks that every registered command is listed, with its help).
"""

from __future__ import annotations

import importlib
import sys
from typing import Any, Optional

import typer
from typer.core import TyperGroup

# name -> (module that registers it, the line `numerla --help` shows: the command's docstring's first line)
COMMANDS: dict[str, tuple[str, str]] = {
    "lint": ("numerla_dsl.cli", "Parse, type-check and analyse rule files."),
    "fmt": ("numerla_dsl.cli", "Rewrite rule files in canonical form (atomically)."),
    "explain": ("numerla_dsl.cli", "Which rule decides this mode, why the earlier ones did not, and the allowed set."),
    "compile": ("numerla_dsl.cli", "The compiled function as JSON (schema: numerla_dsl/schema/ruleset.schema.json), C99 or ONNX."),
    "verify": ("numerla_dsl.verify.cli", "Prove that the rules keep the declared dynamics out of the hazard (or give a counterexample)."),
    "lsp": ("numerla_dsl.cli", "Run the language server (LSP over stdio) for editors."),
    "diff": ("numerla_dsl.cli", "Where two rule files allow different actions (a Z3 equivalence check), with witnesses."),
    "conform": ("runtime.applications.cli.conform", "Drive the environment and check every observed transition against the declared dynamics."),
    "bench": ("runtime.applications.cli.bench", "Measure the hot paths; print each figure with the ratio to its in-run baseline."),
    "reproduce": ("runtime.applications.cli.reproduce", "RL, the ablations, COLA and NUMERLA on the crosswalk: tables, figures, results.json and CSV."),
    "train": ("runtime.applications.cli.train", "Train the meta-policy theta = argmax E_z J_z(theta) with PPO; writes the weights and a learning curve (PNG, CSV)."),
    "collect": ("runtime.applications.cli.collect", "Run the meta-policy on every known mode and gap and store D_z with behaviour log-probabilities."),
    "replay": ("runtime.applications.cli.replay", "Re-decide every logged mode with RULES; report every disagreement with the log."),
    "synthesize": ("runtime.applications.cli.synthesize", "Synthesise, verify and (with --write) write a rule for a novel pedestrian mode."),
}

HELP = "Symbolic safety constraints, a runtime shield, COLA and SSCA for self-driving agents."


def _module_commands(module_name: str, only: str | None = None) -> dict[str, Any]:
    """Every command that `module_name` registers, as click commands (imports the module); with
    `only`, just that one (and any registered without an explicit name): building the click
    command of each of `numerla_dsl.cli`'s six is 3 ms of `numerla lint`'s start-up."""
    module = importlib.import_module(module_name)
    sub = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    module.register(sub)
    if only is not None:
        sub.registered_commands = [c for c in sub.registered_commands if c.name in (None, only)]
    group = typer.main.get_group(sub)
    return dict(group.commands)


class LazyGroup(TyperGroup):
    """The root group: lists `COMMANDS` from the table, imports a command's module on use."""

    def list_commands(self, ctx: Any) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        entry = COMMANDS.get(cmd_name)
        if entry is None:
            return None
        return _module_commands(entry[0], only=cmd_name).get(cmd_name)

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        # From the table, so that `numerla --help` imports no command module.
        with formatter.section("Commands"):
            formatter.write_dl([(name, short) for name, (_, short) in COMMANDS.items()])


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import PackageNotFoundError, version

        try:
            typer.echo(f"numerla {version('numerla')}")
        except PackageNotFoundError:  # a source tree that was never installed
            typer.echo("numerla (not installed)")
        raise typer.Exit(0)


# rich_markup_mode=None: the root help is click's plain layout (our `format_commands`); each
# command's own help is still typer's rich one.
app = typer.Typer(
    name="numerla",
    help=HELP,
    cls=LazyGroup,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


@app.callback()
def _root(
    version: Optional[bool] = typer.Option(
        None, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Symbolic safety constraints, a runtime shield, COLA and SSCA for self-driving agents."""


# Commands that end once their output is written: what their front end and analyses build lives
# until exit, so the collector freezes it instead of rescanning it (numerla_dsl/gc_pause.py; not
# `lsp`, which lives long). Set here, at the process's entry, not in the command: a test that
# invokes a command in its own process must not be frozen.
ONE_SHOT = frozenset(("lint", "fmt", "explain", "compile", "diff", "verify"))


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] in ONE_SHOT:
        from numerla_dsl import gc_pause

        gc_pause.one_shot()
    try:
        app()
    except ModuleNotFoundError as e:
        from numerla_dsl.extras import missing_extra

        message = missing_extra(e)
        if message is None:
            raise
        command = next((a for a in sys.argv[1:] if a in COMMANDS), None)
        typer.echo(f"error: {'numerla ' + command + ': ' if command else ''}{message}", err=True)
        sys.exit(2)
