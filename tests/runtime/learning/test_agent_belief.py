"""Belief-bound mode variables: the monitor sees b_t, CLO's constraints the forecast b_{t+k}."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import numerla_dsl
import runtime  # noqa: F401  (registers the env)
from runtime.learning.agent import Agent
from runtime.scenarios.crosswalk.env import ACTIONS

BELIEF_RULES = '''ruleset belief_test "a liveness rule relaxed on a likely jaywalker (a test, not a safety argument)"

mode {
  d_car : real [0, 80]
  v_car : real [0, 20]
  d_ped : real [-1, 10]
  v_ped : real [-1, 1.4]
  light : {unseen, red, yellow, green}
  belief_jaywalking : real [0, 1]
}

action throttle : {0.0, 1.0, 0.5, 0.25, -1.0, -0.5, -0.25}

rule cautious "a likely jaywalker: no more than a quarter throttle":
  when belief_jaywalking >= 0.5
  allow throttle <= 0.25

otherwise allow throttle >= 0
fallback throttle = -1.0
'''


@pytest.fixture()
def rules(tmp_path: Path) -> Path:
    path = tmp_path / "belief.ssc"
    path.write_text(BELIEF_RULES)
    return path


def test_the_executed_action_obeys_the_rules_at_the_current_belief(rules: Path) -> None:
    agent = Agent("numerla", rules=rules)
    assert agent.sampler is not None and agent.sampler.masks is None  # masks come from prepare
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 15, "behaviour": "jaywalking"})
    sides = set()
    for ep in range(3):
        obs, info = env.reset(seed=ep)
        agent.reset(ep)
        while True:
            a = agent.act(obs, info)
            b = float(agent.belief.probs[agent.data.modes.index("jaywalking")])
            assert (ACTIONS[a] <= 0.25) if b >= 0.5 else (ACTIONS[a] >= 0), (b, ACTIONS[a])
            sides.add(b >= 0.5)
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
    assert sides == {True, False}  # the belief crossed 0.5: both rules were in force


def test_forecast_masks_follow_the_forecast_belief_step_by_step(rules: Path) -> None:
    agent = Agent("numerla", rules=rules)
    ruleset = numerla_dsl.load(rules)
    jw = agent.data.modes.index("jaywalking")
    rows = np.random.default_rng(0).integers(0, len(agent.data.obs), size=(4, 6))
    beliefs = np.zeros((6, len(agent.data.modes)))
    beliefs[:, jw] = [0.1, 0.3, 0.49, 0.5, 0.7, 0.9]  # crosses the rule's threshold at k = 3
    beliefs[:, 1 - jw] = 1 - beliefs[:, jw]
    masks = agent.forecast_masks(rows, beliefs)
    assert masks.shape == (4, 6, 7)
    for k in range(6):
        expect = np.array([a <= 0.25 for a in ACTIONS]) if beliefs[k, jw] >= 0.5 else np.array([a >= 0 for a in ACTIONS])
        assert (masks[:, k] == expect).all(), k
    # They are Monitor.prepare's allowed sets for the same steps (its one-Decision-per-step path).
    x = agent._dz_cols[rows].copy()
    x[..., list(agent.monitor.mode_names).index("belief_jaywalking")] = beliefs[None, :, jw]
    prepared = agent.monitor.prepare(list(x.reshape(-1, x.shape[-1])))
    from runtime.learning.cola.constraints import to_env_mask

    rule = np.stack([np.asarray(d.masks["throttle"], dtype=bool) for d in prepared])
    np.testing.assert_array_equal(to_env_mask(rule, agent._order).reshape(masks.shape), masks)
    # The same through the rules' scalar path, for one row with every D_z mode value.
    cols = agent._dz_cols[rows[0, 0]].copy()
    names = ruleset.mode_names
    mode = {n: v for n, v in zip(names, cols)}
    mode["light"] = ruleset.ir.mode[names.index("light")].members[int(cols[names.index("light")])]
    mode["belief_jaywalking"] = 0.7
    d = ruleset.decide(mode)
    assert d.rule == "cautious"


def test_a_belief_variable_must_name_a_known_mode(tmp_path: Path) -> None:
    path = tmp_path / "bad.ssc"
    path.write_text(BELIEF_RULES.replace("belief_jaywalking", "belief_runner"))
    with pytest.raises(ValueError, match="belief_runner"):
        Agent("numerla", rules=path)


def test_the_shipped_rules_bind_nothing_and_keep_the_precomputed_masks() -> None:
    agent = Agent("numerla", rules=Path(__file__).resolve().parents[3] / "rules" / "crosswalk.ssc")
    assert agent._dz_cols is None and agent.sampler.masks is not None
