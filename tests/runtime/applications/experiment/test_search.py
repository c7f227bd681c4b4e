"""The COLA knob search: every grid point runs faithful COLA with its overrides on the training seed."""

from runtime.applications.experiment.plan import Plan
import json

from runtime.applications.experiment.search import best, evaluate, search


def test_search_runs_each_point_with_its_overrides_and_picks_the_safest():
    rows = search(1, workers="1", grid={"delta": (0.05, 1.0), "horizon": (5,), "adapt_every_seen": (2,), "adapt": ("head",)})
    assert [r["delta"] for r in rows] == [0.05, 1.0]
    for r in rows:
        assert r["episodes"] == 6 and 0 <= r["collision_rate"] <= 1
        assert r["clo_mean_kl"] <= r["delta"] + 1e-9  # the accepted steps keep the trust region
    assert best(rows) in rows
    assert best([{"collision_rate": 0.1, "mean_reward": 1.0}, {"collision_rate": 0.1, "mean_reward": 2.0}])["mean_reward"] == 2.0


def test_the_training_seed_shares_no_environment_seed_with_reproduce():
    train = {s.env_seed for s in Plan(seed=1000, episodes=50).episode_specs()}
    repro = {s.env_seed for s in Plan(seed=0, episodes=50).episode_specs()}
    assert not train & repro


def test_the_chosen_point_runs_on_the_reproduce_plan(tmp_path):
    chosen = {"delta": 0.05, "horizon": 5, "adapt_every_seen": 2, "adapt": "head", "collision_rate": 0.0}
    evaluate(chosen, 1, tmp_path, "1")
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["meta"]["overrides"] == {"delta": 0.05, "horizon": 5, "adapt_every_seen": 2, "adapt": "head"}
    assert {r["method"] for r in doc["runs"]} == {"cola_paper"}
    assert {r["scenario"] for r in doc["runs"]} == {"well_behaved", "jaywalking", "switch_from_wb", "switch_from_jw"}
