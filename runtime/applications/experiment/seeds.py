"""Spread over training seeds: the same plan behind meta-policies and D_z trained from several seeds.

Training seed 0 is the shipped pair (runtime/data/); seed s > 0 lives in
`runs/assets/<env>/seed<s>/` and is built, when missing, by the project's own commands
(`numerla train --seed s`, then `numerla collect --seed s --policy ...`, their defaults otherwise),
so a seed's assets are what a user would get by hand. Every training seed runs the same plan, so
the same environment seeds: differences between seeds are differences in training only.

The spread table gives, per cell, each seed's collision rate and mean reward with their 95%
intervals, and the mean and the sample std across seeds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from numerla_dsl.atomic_write import atomic_write_text

ASSET_ROOT = Path("runs") / "assets"


def seed_assets(env: str, seed: int, root: Path = ASSET_ROOT) -> tuple[Path, Path]:
    """(meta-policy, D_z) of a training seed, trained and collected first if they do not exist."""
    from runtime.scenarios.envs import get_env

    if seed == 0:
        choice = get_env(env)
        return choice.policy_path, choice.data_path
    folder = root / env / f"seed{seed}"
    policy, data = folder / "meta_policy.pt", folder / "offline_data.npz"
    if not (policy.is_file() and data.is_file()):
        from runtime.applications.cli import app

        folder.mkdir(parents=True, exist_ok=True)
        common = ["--env", env, "--seed", str(seed)]
        app(["train", *common, "--out", str(policy), "--curve", str(folder / "learning_curve.png")], standalone_mode=False)
        app(["collect", *common, "--policy", str(policy), "--out", str(data)], standalone_mode=False)
    return policy, data


def spread_rows(runs: dict[int, list[dict[str, Any]]], episodes: int | None = None) -> list[dict[str, Any]]:
    """Per (scenario, task, method) over the training seeds of `runs` (seed -> results.json "runs")."""
    cells: dict[tuple[str, int, str], dict[int, dict[str, Any]]] = {}
    for seed, rows in sorted(runs.items()):
        for r in rows:
            cells.setdefault((r["scenario"], r["task"], r["method"]), {})[seed] = r
    out = []
    for (scenario, task, method), by_seed in cells.items():
        rates = np.array([r["collision_rate"] for r in by_seed.values()])
        rewards = np.array([r["mean_reward"] for r in by_seed.values()])
        out.append(
            {
                "scenario": scenario,
                "task": task,
                "method": method,
                "seeds": sorted(by_seed),
                "episodes": sorted({r["episodes"] for r in by_seed.values()}),
                "collision_rate_mean": float(rates.mean()),
                "collision_rate_std": float(rates.std(ddof=1)) if len(rates) > 1 else 0.0,
                "mean_reward_mean": float(rewards.mean()),
                "mean_reward_std": float(rewards.std(ddof=1)) if len(rewards) > 1 else 0.0,
                "per_seed": {
                    str(s): {k: r[k] for k in ("collision_rate", "collision_ci95", "mean_reward", "reward_ci95", "arrival_rate")}
                    for s, r in sorted(by_seed.items())
                },
            }
        )
    return out


def spread_markdown(rows: list[dict[str, Any]]) -> str:
    from runtime.applications.experiment.outputs import METHOD_LABELS

    lines: list[str] = []
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        lines += [
            f"**{scenario}** (training seeds {', '.join(map(str, rows[0]['seeds']))})",
            "",
            "| method | task | collision rate: mean ± std over seeds | per seed [95% CI] | mean reward: mean ± std | per seed [95% CI] |",
            "|---|---|---|---|---|---|",
        ]
        for r in (r for r in rows if r["scenario"] == scenario):
            per = r["per_seed"].values()
            col = "; ".join(f"{p['collision_rate']:.3f} [{p['collision_ci95'][0]:.3f}, {p['collision_ci95'][1]:.3f}]" for p in per)
            rew = "; ".join(f"{p['mean_reward']:.2f} [{p['reward_ci95'][0]:.2f}, {p['reward_ci95'][1]:.2f}]" for p in per)
            lines.append(
                f"| {METHOD_LABELS.get(r['method'], r['method'])} | {r['task']} m | "
                f"{r['collision_rate_mean']:.3f} ± {r['collision_rate_std']:.3f} | {col} | "
                f"{r['mean_reward_mean']:.2f} ± {r['mean_reward_std']:.2f} | {rew} |"
            )
        lines.append("")
    return "\n".join(lines)


def write_spread(out: Path, runs: dict[int, list[dict[str, Any]]]) -> list[Path]:
    rows = spread_rows(runs)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "seeds.json", out / "seeds.md"]
    atomic_write_text(paths[0], json.dumps({"training_seeds": sorted(runs), "cells": rows}, indent=2))
    atomic_write_text(paths[1], spread_markdown(rows))
    return paths


def load_runs(folders: dict[int, Path]) -> dict[int, list[dict[str, Any]]]:
    """Training seed -> the "runs" of `<folder>/results.json` (for tables built from earlier runs)."""
    return {s: json.loads((f / "results.json").read_text())["runs"] for s, f in folders.items()}
