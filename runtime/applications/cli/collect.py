"""`numerla collect`: rebuild D_z, the meta-policy's offline transitions per known mode."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from runtime.scenarios.envs import DEFAULT_ENV, EnvName


def register(app: typer.Typer) -> None:
    @app.command("collect")
    def collect_command(
        env: EnvName = typer.Option(DEFAULT_ENV, "--env", help="Simulator: highway (highway-env) or sumo (Eclipse SUMO)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the collection."),
        episodes: int = typer.Option(100, "--episodes", help="Episodes per task (mode x gap)."),
        policy: Optional[Path] = typer.Option(None, "--policy", help="Meta-policy weights (default: the shipped one for --env)."),
        out: Optional[Path] = typer.Option(None, "--out", help="Output .npz (default: the shipped D_z of --env, runtime/data/[sumo/]offline_data.npz)."),
        exploration: float = typer.Option(
            0.0, "--exploration", help="Per-episode tilt of the policy towards braking or throttle, beta ~ U(-x, x) (0: the meta-policy as is)."
        ),
        brake_hold: float = typer.Option(
            0.08, "--brake-hold", help="Per-step chance, within 25 m of the crossing, of holding full braking for 5-15 steps (0: the meta-policy as is)."
        ),
    ) -> None:
        """Run the meta-policy on every known mode and gap and store D_z with behaviour log-probabilities."""
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        from runtime.learning.cola.offline_data import collect
        from runtime.learning.cola.policy import NumpyPolicy
        from runtime.scenarios.envs import get_env

        console = Console()
        choice = get_env(env.value)
        if episodes < 1:
            console.print("[red]--episodes must be positive")
            raise typer.Exit(2)
        if exploration < 0:
            console.print("[red]--exploration must be >= 0")
            raise typer.Exit(2)
        if not 0 <= brake_hold <= 1:
            console.print("[red]--brake-hold must be in [0, 1]")
            raise typer.Exit(2)
        try:
            pol = NumpyPolicy.load(policy or choice.policy_path)
        except FileNotFoundError as exc:
            console.print(f"[red]{exc}")
            raise typer.Exit(2)
        tasks = choice.tasks()
        total = episodes * len(tasks.tasks())
        with Progress(TextColumn("[bold]D_z"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console) as progress:
            task = progress.add_task("collect", total=total)
            data = collect(
                pol, tasks, episodes, seed=seed, exploration=exploration, brake_hold=brake_hold,
                progress=lambda n: progress.update(task, completed=n),
            )  # fmt: skip
        target = out or choice.data_path
        data.save(target)
        size = target.stat().st_size / 1e6
        console.print(
            f"D_z -> {target}: {len(data)} transitions over modes {', '.join(data.modes)} ({size:.1f} MB)"
        )
