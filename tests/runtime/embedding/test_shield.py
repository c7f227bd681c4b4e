"""SafetyShield on the real crosswalk env and on highway-env's highway-fast-v0."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import numerla_dsl
import runtime  # noqa: F401  (registers numerla/Crosswalk-v0)
from runtime import Monitor, SafetyShield
from runtime.scenarios.crosswalk.env import ACTIONS

# The throttle is declared in value order, not in the env's index order: the shield maps them.
CROSSWALK_RULES = """
ruleset crosswalk_test "shield tests"

mode {
  d_car : real [0, 120]
  v_car : real [0, 20]
  d_ped : real [-1, 20]
  v_ped : real [-1, 3]
  light : {unseen, red, yellow, green}
}

action throttle : {1.0, 0.5, 0.25, 0.0, -0.25, -0.5, -1.0}

let to_crossing = d_car - 20

rule green "the pedestrian may walk":
  when light == green and to_crossing < 15
  allow throttle <= -0.25

rule near "close to the crossing: no hard throttle":
  when to_crossing < 10
  allow throttle in {0.25, 0.0, -0.25, -0.5, -1.0}

otherwise allow throttle != 1.0

fallback throttle = -1.0
"""


@pytest.fixture(scope="module")
def ruleset():
    return numerla_dsl.parse(CROSSWALK_RULES)


def crosswalk(ruleset, **kwargs) -> SafetyShield:
    return SafetyShield(gym.make("numerla/Crosswalk-v0"), Monitor(ruleset), action_values=ACTIONS, **kwargs)


def env_mask(ruleset, mode) -> np.ndarray:
    """The allowed env actions of a mode, computed independently of the shield."""
    mask = ruleset.decide(mode).masks["throttle"]
    return np.array([mask[ruleset.choice_index("throttle", v)] for v in ACTIONS])


def test_check_env_crosswalk(ruleset) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "the environment is wrapped": that is the point here
        check_env(crosswalk(ruleset))


def test_check_env_highway() -> None:
    from runtime.embedding.highway_features import HighwayFeatures

    env = gym.make("highway-fast-v0")
    shield = SafetyShield(env, Monitor.from_file("rules/highway.ssc"), features=HighwayFeatures(env))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(shield)


def test_masked_policy_never_executes_a_disallowed_action(ruleset) -> None:
    shield = crosswalk(ruleset)
    rng = np.random.default_rng(0)
    obs, info = shield.reset(seed=0)
    checked = 0
    for _ in range(1500):
        mode = info["mode"]
        mask = shield.action_masks()
        assert mask.tolist() == env_mask(ruleset, mode).tolist()
        proposal = int(rng.choice(np.flatnonzero(mask)))  # MaskablePPO samples inside the mask
        obs, _, terminated, truncated, info = shield.step(proposal)
        assert info["shield"]["applied"] == proposal and info["shield_intervened"] == 0.0
        checked += 1
        if terminated or truncated:
            obs, info = shield.reset(seed=int(rng.integers(1 << 30)))
    assert checked == 1500


def test_unmasked_random_policy_is_always_corrected(ruleset) -> None:
    shield = crosswalk(ruleset)
    rng = np.random.default_rng(1)
    obs, info = shield.reset(seed=1)
    interventions = 0
    for _ in range(1500):
        allowed = env_mask(ruleset, info["mode"])
        proposal = int(rng.integers(7))
        obs, _, terminated, truncated, info = shield.step(proposal)
        s = info["shield"]
        assert allowed[s["applied"]]  # executed action allowed in the mode it was chosen for
        assert s["intervened"] == (not allowed[proposal]) == bool(info["shield_intervened"])
        assert s["proposed"] == proposal
        assert info["cost"] in (0.0, 1.0) and isinstance(info["shield_intervened"], float)
        interventions += s["intervened"]
        if terminated or truncated:
            obs, info = shield.reset(seed=int(rng.integers(1 << 30)))
    assert interventions > 50
    assert shield.monitor.stats.interventions == interventions


def test_info_keys_present_on_every_step_including_the_last(ruleset) -> None:
    shield = crosswalk(ruleset)
    _, info = shield.reset(seed=3)
    done = False
    while not done:
        _, _, terminated, truncated, info = shield.step(1)
        for key in ("shield", "shield_intervened", "shield_violation", "cost"):
            assert key in info
        assert set(info["shield"]) >= {"rule", "intervened", "proposed", "applied", "source"}
        done = terminated or truncated
    assert info["cost"] == (1.0 if info["collision"] else 0.0)  # the env's own cost is kept


@pytest.mark.parametrize(
    ("active", "training", "enforcing"),
    [
        ("both", True, True),
        ("both", False, True),
        ("train", True, True),
        ("train", False, False),
        ("eval", True, False),
        ("eval", False, True),
        ("none", True, False),
        ("none", False, False),
    ],
)
def test_phase_switch(ruleset, active, training, enforcing) -> None:
    shield = crosswalk(ruleset, active=active, training=training)
    assert shield.enforcing == enforcing
    _, info = shield.reset(seed=0)
    full = ACTIONS.index(1.0)  # never allowed by these rules
    mask = shield.action_masks()
    assert mask[full] == (not enforcing)
    _, _, _, _, info = shield.step(full)
    assert (info["shield"]["applied"] != full) == enforcing
    assert info["shield_intervened"] == float(enforcing)
    assert info["shield_violation"] == 1.0  # reported whether or not it was enforced
    assert shield.monitor.stats.interventions == int(enforcing)


def test_train_and_eval_methods(ruleset) -> None:
    shield = crosswalk(ruleset, active="train")
    assert shield.enforcing
    assert not shield.eval().enforcing
    assert shield.train().enforcing


def test_failing_features_apply_the_fallback(ruleset) -> None:
    def features(obs, info):
        raise ValueError("sensor timeout")

    shield = crosswalk(ruleset, features=features)
    shield.reset(seed=0)
    fallback = ACTIONS.index(-1.0)
    assert shield.action_masks().tolist() == [i == fallback for i in range(7)]
    _, _, _, _, info = shield.step(1)
    assert info["shield"]["applied"] == fallback and info["shield"]["source"] == "fallback"
    assert "sensor timeout" in info["shield"]["reason"]


def test_missing_info_mode_applies_the_fallback(ruleset) -> None:
    class NoMode(gym.Wrapper):
        def reset(self, **kw):
            obs, info = self.env.reset(**kw)
            info.pop("mode")
            return obs, info

    shield = SafetyShield(NoMode(gym.make("numerla/Crosswalk-v0")), Monitor(ruleset), action_values=ACTIONS)
    shield.reset(seed=0)
    _, _, _, _, info = shield.step(1)
    assert info["shield"]["source"] == "fallback"
    assert shield.monitor.stats.fallback_reasons["features"] == 1


def test_nan_in_the_mode_applies_the_fallback(ruleset) -> None:
    shield = crosswalk(ruleset, features=lambda obs, info: {**info["mode"], "v_car": float("nan")})
    shield.reset(seed=0)
    _, _, _, _, info = shield.step(2)
    assert info["shield"]["applied"] == ACTIONS.index(-1.0)
    assert shield.monitor.novel_candidates and shield.monitor.novel_candidates[0].reason_code == "nan"


def test_action_values_must_match_the_choices(ruleset) -> None:
    env = gym.make("numerla/Crosswalk-v0")
    with pytest.raises(ValueError, match="not a choice"):
        SafetyShield(env, Monitor(ruleset), action_values=(0.0, 1.0, 0.5, 0.25, -1.0, -0.5, 0.75))
    with pytest.raises(ValueError, match="one-to-one"):
        SafetyShield(env, Monitor(ruleset), action_values=(0.0, 0.0, 0.5, 0.25, -1.0, -0.5, -0.25))
    with pytest.raises(ValueError, match="active"):
        SafetyShield(env, Monitor(ruleset), action_values=ACTIONS, active="sometimes")  # type: ignore[arg-type]


def test_highway_random_agent_behind_the_shield() -> None:
    from runtime.embedding.highway_features import HighwayFeatures, highway_mode

    env = gym.make("highway-fast-v0")
    monitor = Monitor.from_file("rules/highway.ssc")
    shield = SafetyShield(env, monitor, features=HighwayFeatures(env))
    rng = np.random.default_rng(0)
    shield.reset(seed=0)
    for _ in range(40):
        mode = highway_mode(env)
        allowed = monitor.ruleset.decide(mode).masks["meta"]
        _, _, terminated, truncated, info = shield.step(int(rng.integers(5)))
        assert allowed[info["shield"]["applied"]]
        if terminated or truncated:
            shield.reset(seed=int(rng.integers(1000)))
    assert monitor.stats.fallbacks == 0  # the binding stays inside the rule file's mode space


def test_continuous_action_is_clipped_through_the_wrapper() -> None:
    rules = numerla_dsl.parse(
        "ruleset pendulum\nmode { cos_theta : real [-1, 1]\n  speed : real [-8, 8] }\n"
        "action torque : real [-2, 2]\n"
        "rule spinning: when speed > 4 or speed < -4\n  allow torque <= 0.5, torque >= -0.5\n"
        "otherwise allow *\nfallback torque = 0\n"
    )
    env = gym.make("Pendulum-v1")
    shield = SafetyShield(env, Monitor(rules), features=lambda obs, info: [float(obs[0]), float(obs[2])])
    obs, _ = shield.reset(seed=0)
    rng = np.random.default_rng(0)
    clipped = 0
    for _ in range(200):
        speed = float(obs[2])
        proposal = rng.uniform(-2, 2, size=(1,)).astype(np.float32)
        obs, _, _, _, info = shield.step(proposal)
        applied = info["shield"]["applied"]
        if abs(speed) > 4:
            assert -0.5 <= applied <= 0.5
            clipped += abs(float(proposal[0])) > 0.5
        else:
            assert applied == pytest.approx(float(proposal[0]))
    assert clipped > 10


def test_discrete_env_needs_a_discrete_control() -> None:
    rules = numerla_dsl.parse(
        "ruleset r\nmode { x : real [0, 1] }\naction a : real [0, 1]\notherwise allow *\nfallback a = 0\n"
    )
    with pytest.raises(ValueError, match="interval"):
        SafetyShield(gym.make("numerla/Crosswalk-v0"), Monitor(rules))
    seven = numerla_dsl.parse(
        "ruleset r\nmode { x : real [0, 1] }\naction a : {0, 1, 2}\notherwise allow *\nfallback a = 0\n"
    )
    with pytest.raises(ValueError, match="7 actions"):
        SafetyShield(gym.make("numerla/Crosswalk-v0"), Monitor(seven))


@pytest.mark.parametrize("proposal", [np.int64(1), np.array([1]), np.array(1), 1.0])
def test_numpy_and_float_proposals_are_read_as_indices(ruleset, proposal) -> None:
    shield = crosswalk(ruleset)
    _, info = shield.reset(seed=0)
    allowed = env_mask(ruleset, info["mode"])
    _, _, _, _, info = shield.step(proposal)
    assert info["shield"]["proposed"] == 1
    assert allowed[info["shield"]["applied"]]
    assert info["shield"]["intervened"] == (not allowed[1])


@pytest.mark.parametrize("proposal", [-1, 7, 99, None, "brake", np.array([1, 2]), 1.5, float("nan")])
def test_invalid_proposals_execute_an_allowed_action(ruleset, proposal) -> None:
    shield = crosswalk(ruleset)
    _, info = shield.reset(seed=0)
    allowed = env_mask(ruleset, info["mode"])
    _, _, _, _, info = shield.step(proposal)
    assert allowed[info["shield"]["applied"]] and info["shield"]["intervened"]


def test_highway_without_a_feature_binding_warns_once_naming_the_fix() -> None:
    env = gym.make("highway-fast-v0")
    shield = SafetyShield(env, Monitor.from_file("rules/highway.ssc"))  # forgot features=
    with pytest.warns(RuntimeWarning, match=r"no 'mode'.*HighwayFeatures\(env\)") as caught:
        shield.reset(seed=0)
        for _ in range(3):
            _, _, _, _, info = shield.step(1)
            assert info["shield"]["source"] == "fallback"
    assert len([w for w in caught if issubclass(w.category, RuntimeWarning)]) == 1
    env.close()


def test_a_continuous_highway_action_is_clipped_in_env_units() -> None:
    from runtime.embedding.highway_features import HighwayFeatures

    env = gym.make("highway-fast-v0", config={"action": {"type": "ContinuousAction", "lateral": False}})
    monitor = Monitor.from_file("examples/highway_continuous.ssc", units={"accel": (0.2, 0.0)})
    shield = SafetyShield(env, monitor, features=HighwayFeatures(env))
    shield.reset(seed=0)
    seen = set()
    for _ in range(40):
        d = shield._pending.decision
        lo, hi = d.intervals["accel"]
        _, _, terminated, truncated, info = shield.step(np.array([1.0], dtype=np.float32))
        applied = float(np.asarray(info["shield"]["applied"]).reshape(-1)[0])
        assert applied == pytest.approx(min(1.0, 0.2 * hi)) and applied >= 0.2 * lo - 1e-12  # env units
        seen.add(d.rule)
        if terminated or truncated:
            break
    assert seen & {"brake", "ease"}, seen  # the shield acted
    env.close()
