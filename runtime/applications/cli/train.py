"""`numerla train`: reproduce the shipped meta-policy from a seed (PPO over every mode and gap)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from runtime.scenarios.envs import DEFAULT_ENV, EnvName


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train_command(
        env: EnvName = typer.Option(DEFAULT_ENV, "--env", help="Simulator: highway (highway-env) or sumo (Eclipse SUMO)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the whole run (envs, init, sampling)."),
        steps: int = typer.Option(500_000, "--steps", help="Environment steps in total (all tasks)."),
        eval_every: int = typer.Option(100_000, "--eval-every", min=0, help="Steps between evaluations of the sampled policy against full throttle (0: none)."),
        out: Optional[Path] = typer.Option(None, "--out", help="Weights file (default: the shipped one of --env, runtime/data/[sumo/]meta_policy.pt)."),
        curve: Optional[Path] = typer.Option(None, "--curve", help="Learning-curve PNG (default: docs/figures/meta_policy_learning_curve[_sumo].png)."),
    ) -> None:
        """Train the meta-policy theta = argmax E_z J_z(theta) with PPO; writes the weights and a learning curve (PNG, CSV)."""
        import json

        import torch
        from rich.console import Console
        from rich.table import Table
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        from runtime.learning.cola.policy import NumpyPolicy, policy_fingerprint, save_policy
        from numerla_dsl.atomic_write import atomic_write_text
        from runtime.learning.cola.ppo import PPOConfig, curve_csv, plot_learning_curve, train
        from runtime.scenarios.envs import get_env

        console = Console()
        choice = get_env(env.value)
        if steps < 1:
            console.print("[red]--steps must be positive")
            raise typer.Exit(2)
        torch.set_num_threads(1)
        config = PPOConfig(total_steps=steps, eval_every=eval_every)
        tasks = choice.tasks()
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

            policy, log = train(tasks, config, seed=seed, progress=on_update)
        fingerprint = policy_fingerprint(NumpyPolicy.from_torch(policy))
        meta = {"seed": seed, "steps": steps, "config": {k: v for k, v in vars(config).items()},
                "tasks": {"env": tasks.name, "behaviours": tasks.behaviours, "gaps": tasks.gaps}, "log": log.as_dict()}
        save_policy(policy, target, json.loads(json.dumps(meta, default=list)))
        plot_learning_curve(log, png, title=f"meta-policy training on {choice.label} (PPO, seed {seed}, {steps} steps)")
        console.print(f"weights -> {target} (policy {fingerprint}, {log.elapsed_s:.0f} s)")
        atomic_write_text(png.with_suffix(".csv"), curve_csv(log))
        console.print(f"learning curve -> {png} and {png.with_suffix('.csv')}")
        if log.eval_steps:
            table = Table(title=f"final policy (sampled) against full throttle, {config.eval_episodes} episodes per task")
            for name in ("task", "collisions: policy", "full throttle", "reward: policy", "full throttle"):
                table.add_column(name, no_wrap=True)
            for task, rate in log.eval_collision_rate[-1].items():
                full = log.full_throttle[task]
                table.add_row(task, f"{rate:.2f}", f"{full['collision_rate']:.2f}",
                              f"{log.eval_mean_reward[-1][task]:.2f}", f"{full['mean_reward']:.2f}")  # fmt: skip
            console.print(table)
        if target == choice.policy_path:
            console.print(f"[yellow]the shipped D_z belongs to the old policy: run `numerla collect --env {env.value}` next")
