"""Sensor noise: bounded, clipped at 0, dropouts of the pedestrian track, and its own random stream."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import runtime  # noqa: F401  (registers the env)

NOISE = {"distance": 0.3, "speed": 0.2, "dropout": 0.1}


def _rollout(seed: int, noise, actions):
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 15, "behaviour": "jaywalking", "sensor_noise": noise})
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for a in actions:
        obs, _, term, trunc, info = env.step(int(a))
        out.append((obs, info))
        if term or trunc:
            break
    return out


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(st.integers(0, 6), min_size=5, max_size=60))
def test_noise_is_bounded_and_leaves_the_world_unchanged(seed, actions):
    noisy = _rollout(seed, NOISE, actions)
    clean = _rollout(seed, None, actions)
    assert len(noisy) == len(clean)
    for (obs, info), (cobs, cinfo) in zip(noisy, clean):
        true = info["true_values"]
        assert true == cinfo["true_values"]  # the pedestrian and the light drew the same numbers
        assert info["collision"] == cinfo["collision"] and info["true_mode"] == cinfo["true_mode"]
        np.testing.assert_allclose(cobs[:5], list(true.values()), rtol=1e-6, atol=1e-5)
        assert abs(obs[0] - true["d_car"]) <= 0.3 + 1e-5 and abs(obs[2] - true["v_car"]) <= 0.2 + 1e-5
        assert obs[0] >= 0 and obs[2] >= 0
        if true["d_ped"] == -1:
            assert obs[1] == -1 and obs[3] == -1  # unseen stays unseen
        elif obs[1] != -1:
            assert abs(obs[1] - true["d_ped"]) <= 0.3 + 1e-5 and abs(obs[3] - true["v_ped"]) <= 0.2 + 1e-5
            assert obs[1] >= 0 and obs[3] >= 0
        assert info["mode"]["d_car"] == pytest.approx(float(obs[0]))


def test_dropouts_lose_the_pedestrian_track_at_about_their_rate():
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 15, "sensor_noise": {"dropout": 0.2}, "duration": 25})
    lost = seen = 0
    for seed in range(20):
        env.reset(seed=seed)
        for _ in range(60):
            _, _, term, trunc, info = env.step(0)  # coast: stay near the crossing for a while
            if info["true_values"]["d_ped"] != -1:
                seen += 1
                lost += info["mode"]["d_ped"] == -1
            if term or trunc:
                break
    assert seen > 200 and 0.13 < lost / seen < 0.27


@pytest.mark.parametrize("bad", [{"distance": -1}, {"dropout": 1.5}, {"distanse": 0.3}, {"speed": float("nan")}])
def test_bad_noise_config_is_rejected(bad):
    with pytest.raises(ValueError):
        gym.make("numerla/Crosswalk-v0", config={"sensor_noise": bad})
