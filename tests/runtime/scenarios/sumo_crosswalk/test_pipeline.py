"""The pipeline on SUMO: `numerla train/collect/reproduce --env sumo` (tiny runs)."""

import json

import numpy as np
from typer.testing import CliRunner

from runtime.applications.cli import app
from runtime.learning.cola.offline_data import OfflineData
from runtime.scenarios.envs import ENVS


def test_train_runs_ppo_on_six_sumo_envs_over_traci(tmp_path):
    out, curve = tmp_path / "policy.pt", tmp_path / "curve.png"
    result = CliRunner().invoke(app, ["train", "--env", "sumo", "--steps", "1536", "--eval-every", "0", "--out", str(out), "--curve", str(curve)])
    assert result.exit_code == 0, result.output
    assert out.stat().st_size > 0 and curve.stat().st_size > 0


def test_collect_records_d_z_on_sumo(tmp_path):
    out = tmp_path / "dz.npz"
    policy = ENVS["highway"].policy_path  # any meta-policy drives the collection
    result = CliRunner().invoke(
        app, ["collect", "--env", "sumo", "--episodes", "1", "--policy", str(policy), "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    data = OfflineData.load(out)
    assert data.meta["env"] == "sumo" and set(data.modes) == {"well_behaved", "jaywalking"}
    assert len(np.unique(data.episode)) == 6 and sorted(set(data.gap.tolist())) == [15, 25, 35]
    assert data.done.sum() == 6 and data.obs.shape[1] == 10


def test_reproduce_on_sumo_writes_the_same_files(tmp_path):
    assert ENVS["sumo"].policy_path.is_file() and ENVS["sumo"].data_path.is_file(), "the SUMO assets are shipped"
    out = tmp_path / "run"
    result = CliRunner().invoke(
        app,
        ["reproduce", "--env", "sumo", "--episodes", "2", "--tasks", "15", "--methods", "rl,numerla",
         "--scenarios", "well_behaved,jaywalking",
         "--workers", "1", "--seed", "3", "--out", str(out)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "Eclipse SUMO" in result.output
    doc = json.loads((out / "results.json").read_text())
    assert doc["meta"]["env"] == "sumo" and doc["meta"]["collision_disagreements"] >= 0
    assert {(r["scenario"], r["method"]) for r in doc["runs"]} == {
        (s, m) for s in ("well_behaved", "jaywalking") for m in ("rl", "numerla")
    }
    for name in ("summary.csv", "episodes.csv", "results.md", "collision_well_behaved.png", "reward_jaywalking.png"):
        assert (out / name).stat().st_size > 0
    assert "collision_disagreement" in (out / "episodes.csv").read_text().splitlines()[0]
