"""numerla/SumoCrosswalk-v0: the crosswalk on Eclipse SUMO, with SUMO's pedestrians, signal and collisions."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from runtime.scenarios.crosswalk.env import ACTIONS, LIGHT_NAMES, OBS_NAMES, CrosswalkEnv

BRAKE, COAST, FULL = 4, 0, 1


def run(env, action, seed, until=None):
    """Step `action` from reset(seed) to the episode's end; the list of (obs, info) per step."""
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    while True:
        obs, _, terminated, truncated, info = env.step(action)
        out.append((obs, info))
        if terminated or truncated or (until is not None and until(info)):
            return out


def test_the_gymnasium_api_holds(make_env):
    env = make_env(render_mode="rgb_array")
    check_env(env, skip_render_check=False)


def test_the_registered_env_has_the_highway_envs_spaces_and_mode_keys(make_env):
    env = gym.make("numerla/SumoCrosswalk-v0", config={"gap": 25})
    try:
        highway = CrosswalkEnv(config={"gap": 25})
        assert env.observation_space == highway.observation_space
        assert env.action_space == highway.action_space
        obs, info = env.reset(seed=0)
        _, highway_info = highway.reset(seed=0)
        assert set(info["mode"]) == set(highway_info["mode"]) and obs.shape == (len(OBS_NAMES),)
        assert info["mode"]["light"] == highway_info["mode"]["light"] == "unseen"
        assert obs[1] == obs[3] == obs[4] == -1.0 and obs[0] == highway_info["mode"]["d_car"] == 45.0
    finally:
        env.close()


def test_pedestrian_and_light_stay_masked_until_the_car_is_within_15_m(make_env):
    env = make_env(gap=35, behaviour="jaywalking")
    for obs, info in run(env, FULL, seed=3):
        seen = info["to_crossing"] <= 15.0
        assert (info["mode"]["light"] != "unseen") == seen
        assert (obs[1] == -1.0) == (not seen) and (obs[3] == -1.0) == (not seen)
        assert info["mode"]["light"] in LIGHT_NAMES
        if seen:
            assert 0.0 <= obs[1] <= 10.0 and obs[3] >= 0.0
            assert info["mode"]["light"] == info["light_state"]


def test_a_well_behaved_pedestrian_waits_on_red_and_crosses_on_green(make_env):
    env = make_env(gap=35, behaviour="well_behaved")  # the car brakes to a stop far from the crossing
    checked = 0
    for seed in range(12):
        steps = run(env, BRAKE, seed, until=lambda info: env.pedestrian_arrived)
        lights = [info["light_state"] for _, info in steps]
        started = [info["pedestrian_started"] for _, info in steps]
        first_green = lights.index("green")
        assert not any(started[: max(first_green - 1, 0)]), "it stepped onto the crossing before green"
        on_crossing = started.index(True)
        assert lights[on_crossing - 1] == "green" or lights[on_crossing] == "green"
        if lights[0] == "red":
            checked += 1
            red = [info for _, info in steps if info["light_state"] == "red" and not info["pedestrian_started"]]
            assert all(info["pedestrian_position"][1] < env.near_kerb for info in red)  # still on the sidewalk
        assert env.pedestrian_arrived and env.d_ped == 0.0  # and it reached the far sidewalk
    assert checked >= 2


def test_a_jaywalker_crosses_against_the_red(make_env):
    env = make_env(gap=35, behaviour="jaywalking")
    on_red = 0
    for seed in range(20):
        steps = run(env, BRAKE, seed, until=lambda info: info["pedestrian_started"])
        on_red += steps[-1][1]["pedestrian_started"] and steps[-1][1]["light_state"] == "red"
    assert on_red >= 3


def test_driving_through_a_crossing_pedestrian_is_a_collision_both_checks_see(make_env):
    env = make_env(gap=35, behaviour="well_behaved")
    hits = 0
    for seed in range(12):
        obs, info = run(env, COAST, seed)[-1]  # coasting at 6-10 m/s reaches the crossing as it walks
        check = info["collision_check"]
        if info["collision"]:
            hits += 1
            assert check["sumo"] and check["geometric"] and info["cost"] == 1.0 and not info["arrived"]
            x, y = info["pedestrian_position"]
            assert abs(x - env.crossing_x) <= 1.5 and env.near_kerb < y < env.far_kerb  # on the crossing
        else:
            assert not check["sumo"]
    assert hits >= 3


def test_full_throttle_clears_ahead_of_sumos_pedestrians(make_env):
    env = make_env(gap=25, behaviour="well_behaved")
    for seed in range(5):
        obs, info = run(env, FULL, seed)[-1]
        assert info["arrived"] and not info["collision"] and obs[0] == 0.0


@pytest.mark.parametrize("behaviour", ["well_behaved", "jaywalking"])
def test_the_same_seed_gives_the_same_episode(make_env, behaviour):
    env = make_env(gap=25, behaviour=behaviour)
    rng = np.random.default_rng(0)
    actions = [int(a) for a in rng.integers(len(ACTIONS), size=250)]

    def episode(seed):
        obs, info = env.reset(seed=seed)
        trace = [obs]
        for a in actions:
            obs, r, terminated, truncated, info = env.step(a)
            trace.append(np.append(obs, r))
            if terminated or truncated:
                break
        return np.concatenate(trace)

    a, b, c = episode(7), episode(8), episode(7)
    assert np.array_equal(a, c)
    assert a.shape != b.shape or not np.array_equal(a, b)


def test_a_second_libsumo_env_in_the_process_is_refused_and_traci_is_the_way(make_env):
    first = make_env()
    first.reset(seed=0)
    second = make_env()
    with pytest.raises(RuntimeError, match="one simulation per process"):
        second.reset(seed=0)
    other = make_env(connection="traci")
    obs_traci, _ = other.reset(seed=5)
    obs_libsumo, _ = first.reset(seed=5)
    assert np.array_equal(obs_traci, obs_libsumo)  # the same simulation either way
    first.close()
    second.reset(seed=0)  # free again


def test_bad_config_is_refused_with_the_choices(make_env):
    with pytest.raises(ValueError, match="no SUMO pedestrian type"):
        make_env(behaviour="runner")
    with pytest.raises(ValueError, match="unknown SUMO crosswalk config key"):
        make_env(light_durations={"red": 1})
    with pytest.raises(ValueError, match="gap"):
        make_env(gap=100)


def test_render_draws_a_top_view(make_env):
    env = make_env(render_mode="rgb_array", gap=15)
    env.reset(seed=0)
    for _ in range(10):
        env.step(FULL)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[1] > 400
    assert frame.std() > 10  # not a blank image


def test_a_chosen_start_time_holds_the_jaywalker_on_the_sidewalk_until_then(make_env):
    env = make_env(gap=35, behaviour="jaywalking", start_time=3.0)
    for seed in range(3):
        steps = run(env, BRAKE, seed, until=lambda info: info["pedestrian_started"])
        left = [info["time"] for _, info in steps if info["pedestrian_position"][1] > -3.0]
        assert steps[-1][1]["pedestrian_started"] and min(left) >= 3.0  # it stood still until 3 s
    with pytest.raises(ValueError, match="start_time"):
        make_env(start_time=-1.0)
