"""The agent: rl / cola / numerla on the real crosswalk, with the shipped policy, D_z and rules."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import numerla_dsl
import runtime  # noqa: F401  (registers the env)
from runtime.learning.agent import Agent, AgentConfig
from runtime.learning.cola.clo import LinearHeadModel, mean_kl
from runtime.learning.cola.constraints import env_order, to_env_mask
from runtime.scenarios.crosswalk.env import ACTIONS

RULES = Path(__file__).resolve().parents[3] / "rules" / "crosswalk.ssc"


def _independent_mask(ruleset, mode) -> np.ndarray:
    """The allowed env actions, straight from the compiled rules (not through the agent's monitor)."""
    d = ruleset.decide(mode)
    choices = [c for c in ruleset.ir.controls if c.name == "throttle"][0].choices
    return to_env_mask(np.asarray(d.masks["throttle"], bool), env_order(choices))


def _run(agent: Agent, behaviour: str, gap: int, episodes: int, seed0: int = 0, check=None):
    env = gym.make("numerla/Crosswalk-v0", config={"gap": gap, "behaviour": behaviour})
    outcomes = []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed0 + ep)
        agent.reset(seed0 + ep)
        while True:
            a = agent.act(obs, info)
            if check is not None:
                check(info, a)
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        outcomes.append((info["collision"], info["arrived"]))
    return np.array(outcomes, dtype=float)


@pytest.mark.parametrize("behaviour", ["well_behaved", "jaywalking"])
@pytest.mark.parametrize("gap", [15, 25, 35])
def test_numerla_never_executes_a_disallowed_action(behaviour: str, gap: int) -> None:
    ruleset = numerla_dsl.load(RULES)
    agent = Agent("numerla", rules=RULES)
    checked = []

    def check(info, action):
        mask = _independent_mask(ruleset, info["mode"])
        assert mask[action], (info["mode"], ACTIONS[action], mask)
        checked.append(action)

    _run(agent, behaviour, gap, episodes=6, seed0=100, check=check)
    assert len(checked) > 50
    assert agent.adaptations > 0


def test_numerla_intervenes_where_the_meta_policy_would_break_a_rule() -> None:
    agent = Agent("numerla", rules=RULES)
    _run(agent, "jaywalking", 15, episodes=5, seed0=7)
    assert agent.interventions > 0  # the meta-policy proposes disallowed actions; they never run


def test_the_agent_is_reproducible_from_its_seed() -> None:
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 25, "behaviour": "jaywalking"})

    def actions(method: str) -> list[int]:
        agent = Agent(method)
        obs, info = env.reset(seed=3)
        agent.reset(11)
        out = []
        for _ in range(40):
            a = agent.act(obs, info)
            out.append(a)
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        return out

    for method in ("rl", "cola"):
        assert actions(method) == actions(method)


def test_cola_adapts_within_the_trust_region_and_rl_does_not() -> None:
    rl, cola = Agent("rl"), Agent("cola", adapt_every=1)
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 15, "behaviour": "well_behaved"})
    obs, info = env.reset(seed=5)
    rl.reset(5)
    cola.reset(5)
    for _ in range(8):
        cola.act(obs, info)
        rl.act(obs, info)
        obs, _, term, trunc, info = env.step(cola.act(obs, info))
        if term or trunc:
            break
    assert rl.adaptations == 0 and np.array_equal(rl.params, rl.theta)
    assert cola.adaptations > 0 and cola.accepted > 0
    res = cola.last_result
    assert res is not None and res.kl <= cola.config.delta
    # the reported KL is the one of the sampled fragments: measured again on a fresh draw of
    # fragments, the step from theta to the adapted head has a KL of the same size (0.16 vs 0.21)
    assert res.accepted and not np.array_equal(res.params, cola.theta)
    frag = cola.sampler.sample(obs, cola.belief.probs, 64, np.random.default_rng(0))
    model = LinearHeadModel(frag.features.reshape(-1, frag.features.shape[-1]), 7)
    fresh = mean_kl(model, cola.theta, res.params, frag)
    assert 0.5 * res.kl <= fresh <= 2.0 * res.kl


def test_reset_restores_the_meta_policy() -> None:
    agent = Agent("cola", anchor="current", adapt_every=1)
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 25, "behaviour": "jaywalking"})
    obs, info = env.reset(seed=1)
    agent.reset(1)
    for _ in range(5):
        obs, *_, info = env.step(agent.act(obs, info))
    assert not np.array_equal(agent.params, agent.theta)
    agent.reset(2)
    np.testing.assert_array_equal(agent.params, agent.theta)


def test_agent_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="method"):
        Agent("dqn")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="monitor or a rules path"):
        Agent("numerla")
    with pytest.raises(ValueError, match="adapt_every"):
        AgentConfig(adapt_every=0)
    with pytest.raises(ValueError, match="anchor"):
        Agent("cola", anchor="somewhere")


@pytest.mark.parametrize("method", ["rl", "cola", "numerla"])
def test_broken_readings_do_not_crash_the_agent(method: str) -> None:
    agent = Agent(method, rules=RULES if method == "numerla" else None)
    agent.reset(0)
    bad = np.full(10, np.nan)
    for info in ({"mode": {"d_car": float("nan"), "v_car": 5.0, "d_ped": -1.0, "v_ped": -1.0, "light": "unseen"}}, {}, None):
        a = agent.act(bad, info)
        assert 0 <= a < 7
        if method == "numerla":  # a broken mode gets the rule file's fallback: full brake
            assert ACTIONS[a] == -1.0


@pytest.mark.parametrize("method", ["rules_only", "rl_rules"])
def test_ablations_behind_the_rules_stay_inside_the_allowed_set(method: str) -> None:
    """rules_only is full throttle where allowed, else the allowed action with the most throttle."""
    ruleset = numerla_dsl.load(RULES)
    agent = Agent(method, rules=RULES)
    assert agent.sampler is None  # no adaptation
    seen = {"full": 0, "other": 0}

    def check(info, action):
        mask = _independent_mask(ruleset, info["mode"])
        assert mask[action], (info["mode"], ACTIONS[action], mask)
        if method == "rules_only":
            best = max(np.flatnonzero(mask), key=lambda i: ACTIONS[i])
            assert action == best
            seen["full" if ACTIONS[action] == 1.0 else "other"] += 1

    _run(agent, "well_behaved", 25, episodes=4, seed0=7, check=check)
    assert agent.adaptations == 0
    if method == "rules_only":
        assert seen["full"] > 0 and seen["other"] > 0  # the rules did intervene


def test_cola_paper_is_the_literal_clo_configuration() -> None:
    agent = Agent("cola_paper")
    c = agent.config
    assert (c.horizon, c.delta, c.damping, c.direction, c.estimator) == (10, 0.2, 0.1, "gradient", "trajectory")
    assert Agent("cola").config.direction == "return_weighted"


def test_set_transition_makes_the_belief_forecast_through_p_z() -> None:
    agent = Agent("cola")
    modes = ("jaywalking", "well_behaved")  # a different order than D_z's: it must be reordered
    agent.set_transition(np.array([[0.8, 0.2], [0.1, 0.9]]), modes)
    jw, wb = agent.data.modes.index("jaywalking"), agent.data.modes.index("well_behaved")
    assert agent.belief.transition[jw, wb] == pytest.approx(0.2)
    assert agent.belief.transition[wb, jw] == pytest.approx(0.1)
    agent.reset(0)
    f = agent.belief.forecast(200)
    assert f[-1, jw] == pytest.approx(1 / 3, abs=1e-6)  # the chain's stationary distribution


def test_network_adaptation_moves_the_body_and_keeps_the_trust_region() -> None:
    agent = Agent("cola", adapt="network", delta=0.2)
    theta = agent.theta.copy()
    n_head = agent.policy.head.size
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 15, "behaviour": "jaywalking"})
    obs, info = env.reset(seed=3)
    agent.reset(3)
    # At theta' = theta the network model gives the meta-policy's own probabilities.
    np.testing.assert_allclose(agent.action_probs(obs), agent.policy.probs(obs), rtol=1e-4, atol=1e-6)
    moved = False
    for _ in range(40):
        obs, _, term, trunc, info = env.step(agent.act(obs, info))
        r = agent.last_result
        if r is not None and r.accepted:
            assert r.kl <= 0.2
            moved |= bool(np.any(r.params[:-n_head] != theta[:-n_head]))  # a body weight changed
        if term or trunc:
            break
    assert agent.accepted > 0 and moved
