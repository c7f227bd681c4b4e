"""End to end: a tiny reproduce run through every method writes every output file."""

import json

import pytest
from PIL import Image
from typer.testing import CliRunner

from runtime.applications.cli import app
from runtime.applications.experiment.backends import parse_workers
from runtime.applications.experiment.plan import METHODS, Plan
from runtime.applications.experiment.reproduce import reproduce


def test_tiny_run_every_method_every_task_writes_all_outputs(tmp_path):
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["reproduce", "--episodes", "3", "--tasks", "15", "--workers", "1", "--seed", "7", "--out", str(out)])
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "results.json").read_text())
    assert doc["seed"] == 7 and doc["elapsed_s"] > 0
    cells = {(r["scenario"], r["task"], r["method"]) for r in doc["runs"]}
    scenarios = ("well_behaved", "jaywalking", "switch_from_wb", "switch_from_jw")  # stationary, then the chains
    assert cells == {(s, 15, m) for s in scenarios for m in METHODS}
    for r in doc["runs"]:
        assert r["episodes"] == 3
        assert 0 <= r["collision_rate"] <= 1 and 0 <= r["arrival_rate"] <= 1
        assert r["collisions"] == round(r["collision_rate"] * 3)
        assert r["reward_ci95"][0] <= r["mean_reward"] <= r["reward_ci95"][1]
        assert (r["clo_accept_rate"] is None) == (r["method"] not in ("cola_paper", "cola", "numerla"))
    assert set(doc["meta"]["mode_chains"]) == {"switch_from_wb", "switch_from_jw"}
    assert doc["paper"]["well_behaved"]["rl"]["15"] == 0.718
    for name in ("summary.csv", "episodes.csv", "results.md"):
        assert len((out / name).read_text().splitlines()) > 1
    for png in (out / f"{kind}_{scenario}.png" for kind in ("reward", "collision") for scenario in scenarios):
        assert png.stat().st_size > 0
        with Image.open(png) as im:
            assert im.format == "PNG" and im.size[0] > 100 and im.size[1] > 100


def test_bad_options_are_usage_errors_not_tracebacks(tmp_path):
    runner = CliRunner()
    for args in (
        ["--workers", "zero"], ["--tasks", "20"], ["--methods", "ppo"], ["--rules", str(tmp_path / "none.ssc")],
        ["--policy", str(tmp_path / "none.pt")], ["--mode-chain", "sometimes"], ["--mode-chain", "0.5,0.6;0.5,0.5"],
        ["--mode-chain", "0.9,0.1;0.1,0.9@runner"],
    ):  # fmt: skip
        result = runner.invoke(app, ["reproduce", "--episodes", "1", "--out", str(tmp_path / "x"), *args])
        assert result.exit_code == 2, (args, result.output)
        assert "Traceback" not in result.output


def test_pool_and_inline_backends_give_the_same_episodes(tmp_path):
    plan = Plan(seed=11, episodes=2, scenarios=("jaywalking",), tasks=(15,), methods=("rl", "numerla"))
    inline = reproduce(plan, parse_workers("1"), tmp_path / "a", None).document["runs"]
    pool = reproduce(plan, parse_workers("2"), tmp_path / "b", None).document["runs"]
    assert inline == pool


def test_ray_backend_gives_the_same_table_on_a_local_cluster(tmp_path):
    pytest.importorskip("ray", reason="the Ray backend is the optional extra numerla[ray]")
    plan = Plan(seed=5, episodes=2, scenarios=("well_behaved",), tasks=(25,), methods=("rl", "numerla"))
    inline = reproduce(plan, parse_workers("1"), tmp_path / "a", None).document["runs"]
    ray_runs = reproduce(plan, parse_workers("ray"), tmp_path / "b", None).document["runs"]
    assert inline == ray_runs
