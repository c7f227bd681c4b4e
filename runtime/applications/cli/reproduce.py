"""`numerla reproduce`: the paper's experiment, the project's main job."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from runtime.scenarios.envs import DEFAULT_ENV, EnvName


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
        episodes: Optional[int] = typer.Option(None, "--episodes", min=1, help="Episodes per task and method [default: 200]."),
        quick: bool = typer.Option(False, "--quick", help="A first look: 30 episodes per task and method (2,160 episodes; about 220 CPU-s, 2 min on 2 idle cores)."),
        tasks: Optional[str] = typer.Option(None, "--tasks", help="Comma-separated gaps, from 15,25,35."),
        scenarios: Optional[str] = typer.Option(None, "--scenarios", help="Stationary scenarios, comma-separated, from well_behaved,jaywalking [default: both, or none with --mode-chain]."),
        mode_chain: Optional[list[str]] = typer.Option(
            None, "--mode-chain",
            help="Non-stationary scenario (repeatable): a preset (switch_from_wb, switch_from_jw) or a matrix 'a,b;c,d[@initial]' over well_behaved,jaywalking [default: both presets, unless --scenarios is given].",
        ),  # fmt: skip
        noise: Optional[str] = typer.Option(
            None, "--noise",
            help="Sensor noise 'DIST,SPEED,DROPOUT': uniform within ±DIST m and ±SPEED m/s, pedestrian track lost with probability DROPOUT per step (e.g. 0.3,0.2,0.05).",
        ),  # fmt: skip
        policy: Optional[Path] = typer.Option(None, "--policy", help="Meta-policy file [default: the env's shipped one]."),
        data: Optional[Path] = typer.Option(None, "--data", help="D_z file, collected by that policy [default: the env's shipped one]."),
        methods: Optional[str] = typer.Option(None, "--methods", help="Comma-separated, from rl,rules_only,rl_rules,cola_paper,cola,numerla."),
        workers: Optional[str] = typer.Option(None, "--workers", help="N processes (default: every core), or 'ray' / 'ray:ADDRESS'."),
        env: EnvName = typer.Option(DEFAULT_ENV, "--env", help="Simulator: highway (highway-env) or sumo (Eclipse SUMO)."),
        seed: int = typer.Option(0, "--seed", help="Run seed: the same seed gives the same episodes."),
        out: Optional[Path] = typer.Option(None, "--out", help="Output folder [default: runs/seed<S>-<time>]."),
        rules: Optional[Path] = typer.Option(None, "--rules", help="Rule file for the methods behind rules [default: rules/crosswalk.ssc]."),
        seeds: int = typer.Option(
            1, "--seeds", min=1,
            help="Training seeds: run the plan behind the meta-policy and D_z of seeds 0..N-1 (0 is the shipped pair; "
            "others are trained and collected into runs/assets/ first, ~5 min of CPU each) and add the spread across them. "
            "N times as long as one run.",
        ),  # fmt: skip
    ) -> None:
        """RL, the ablations, COLA and NUMERLA on the crosswalk: tables, figures, results.json and CSV."""
        from runtime.applications.experiment.backends import parse_workers
        from runtime.applications.experiment.plan import METHODS, SCENARIOS, TASKS, Plan
        from runtime.applications.experiment.chains import PRESETS, parse_chain
        from runtime.applications.experiment.reproduce import DEFAULT_EPISODES, QUICK_EPISODES, default_out_dir, reproduce

        if episodes is None:
            episodes = QUICK_EPISODES if quick else DEFAULT_EPISODES
        try:
            backend = parse_workers(workers)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--workers") from None
        for path, hint in ((rules, "--rules"), (policy, "--policy"), (data, "--data")):
            if path is not None and not path.is_file():
                raise typer.BadParameter(f"no such file: {path}", param_hint=hint)
        try:
            chains = tuple(parse_chain(c) for c in mode_chain) if mode_chain else ()
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--mode-chain") from None
        noise_values = None
        if noise:
            try:
                noise_values = tuple(float(x) for x in noise.split(","))
            except ValueError:
                noise_values = ()
            if len(noise_values) != 3 or min(noise_values) < 0 or noise_values[2] > 1:
                raise typer.BadParameter(f"{noise!r}: three numbers DIST,SPEED,DROPOUT, all >= 0, DROPOUT <= 1", param_hint="--noise")
        if not mode_chain and not scenarios:
            chains = tuple(PRESETS.values())
        stationary = _split(scenarios, SCENARIOS) if scenarios or not mode_chain else ()
        plan = Plan(
            seed=seed,
            episodes=episodes,
            scenarios=stationary,
            chains=chains,
            policy=str(policy) if policy else None,
            data=str(data) if data else None,
            noise=noise_values,
            tasks=_split(tasks, TASKS, int),
            methods=_split(methods, METHODS),
            env=env.value,
        )
        folder = out or default_out_dir(seed)
        if seeds == 1:
            reproduce(plan, backend, folder, str(rules) if rules else None)
            return
        if policy or data:
            raise typer.BadParameter("--seeds picks the policy and D_z of each seed; drop --policy/--data", param_hint="--seeds")
        from dataclasses import replace

        from rich.console import Console

        from runtime.applications.experiment.seeds import seed_assets, write_spread

        console = Console()
        console.print(f"--seeds {seeds}: {seeds} runs of the plan (about {seeds} times as long as one), then the spread")
        runs = {}
        for s in range(seeds):
            p, d = seed_assets(env.value, s)
            result = reproduce(replace(plan, policy=str(p), data=str(d)), backend, folder / f"train_seed{s}", str(rules) if rules else None)
            runs[s] = result.document["runs"]
        for path in write_spread(folder, runs):
            console.print(f"spread over training seeds -> {path}")
