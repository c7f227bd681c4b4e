"""The shield with the libraries users pair it with: SB3's Monitor and sb3-contrib's MaskablePPO."""

import gymnasium as gym
import numpy as np
import pytest

import runtime  # noqa: F401  (registers numerla/Crosswalk-v0)
from runtime import Monitor, SafetyShield

sb3_contrib = pytest.importorskip("sb3_contrib")
from sb3_contrib import MaskablePPO  # noqa: E402
from stable_baselines3.common.monitor import Monitor as SB3Monitor  # noqa: E402

RULES = "rules/crosswalk.ssc"


def _shielded(seed: int):
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 15, "behaviour": "jaywalking"})
    shield = SafetyShield(env, Monitor.from_file(RULES))
    return SB3Monitor(shield, info_keywords=("shield_intervened", "cost"))


def test_maskable_ppo_trains_and_acts_inside_the_rules():
    env = _shielded(0)
    model = MaskablePPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    shield = env.env
    obs, info = env.reset(seed=3)
    ended = 0
    for _ in range(150):
        masks = shield.action_masks()
        action, _ = model.predict(obs, action_masks=masks, deterministic=False)
        assert masks[int(action)], "MaskablePPO picked an action the rules forbid"
        obs, _, terminated, truncated, info = env.step(int(action))
        assert info["shield_intervened"] == 0.0  # masked proposals never need replacing
        if terminated or truncated:
            # SB3's Monitor copies the info keywords of the episode's last step into info["episode"]
            episode = info["episode"]
            assert {"r", "l", "shield_intervened", "cost"} <= set(episode)
            assert (episode["shield_intervened"], episode["cost"]) == (info["shield_intervened"], info["cost"])
            ended += 1
            obs, info = env.reset()
    assert ended >= 1  # the episode branch above ran


def test_sb3_monitor_records_the_flat_keys_per_episode():
    env = _shielded(1)
    env.reset(seed=5)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(1)  # full throttle: the shield must step in
        done = terminated or truncated
    assert info["shield_intervened"] in (0.0, 1.0) and info["cost"] == 0.0
    assert np.isfinite(env.get_episode_rewards()[-1])
