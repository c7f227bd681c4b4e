"""The `numerla` command line.

Each command lives in its own module and adds itself with `register(app)`; heavy imports (torch,
highway-env, z3) stay inside the command bodies so that `numerla lint` starts fast.
"""

from __future__ import annotations

import typer

from numerla_dsl import cli as dsl_cli
from numerla_dsl.verify import cli as verify_cli
from runtime.cli import bench, collect, conform, replay, reproduce, synthesize, train

app = typer.Typer(
    name="numerla",
    help="Symbolic safety constraints, a runtime shield, COLA and SSCA for self-driving agents.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

for module in (dsl_cli, verify_cli, conform, bench, reproduce, train, collect, replay, synthesize):
    module.register(app)


def main() -> None:
    app()
