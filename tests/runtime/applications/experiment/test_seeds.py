"""Spread over training seeds: the table's arithmetic, and --seeds end to end on prepared assets."""

import json
import shutil

import pytest
from typer.testing import CliRunner

from runtime.applications.cli import app
from runtime.scenarios.envs import get_env
from runtime.applications.experiment.seeds import spread_rows


def _row(method, rate, reward, n=100):
    return {"scenario": "jaywalking", "task": 15, "method": method, "episodes": n, "collision_rate": rate,
            "collision_ci95": [0.0, 1.0], "mean_reward": reward, "reward_ci95": [reward - 1, reward + 1], "arrival_rate": 1.0}


def test_spread_rows_give_mean_and_sample_std_across_seeds():
    runs = {0: [_row("rl", 0.1, 1.0)], 1: [_row("rl", 0.3, 3.0)], 2: [_row("rl", 0.2, 2.0)]}
    (r,) = spread_rows(runs)
    assert r["seeds"] == [0, 1, 2] and r["episodes"] == [100]
    assert r["collision_rate_mean"] == pytest.approx(0.2) and r["collision_rate_std"] == pytest.approx(0.1)
    assert r["mean_reward_mean"] == pytest.approx(2.0) and r["mean_reward_std"] == pytest.approx(1.0)
    assert list(r["per_seed"]) == ["0", "1", "2"]


def test_seeds_cli_runs_every_seed_on_the_same_episodes(tmp_path, monkeypatch):
    # Seed 1's assets are a copy of the shipped pair, so nothing is trained and the rows must agree.
    choice = get_env("highway")
    folder = tmp_path / "runs" / "assets" / "highway" / "seed1"
    folder.mkdir(parents=True)
    shutil.copy(choice.policy_path, folder / "meta_policy.pt")
    shutil.copy(choice.data_path, folder / "offline_data.npz")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    args = ["reproduce", "--seeds", "2", "--episodes", "2", "--tasks", "15", "--scenarios", "jaywalking",
            "--methods", "rl,numerla", "--workers", "1", "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "seeds.json").read_text())
    assert doc["training_seeds"] == [0, 1]
    for cell in doc["cells"]:
        a, b = cell["per_seed"].values()
        assert a == b and cell["collision_rate_std"] == 0.0
    assert (out / "train_seed1" / "results.json").is_file() and (out / "seeds.md").read_text().count("|") > 10
    bad = CliRunner().invoke(app, [*args, "--policy", str(folder / "meta_policy.pt")])
    assert bad.exit_code == 2
