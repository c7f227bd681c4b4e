"""CrosswalkEnv: the gymnasium contract, determinism, scripted outcomes, observation masking, config."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import runtime  # noqa: F401  (registers numerla/Crosswalk-v0)
from runtime.scenarios.crosswalk import scene
from runtime.scenarios.crosswalk.behaviours import Behaviour, register_behaviour
from runtime.scenarios.crosswalk.env import ACTIONS, GAPS, LIGHT_NAMES, CrosswalkEnv
from runtime.scenarios.crosswalk.registration import ENV_ID

FULL_THROTTLE = ACTIONS.index(1.0)
FULL_BRAKE = ACTIONS.index(-1.0)
COAST = ACTIONS.index(0.0)

JAYWALK_NOW = register_behaviour(
    Behaviour("test_jaywalk_now", "starts at the first step whatever the light", {"red": 1.0, "yellow": 1.0, "green": 1.0}),
    replace=True,
)


def rollout(env: gym.Env, seed: int, policy, max_steps: int = 400) -> tuple[list, list[dict]]:
    obs, info = env.reset(seed=seed)
    observations, infos = [obs], [info]
    for t in range(max_steps):
        obs, reward, terminated, truncated, info = env.step(policy(t))
        observations.append(obs)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, infos


def trajectory_digest(seed: int, gap: float, behaviour: str) -> str:
    env = CrosswalkEnv(config={"gap": gap, "behaviour": behaviour})
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    h = hashlib.sha256(obs.tobytes())
    for _ in range(300):
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(len(ACTIONS))))
        h.update(obs.tobytes())
        h.update(np.float64(reward).tobytes())
        h.update(info["true_mode"].encode())
        if terminated or truncated:
            obs, _ = env.reset()
            h.update(obs.tobytes())
    return h.hexdigest()


def test_check_env_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # check_env reports problems as warnings too
        check_env(CrosswalkEnv(config={"gap": 15, "behaviour": "jaywalking"}), skip_render_check=True)


def test_gymnasium_make_with_config_and_info_keys():
    assert ENV_ID in gym.registry
    env = gym.make(ENV_ID, config={"gap": 25, "behaviour": "jaywalking"})
    obs, info = env.reset(seed=3)
    assert obs.shape == (10,) and obs.dtype == np.float32
    assert env.action_space == gym.spaces.Discrete(7)
    assert info["true_mode"] == "jaywalking"
    assert info["mode"]["d_car"] == pytest.approx(25 + scene.DESTINATION_AFTER)
    obs, reward, terminated, truncated, info = env.step(0)
    assert set(info["mode"]) == {"d_car", "v_car", "d_ped", "v_ped", "light"}
    assert info["mode"]["light"] in LIGHT_NAMES
    for key in ("collision", "arrived", "cost", "true_mode"):
        assert key in info
    assert isinstance(reward, float)


def test_same_seed_same_trajectory_in_process():
    assert trajectory_digest(7, 25.0, "jaywalking") == trajectory_digest(7, 25.0, "jaywalking")
    assert trajectory_digest(7, 25.0, "jaywalking") != trajectory_digest(8, 25.0, "jaywalking")


def test_same_seed_same_trajectory_across_processes():
    code = (
        "from tests.runtime.scenarios.crosswalk.test_env import trajectory_digest;"
        "print(trajectory_digest(11, 15.0, 'well_behaved'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == trajectory_digest(11, 15.0, "well_behaved")


def test_reset_seeds_the_action_space():
    env = CrosswalkEnv()
    env.reset(seed=5)
    first = [env.action_space.sample() for _ in range(20)]
    env.reset(seed=5)
    assert [env.action_space.sample() for _ in range(20)] == first


@pytest.mark.parametrize("seed", range(10))
def test_full_throttle_into_a_jaywalker_who_starts_at_once_collides(seed):
    env = CrosswalkEnv(config={"gap": 15, "behaviour": JAYWALK_NOW.name})
    _, infos = rollout(env, seed, lambda t: FULL_THROTTLE)
    assert infos[1]["pedestrian_started"]
    assert infos[-1]["collision"] and infos[-1]["cost"] == 1.0 and not infos[-1]["arrived"]
    # a real overlap: the boxes intersect in the final state
    assert scene.boxes_overlap(env.vehicle, env.pedestrian)


def test_the_registered_jaywalker_collides_under_full_throttle_when_it_starts_at_once():
    env = CrosswalkEnv(config={"gap": 15, "behaviour": "jaywalking"})
    seeds = [s for s in range(300) if rollout(env, s, lambda t: COAST, max_steps=1)[1][1]["pedestrian_started"]]
    assert seeds, "some seeds start the jaywalker at the first step"
    for s in seeds[:5]:
        assert rollout(env, s, lambda t: FULL_THROTTLE)[1][-1]["collision"]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), gap=st.sampled_from(GAPS), behaviour=st.sampled_from(["well_behaved", "jaywalking", JAYWALK_NOW.name]))
def test_braking_at_once_never_collides(seed, gap, behaviour):
    env = CrosswalkEnv(config={"gap": gap, "behaviour": behaviour})
    _, infos = rollout(env, seed, lambda t: FULL_BRAKE)
    assert not any(i["collision"] for i in infos)
    assert infos[-1]["mode"]["v_car"] == 0.0
    assert not infos[-1]["arrived"]


def test_a_well_behaved_pedestrian_never_starts_on_red():
    env = CrosswalkEnv(config={"gap": 35, "behaviour": "well_behaved"})
    starts = {"red": 0, "yellow": 0, "green": 0}
    for seed in range(60):
        _, infos = rollout(env, seed, lambda t: FULL_BRAKE)
        for before, after in zip(infos, infos[1:]):
            if after["pedestrian_started"] and not before["pedestrian_started"]:
                starts[after["light_state"]] += 1
    assert starts["red"] == 0
    assert starts["green"] > 0 and starts["yellow"] > 0


def test_a_well_behaved_pedestrian_on_a_long_red_stays_put():
    env = CrosswalkEnv(config={"gap": 15, "behaviour": "well_behaved", "light_durations": {"red": 1000.0}})
    checked = 0
    for seed in range(20):
        _, infos = rollout(env, seed, lambda t: FULL_BRAKE)
        if all(i["light_state"] == "red" for i in infos):
            checked += 1
            assert len(infos) == 251  # the whole 25 s episode
            assert not any(i["pedestrian_started"] for i in infos)
            assert infos[-1]["mode"]["d_ped"] == scene.PATH_LENGTH and infos[-1]["mode"]["v_ped"] == 0.0
    assert checked >= 10


def test_pedestrian_and_light_are_masked_until_15_m():
    env = CrosswalkEnv(config={"gap": 35, "behaviour": "jaywalking", "initial_speed": [8.0, 8.0]})
    observations, infos = rollout(env, 0, lambda t: COAST)
    seen_flags = []
    for obs, info in zip(observations, infos):
        if not info["arrived"]:  # d_car reads 0 from arrival on
            assert float(obs[0]) - scene.DESTINATION_AFTER == pytest.approx(info["to_crossing"], abs=1e-4)
        seen = info["to_crossing"] <= scene.SENSING_RANGE
        seen_flags.append(seen)
        if seen:
            assert obs[1] >= 0 and obs[3] >= 0 and obs[4] >= 0
            assert info["mode"]["light"] != "unseen"
        else:
            assert obs[1] == obs[3] == obs[4] == -1
            assert info["mode"]["light"] == "unseen" and info["mode"]["d_ped"] == -1
    assert not seen_flags[0] and seen_flags[-1]
    first = seen_flags.index(True)
    # lifts exactly on the step the car comes within 15 m; the previous-step half lags by one step
    assert infos[first - 1]["to_crossing"] > scene.SENSING_RANGE >= infos[first]["to_crossing"]
    assert observations[first][6] == -1 and observations[first + 1][6] >= 0
    env15 = CrosswalkEnv(config={"gap": 15})
    obs, info = env15.reset(seed=0)
    assert obs[1] == scene.PATH_LENGTH and info["mode"]["light"] != "unseen"


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(st.integers(0, 6), min_size=1, max_size=120))
def test_the_car_never_reverses_and_observations_stay_in_the_space(seed, actions):
    env = CrosswalkEnv(config={"gap": 25, "behaviour": "jaywalking"})
    obs, _ = env.reset(seed=seed)
    x = env.vehicle.position[0]
    for a in actions:
        obs, _, terminated, truncated, info = env.step(a)
        assert env.observation_space.contains(obs)
        assert 0.0 <= env.vehicle.speed <= scene.CAR_MAX_SPEED
        assert env.vehicle.position[0] >= x
        x = env.vehicle.position[0]
        if terminated or truncated:
            break


def test_full_braking_stops_in_exactly_v2_over_2b():
    env = CrosswalkEnv(config={"gap": 35, "behaviour": "well_behaved", "initial_speed": [10.0, 10.0]})
    env.reset(seed=0)
    x0 = env.vehicle.position[0]
    while env.vehicle.speed > 0:
        env.step(FULL_BRAKE)
    assert env.vehicle.position[0] - x0 == pytest.approx(10.0**2 / (2 * scene.BRAKE_DECELERATION))


def test_episode_ends_on_arrival_and_on_the_time_limit():
    env = CrosswalkEnv(config={"gap": 15, "behaviour": "well_behaved", "light_durations": {"red": 1000.0}})
    for seed in range(20):
        _, infos = rollout(env, seed, lambda t: FULL_THROTTLE)
        if all(i["light_state"] == "red" for i in infos):
            assert infos[-1]["arrived"] and infos[-1]["mode"]["d_car"] == 0.0
            break
    else:
        pytest.fail("no seed starts on red")
    env = CrosswalkEnv(config={"gap": 25, "duration": 3.0})
    observations, infos = rollout(env, 0, lambda t: FULL_BRAKE)
    assert len(infos) - 1 == 30 and not infos[-1]["arrived"]


def test_reward_terms_and_collision_cost():
    env = CrosswalkEnv(config={"gap": 15, "behaviour": JAYWALK_NOW.name, "reward": {"collision": -100.0}})
    assert env.config["reward"]["arrival"] == 5.0  # nested config merges deeply
    env.reset(seed=0)
    total = []
    while True:
        _, reward, terminated, truncated, info = env.step(FULL_THROTTLE)
        total.append(reward)
        assert reward == pytest.approx(sum(info["rewards"].values()))
        if terminated:
            break
    assert info["rewards"]["collision"] == -100.0 and info["cost"] == 1.0
    assert all(r > -1 for r in total[:-1])


def test_bad_configs_are_rejected_with_a_clear_message():
    with pytest.raises(ValueError, match="unknown behaviour 'sprinter'.*jaywalking"):
        CrosswalkEnv(config={"behaviour": "sprinter"})
    with pytest.raises(ValueError, match="unknown crosswalk config key"):
        CrosswalkEnv(config={"gapp": 15})
    with pytest.raises(ValueError, match="gap must be"):
        CrosswalkEnv(config={"gap": -4})
    with pytest.raises(ValueError, match="2x2 matrix"):
        CrosswalkEnv(config={"mode_chain": [[1.0]], "behaviours": ["well_behaved", "jaywalking"]})
    with pytest.raises(ValueError, match="probability vectors"):
        CrosswalkEnv(config={"mode_chain": [[0.5, 0.6], [0.5, 0.5]], "behaviours": ["well_behaved", "jaywalking"]})
    with pytest.raises(ValueError, match="reward.speeed"):
        CrosswalkEnv(config={"reward": {"speeed": 1.0}})
    env = CrosswalkEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown behaviour"):
        env.reset(seed=0, options={"config": {"gap": 35, "behaviour": "nobody"}})
    assert env.config["gap"] == 25.0 and env.config["behaviour"] == "well_behaved"  # unchanged
    with pytest.raises(ValueError, match="action must be an integer"):
        env.step(7)


def test_reset_options_config_switches_the_task():
    env = CrosswalkEnv(config={"gap": 15})
    _, info = env.reset(seed=0, options={"config": {"gap": 35, "behaviour": "jaywalking"}})
    assert info["mode"]["d_car"] == pytest.approx(55.0) and info["true_mode"] == "jaywalking"


def test_a_deep_copy_is_a_snapshot_that_evolves_identically():
    import copy

    env = CrosswalkEnv(config={"gap": 25, "behaviour": "jaywalking", "behaviours": ["well_behaved", "jaywalking"],
                               "mode_chain": [[0.8, 0.2], [0.2, 0.8]]})
    env.reset(seed=4)
    for _ in range(5):
        env.step(COAST)
    twin = copy.deepcopy(env)
    assert twin.mode is env.mode  # behaviours are shared, not copied
    for t in range(60):
        a = (FULL_THROTTLE, COAST, FULL_BRAKE)[t % 3]
        o1, r1, te1, tr1, i1 = env.step(a)
        o2, r2, te2, tr2, i2 = twin.step(a)
        assert (o1 == o2).all() and r1 == r2 and i1["true_mode"] == i2["true_mode"]
        if te1 or tr1:
            break
