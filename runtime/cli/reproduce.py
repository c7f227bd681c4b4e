"""`numerla reproduce`: the paper's experiment, the project's main job."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from runtime.envs import DEFAULT_ENV, EnvName


def _split(text: str | None, allowed: tuple, cast=str) -> tuple:
    if not text:
        return allowed
    items = tuple(cast(x.strip()) for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in allowed]
    if bad:
        raise typer.BadParameter(f"unknown {bad}; choose from {', '.join(map(str, allowed))}")
    return items


def register(app: typer.Typer) -> None:
    @app.command("reproduce")
    def reproduce_command(
        episodes: Optional[int] = typer.Option(None, "--episodes", min=1, help="Episodes per task and method [default: 1000]."),
        quick: bool = typer.Option(False, "--quick", help="A first look: 30 episodes per task and method (about 30 s on 2 cores)."),
        tasks: Optional[str] = typer.Option(None, "--tasks", help="Comma-separated gaps, from 15,25,35."),
        scenarios: Optional[str] = typer.Option(None, "--scenarios", help="Comma-separated, from well_behaved,jaywalking."),
        methods: Optional[str] = typer.Option(None, "--methods", help="Comma-separated, from rl,rules_only,rl_rules,cola_paper,cola,numerla."),
        workers: Optional[str] = typer.Option(None, "--workers", help="N processes (default: every core), or 'ray' / 'ray:ADDRESS'."),
        env: EnvName = typer.Option(DEFAULT_ENV, "--env", help="Simulator: highway (highway-env) or sumo (Eclipse SUMO)."),
        seed: int = typer.Option(0, "--seed", help="Run seed: the same seed gives the same episodes."),
        out: Optional[Path] = typer.Option(None, "--out", help="Output folder [default: runs/seed<S>-<time>]."),
        rules: Optional[Path] = typer.Option(None, "--rules", help="Rule file for NUMERLA [default: rules/crosswalk.ssc]."),
    ) -> None:
        """RL vs COLA vs NUMERLA on the crosswalk: tables, figures, results.json and CSV."""
        from runtime.experiment.backends import parse_workers
        from runtime.experiment.plan import METHODS, SCENARIOS, TASKS, Plan
        from runtime.experiment.reproduce import QUICK_EPISODES, default_out_dir, reproduce

        if episodes is None:
            episodes = QUICK_EPISODES if quick else 1000
        try:
            backend = parse_workers(workers)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--workers") from None
        if rules is not None and not rules.is_file():
            raise typer.BadParameter(f"no such rule file: {rules}", param_hint="--rules")
        plan = Plan(
            seed=seed,
            episodes=episodes,
            scenarios=_split(scenarios, SCENARIOS),
            tasks=_split(tasks, TASKS, int),
            methods=_split(methods, METHODS),
            env=env.value,
        )
        reproduce(plan, backend, out or default_out_dir(seed), str(rules) if rules else None)
