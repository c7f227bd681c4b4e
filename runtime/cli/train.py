"""`numerla train`: reproduce the shipped meta-policy from a seed (PPO over every mode and gap)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from runtime.envs import DEFAULT_ENV, EnvName


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train_command(
        env: EnvName = typer.Option(DEFAULT_ENV, "--env", help="Simulator: highway (highway-env) or sumo (Eclipse SUMO)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the whole run (envs, init, sampling)."),
        steps: int = typer.Option(200_000, "--steps", help="Environment steps in total (all tasks)."),
        out: Optional[Path] = typer.Option(None, "--out", help="Weights file (default: the shipped one of --env, runtime/data/[sumo/]meta_policy.pt)."),
        curve: Optional[Path] = typer.Option(None, "--curve", help="Learning-curve PNG (default: docs/figures/meta_policy_learning_curve[_sumo].png)."),
    ) -> None:
        """Train the meta-policy theta = argmax E_z J_z(theta) with PPO; writes the weights and a learning curve."""
        import json

        import torch
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        from runtime.cola.policy import NumpyPolicy, policy_fingerprint, save_policy
        from runtime.cola.ppo import PPOConfig, plot_learning_curve, train
        from runtime.envs import get_env

        console = Console()
        choice = get_env(env.value)
        if steps < 1:
            console.print("[red]--steps must be positive")
            raise typer.Exit(2)
        torch.set_num_threads(1)
        config = PPOConfig(total_steps=steps, env=env.value)
        target = out or choice.policy_path
        png = curve or choice.curve_path
        columns = (
            TextColumn("[bold]PPO"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[stats]}"),
            TimeElapsedColumn(), TimeRemainingColumn(),
        )  # fmt: skip
        with Progress(*columns, console=console) as progress:
            task = progress.add_task("train", total=steps, stats="")

            def on_update(done: int, stats: dict[str, float]) -> None:
                text = (
                    f"return {stats['mean_return']:+.2f}  collisions {stats['collision_rate']:.2f}  "
                    f"arrivals {stats['arrival_rate']:.2f}"
                )
                progress.update(task, completed=min(done, steps), stats=text)

            policy, log = train(config, seed=seed, progress=on_update)
        fingerprint = policy_fingerprint(NumpyPolicy.from_torch(policy))
        meta = {"seed": seed, "steps": steps, "config": {k: v for k, v in vars(config).items()}, "log": log.as_dict()}
        save_policy(policy, target, json.loads(json.dumps(meta, default=list)))
        plot_learning_curve(log, png, title=f"meta-policy training on {choice.label} (PPO, seed {seed}, {steps} steps)")
        console.print(f"weights -> {target} (policy {fingerprint}, {log.elapsed_s:.0f} s)")
        console.print(f"learning curve -> {png}")
        if target == choice.policy_path:
            console.print(f"[yellow]the shipped D_z belongs to the old policy: run `numerla collect --env {env.value}` next")
