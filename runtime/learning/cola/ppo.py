"""The offline trainer of the meta-policy: stable-baselines3's PPO, exported as a `MetaPolicy`.

theta = argmax E_{z ~ rho_z} J_z(theta): every rollout batch runs one environment per task
(behaviour x gap), so each update sees all modes and gaps equally (rho_z uniform over the tasks).
The tasks are an argument (`tasks.TaskSet`: the scenario's env factory, behaviours, gaps and
actions); this module imports no scenario.

Why SB3: it is a well-kept PPO (clipped surrogate, GAE, truncation bootstrap, reward
normalisation through `VecNormalize`), and the meta-policy the rest of the pipeline needs maps onto
its `MlpPolicy` one to one: the actor is `mlp_extractor.policy_net` (Linear/Tanh layers) and
`action_net` (the linear head CLO adapts), on the state normalised by frozen statistics (an
observation wrapper here, the `obs_mean`/`obs_std` buffers of `MetaPolicy` after export). So
`export` copies the actor's weights into a `MetaPolicy`, and `meta_policy.pt`, the numpy twin and
D_z's behaviour log-probabilities stay exactly what they were (a test checks the logits agree).

The project's first trainer was a ~150-line PPO of its own with a 200k-step budget; its policy
collapsed onto full throttle (greedy actions equal full throttle on every task) and collided more
often than constant full throttle (issue 18). What changed is what a practitioner would do:
reward normalisation, 10 epochs on minibatches of 256, a 3e-4 learning rate and a budget of
`total_steps` that fits `numerla train`'s 15 minutes on 2 cores; the curve and the periodic
evaluation against full throttle are in the PNG and CSV that `numerla train` writes.
"""

from __future__ import annotations

import csv
import io
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from runtime.learning.cola.policy import N_ACTIONS, make_policy
from runtime.learning.cola.tasks import TaskSet

EVAL_SEED = 77_000  # evaluation env seeds EVAL_SEED + i: no reproduce or collect run draws them


@dataclass(frozen=True)
class PPOConfig:
    total_steps: int = 500_000
    rollout_steps: int = 256  # per environment, per update (SB3 `n_steps`)
    epochs: int = 10
    minibatch: int = 256
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    entropy_coef: float = 0.01
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    normalise_reward: bool = True  # SB3 VecNormalize on the return scale (not the observation)
    hidden: tuple[int, ...] = (64, 64)
    norm_warmup_steps: int = 2_000  # random-policy steps that fix the input normalisation
    eval_every: int = 100_000  # steps between evaluations of the sampled policy (0: none)
    eval_episodes: int = 50  # per task, on seeds EVAL_SEED + i, with full throttle beside it


@dataclass
class TrainingLog:
    steps: list[int] = field(default_factory=list)
    mean_return: list[float] = field(default_factory=list)  # over episodes finished in the batch
    collision_rate: list[float] = field(default_factory=list)
    arrival_rate: list[float] = field(default_factory=list)
    entropy: list[float] = field(default_factory=list)
    # periodic evaluation of the sampled policy (what the `rl` row runs) on fixed seeds
    eval_steps: list[int] = field(default_factory=list)
    eval_collision_rate: list[dict[str, float]] = field(default_factory=list)  # task -> rate
    eval_mean_reward: list[dict[str, float]] = field(default_factory=list)
    full_throttle: dict[str, dict[str, float]] = field(default_factory=dict)  # task -> rates, same seeds
    elapsed_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def task_name(behaviour: str, gap: int) -> str:
    return f"{behaviour}_{int(gap)}"


def _obs_statistics(envs: list[Any], steps: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of the state under a random policy: the frozen input normalisation."""
    rows = []
    per_env = max(steps // len(envs), 1)
    for i, env in enumerate(envs):
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        for _ in range(per_env):
            rows.append(obs)
            obs, _, term, trunc, _ = env.step(int(rng.integers(N_ACTIONS)))
            if term or trunc:
                obs, _ = env.reset(seed=int(rng.integers(2**31)))
    arr = np.asarray(rows, dtype=np.float64)
    return arr.mean(axis=0), np.maximum(arr.std(axis=0), 0.1)


def export(model: Any, mean: np.ndarray, std: np.ndarray, hidden: Sequence[int]) -> Any:
    """The SB3 actor as a `MetaPolicy`: same layers, same weights, the normalisation as buffers."""
    import torch

    policy = make_policy(mean, std, hidden)
    src = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    dst = [m for m in policy.body if isinstance(m, torch.nn.Linear)]
    if len(src) != len(dst):
        raise ValueError(f"SB3 actor has {len(src)} hidden layers, MetaPolicy {len(dst)}")
    with torch.no_grad():
        for s, d in zip(src + [model.policy.action_net], dst + [policy.head]):
            d.weight.copy_(s.weight)
            d.bias.copy_(s.bias)
    policy.eval()
    return policy


def evaluate(
    act: Callable[[np.ndarray, np.random.Generator], int], tasks: TaskSet, config: PPOConfig, seed: int
) -> dict[str, tuple[float, float]]:
    """task -> (collision rate, mean reward) of `act(obs, rng)` over `eval_episodes` per task."""
    envs = tasks.make_all()
    names = [task_name(b, g) for b, g in tasks.tasks()]
    out = {}
    try:
        for name, env in zip(names, envs):
            rng = np.random.default_rng([seed, EVAL_SEED])
            collisions, total = 0, 0.0
            for i in range(config.eval_episodes):
                obs, info = env.reset(seed=EVAL_SEED + i)
                while True:
                    obs, r, term, trunc, info = env.step(act(obs, rng))
                    total += float(r)
                    if term or trunc:
                        break
                collisions += bool(info.get("collision"))
            out[name] = (collisions / config.eval_episodes, total / config.eval_episodes)
    finally:
        for env in envs:
            env.close()
    return out


def sampled_actor(policy: Any) -> Callable[[np.ndarray, np.random.Generator], int]:
    """The `rl` row's action rule: sample from the exported policy's distribution."""
    from runtime.learning.cola.policy import NumpyPolicy

    frozen = NumpyPolicy.from_torch(policy)

    def act(obs: np.ndarray, rng: np.random.Generator) -> int:
        p = frozen.probs(obs)
        return int(rng.choice(N_ACTIONS, p=p / p.sum()))

    return act


def train(
    tasks: TaskSet,
    config: PPOConfig = PPOConfig(),
    seed: int = 0,
    progress: Callable[[int, dict[str, float]], None] | None = None,
) -> tuple[Any, TrainingLog]:
    """Train a `MetaPolicy` on every task of `tasks` from `seed`; returns (policy, log).
    `progress(steps_done, stats)` is called after each rollout."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    rng = np.random.default_rng(seed)
    envs = tasks.make_all()
    mean, std = _obs_statistics(envs, config.norm_warmup_steps, rng)
    space = gym.spaces.Box(-np.inf, np.inf, mean.shape, np.float32)

    def normalised(env: Any) -> Any:
        return gym.wrappers.TransformObservation(env, lambda o: ((o - mean) / std).astype(np.float32), space)

    venv: Any = VecMonitor(DummyVecEnv([lambda e=e: normalised(e) for e in envs]), info_keywords=("collision", "arrived"))
    if config.normalise_reward:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=config.gamma)
    venv.seed(seed)
    model = PPO(
        "MlpPolicy", venv, n_steps=config.rollout_steps, batch_size=config.minibatch, n_epochs=config.epochs,
        learning_rate=config.lr, gamma=config.gamma, gae_lambda=config.gae_lambda, clip_range=config.clip,
        ent_coef=config.entropy_coef, vf_coef=config.value_coef, max_grad_norm=config.max_grad_norm,
        seed=seed, device="cpu",
        policy_kwargs=dict(net_arch=dict(pi=list(config.hidden), vf=list(config.hidden)), activation_fn=torch.nn.Tanh),
    )  # fmt: skip
    log = TrainingLog()
    if config.eval_every > 0:
        full = evaluate(lambda obs, rng: tasks.full_throttle, tasks, config, seed)
        log.full_throttle = {k: {"collision_rate": c, "mean_reward": r} for k, (c, r) in full.items()}

    class _Log(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.finished: list[tuple[float, bool, bool]] = []
            self.next_eval = config.eval_every

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.finished.append((info["episode"]["r"], bool(info["collision"]), bool(info["arrived"])))
            return True

        def _on_rollout_end(self) -> None:
            f = np.asarray(self.finished, dtype=np.float64).reshape(-1, 3)
            self.finished = []
            with torch.no_grad():  # of the policy that collected this rollout
                obs = torch.as_tensor(self.model.rollout_buffer.observations.reshape(-1, mean.shape[0]))
                entropy = float(self.model.policy.get_distribution(obs).entropy().mean())
            stats = {
                "mean_return": float(f[:, 0].mean()) if len(f) else float("nan"),
                "collision_rate": float(f[:, 1].mean()) if len(f) else float("nan"),
                "arrival_rate": float(f[:, 2].mean()) if len(f) else float("nan"),
                "entropy": entropy,
                "episodes": float(len(f)),
            }
            log.steps.append(int(self.num_timesteps))
            for key in ("mean_return", "collision_rate", "arrival_rate", "entropy"):
                getattr(log, key).append(stats[key])
            if config.eval_every > 0 and self.num_timesteps >= self.next_eval:
                self.next_eval += config.eval_every
                _evaluate_into(log, export(self.model, mean, std, config.hidden), tasks, config, seed, int(self.num_timesteps))
            if progress is not None:
                progress(int(self.num_timesteps), stats)

    start = time.perf_counter()
    model.learn(config.total_steps, callback=_Log())
    log.elapsed_s = time.perf_counter() - start
    venv.close()
    policy = export(model, mean, std, config.hidden)
    if config.eval_every > 0 and (not log.eval_steps or log.eval_steps[-1] != log.steps[-1]):
        _evaluate_into(log, policy, tasks, config, seed, log.steps[-1])
    return policy, log


def _evaluate_into(log: TrainingLog, policy: Any, tasks: TaskSet, config: PPOConfig, seed: int, steps: int) -> None:
    result = evaluate(sampled_actor(policy), tasks, config, seed)
    log.eval_steps.append(steps)
    log.eval_collision_rate.append({k: c for k, (c, _) in result.items()})
    log.eval_mean_reward.append({k: r for k, (_, r) in result.items()})


def curve_csv(log: TrainingLog) -> str:
    """The learning curve as CSV: one row per rollout, the evaluation columns where one ran."""
    tasks = sorted(log.full_throttle or (log.eval_collision_rate[0] if log.eval_collision_rate else {}))
    evals = dict(zip(log.eval_steps, zip(log.eval_collision_rate, log.eval_mean_reward)))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["steps", "mean_return", "collision_rate", "arrival_rate", "entropy"]
               + [f"eval_collision_{t}" for t in tasks] + [f"eval_reward_{t}" for t in tasks])  # fmt: skip
    for i, s in enumerate(log.steps):
        row: list[Any] = [s, log.mean_return[i], log.collision_rate[i], log.arrival_rate[i], log.entropy[i]]
        if s in evals:
            col, rew = evals[s]
            row += [col[t] for t in tasks] + [rew[t] for t in tasks]
        else:
            row += [""] * (2 * len(tasks))
        w.writerow(row)
    if log.full_throttle:
        w.writerow(["full_throttle", "", "", "", ""] + [log.full_throttle[t]["collision_rate"] for t in tasks]
                   + [log.full_throttle[t]["mean_reward"] for t in tasks])  # fmt: skip
    return buf.getvalue()


def plot_learning_curve(log: TrainingLog, path: Any, title: str = "meta-policy training (PPO)") -> None:
    """Training return and rates against environment steps, and the periodic evaluation's collision
    rate per task beside constant full throttle's on the same seeds, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from numerla_dsl.atomic_write import atomic_write_bytes

    def smooth(values: list[float], window: int = 10) -> np.ndarray:
        v = np.asarray(values, dtype=np.float64)
        out = np.empty_like(v)
        for i in range(len(v)):
            chunk = v[max(0, i - window + 1) : i + 1]
            chunk = chunk[np.isfinite(chunk)]
            out[i] = chunk.mean() if len(chunk) else np.nan
        return out

    panels = 3 if log.eval_steps else 2
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 3.8))
    ax1, ax2 = axes[0], axes[1]
    ax1.plot(log.steps, log.mean_return, color="tab:blue", alpha=0.3, lw=0.8)
    ax1.plot(log.steps, smooth(log.mean_return), color="tab:blue", label="mean episode return (10-rollout mean)")
    ax1.set_ylabel("mean episode return (training)")
    for values, name, color in ((log.collision_rate, "collision rate", "tab:red"), (log.arrival_rate, "arrival rate", "tab:green")):
        ax2.plot(log.steps, values, color=color, alpha=0.3, lw=0.8)
        ax2.plot(log.steps, smooth(values), color=color, label=f"{name} (training)")
    ax2.set_ylim(-0.02, 1.02)
    if log.eval_steps:
        ax3 = axes[2]
        colours = plt.get_cmap("tab10")
        for i, task in enumerate(sorted(log.eval_collision_rate[0])):
            ax3.plot(log.eval_steps, [e[task] for e in log.eval_collision_rate], marker="o", ms=3, color=colours(i), label=task)
            if task in log.full_throttle:
                ax3.axhline(log.full_throttle[task]["collision_rate"], color=colours(i), ls=":", lw=1)
        ax3.set_ylim(-0.02, 1.02)
        ax3.set_title("evaluation, sampled policy (dotted: full throttle)", fontsize=9)
        ax3.set_ylabel("collision rate")
    from matplotlib.ticker import FuncFormatter

    for ax in axes:
        ax.set_xlabel("environment steps")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
    fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
