"""The shipped rules/crosswalk.ssc on SUMO's world: the shield keeps a full-throttle driver safe."""

import importlib.util
from pathlib import Path

import pytest

import numerla_dsl

ROOT = Path(__file__).resolve().parents[4]


def _check_script():
    spec = importlib.util.spec_from_file_location("crosswalk_rules_check", ROOT / "examples" / "crosswalk_rules_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("behaviour", ["well_behaved", "jaywalking"])
def test_numerla_behind_full_throttle_never_collides_on_sumo(make_env, behaviour):
    check = _check_script()
    ruleset = numerla_dsl.load(ROOT / "rules" / "crosswalk.ssc")
    env = make_env(behaviour=behaviour)
    for gap in (15, 25, 35):
        env.configure({"gap": gap})
        results = [check.run_episode(env, ruleset, "full_throttle", seed) for seed in range(50)]
        assert sum(r["collision"] for r in results) == 0, (behaviour, gap)
        assert sum(r["arrived"] for r in results) >= 49, (behaviour, gap)
        assert sum(r["fallbacks"] for r in results) == 0


def test_unshielded_coasting_does_collide_there(make_env):
    # the same world is not harmless: without the rules a coasting car hits SUMO's walkers
    env = make_env(behaviour="well_behaved", gap=35)
    hits = 0
    for seed in range(20):
        env.reset(seed=seed)
        while True:
            _, _, terminated, truncated, info = env.step(0)
            if terminated or truncated:
                break
        hits += info["collision"]
    assert hits >= 4
