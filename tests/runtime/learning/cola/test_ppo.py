"""The SB3 trainer: the exported `MetaPolicy` is SB3's actor, and its evaluation and curve files."""

from __future__ import annotations

import csv
import io

import numpy as np
import torch

from runtime.learning.cola.policy import NumpyPolicy
from runtime.learning.cola.ppo import PPOConfig, TrainingLog, curve_csv, evaluate, export
from runtime.scenarios.envs import ENVS


def test_export_gives_the_sb3_actors_logits():
    import gymnasium as gym
    from stable_baselines3 import PPO

    rng = np.random.default_rng(3)
    mean, std = rng.normal(size=10), rng.uniform(0.5, 2.0, size=10)
    space = gym.spaces.Box(-np.inf, np.inf, (10,), np.float32)

    class Dummy(gym.Env):
        observation_space, action_space = space, gym.spaces.Discrete(7)

    model = PPO("MlpPolicy", Dummy(), seed=1, device="cpu",
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh))  # fmt: skip
    with torch.no_grad():  # perturb every weight: a fresh head is ~0 and would hide a wrong copy
        for p in model.policy.parameters():
            p.add_(torch.randn_like(p))
    policy = export(model, mean, std, (64, 64))
    obs = rng.normal(size=(50, 10)) * 5
    with torch.no_grad():
        want = model.policy.get_distribution(torch.as_tensor((obs - mean) / std, dtype=torch.float32)).distribution.logits
        got = torch.log_softmax(policy(torch.as_tensor(obs, dtype=torch.float32)), dim=-1)
    np.testing.assert_allclose(got.numpy(), want.numpy(), atol=1e-4)
    frozen = NumpyPolicy.from_torch(policy)  # and the agent's numpy twin agrees
    np.testing.assert_allclose(np.log(frozen.probs(obs)), want.numpy(), atol=1e-4)


def test_evaluate_scores_full_throttle_on_fixed_seeds():
    config, tasks = PPOConfig(eval_episodes=4), ENVS["highway"].tasks(gaps=(15,))
    assert tasks.actions[tasks.full_throttle] == 1.0 and tasks.actions[0] == 0.0
    first = evaluate(lambda obs, rng: tasks.full_throttle, tasks, config, seed=0)
    assert set(first) == {"well_behaved_15", "jaywalking_15"}
    assert first == evaluate(lambda obs, rng: tasks.full_throttle, tasks, config, seed=0)
    coast = evaluate(lambda obs, rng: 0, tasks, config, seed=0)  # never arrives within 25 s: the distance cost
    assert all(coast[k][1] < first[k][1] for k in first)


def test_curve_csv_has_a_row_per_rollout_and_the_full_throttle_line():
    log = TrainingLog(steps=[10, 20], mean_return=[1.0, 2.0], collision_rate=[0.5, 0.4], arrival_rate=[0.5, 0.6],
                      entropy=[1.9, 1.8], eval_steps=[20], eval_collision_rate=[{"a": 0.1}], eval_mean_reward=[{"a": 3.0}],
                      full_throttle={"a": {"collision_rate": 0.4, "mean_reward": 1.0}})  # fmt: skip
    rows = list(csv.reader(io.StringIO(curve_csv(log))))
    assert rows[0] == ["steps", "mean_return", "collision_rate", "arrival_rate", "entropy", "eval_collision_a", "eval_reward_a"]
    assert rows[1][5:] == ["", ""] and rows[2][5:] == ["0.1", "3.0"]
    assert rows[3][0] == "full_throttle" and rows[3][5:] == ["0.4", "1.0"]
