"""The offline trainer of the meta-policy: a compact PPO (clipped surrogate, GAE) in plain torch.

theta = argmax E_{z ~ rho_z} J_z(theta): every rollout batch runs one environment per task
(behaviour x gap), so each update sees all modes and gaps equally (rho_z uniform over the tasks).

Why our own PPO rather than stable-baselines3: the meta-policy must be exactly `MetaPolicy` (frozen
input normalisation, a linear head that CLO adapts, the numpy twin the agent runs), and D_z needs the
behaviour log-probabilities of that very network. SB3 would be a heavy extra dependency whose
policy classes we would have to unwrap for both; the algorithm itself is ~150 lines.

The budget is deliberately modest (the default 200k steps take about a minute on one core: 48 s measured): the
paper's RL baseline is a decent but imperfect driver (it collides in 25-72% of episodes), and the
point of COLA and NUMERLA is what they add on top of it.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from runtime.cola.policy import N_ACTIONS, N_OBS, make_policy
from runtime.crosswalk.behaviours import KNOWN_MODES


@dataclass(frozen=True)
class PPOConfig:
    total_steps: int = 200_000
    rollout_steps: int = 256  # per environment, per update
    epochs: int = 4
    minibatch: int = 512
    lr: float = 1e-3
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    entropy_coef: float = 0.01
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden: tuple[int, ...] = (64, 64)
    gaps: tuple[int, ...] = (15, 25, 35)
    behaviours: tuple[str, ...] = KNOWN_MODES
    norm_warmup_steps: int = 2_000  # random-policy steps that fix the input normalisation
    env: str = "highway"  # runtime.envs.ENVS key: the simulator it trains on


@dataclass
class TrainingLog:
    steps: list[int] = field(default_factory=list)
    mean_return: list[float] = field(default_factory=list)  # over episodes finished in the batch
    collision_rate: list[float] = field(default_factory=list)
    arrival_rate: list[float] = field(default_factory=list)
    entropy: list[float] = field(default_factory=list)
    elapsed_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def make_task_envs(gaps: Sequence[int], behaviours: Sequence[str], env: str = "highway") -> list[Any]:
    from runtime.envs import get_env

    choice = get_env(env)
    return [choice.make(int(g), b, **dict(choice.several_per_process)) for b in behaviours for g in gaps]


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


def train(
    config: PPOConfig = PPOConfig(),
    seed: int = 0,
    progress: Callable[[int, dict[str, float]], None] | None = None,
) -> tuple[Any, TrainingLog]:
    """Train a `MetaPolicy` from `seed`; returns (policy, log). `progress(steps_done, stats)` is
    called after each update."""
    import torch
    from torch import nn

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    envs = make_task_envs(config.gaps, config.behaviours, config.env)
    for i, env in enumerate(envs):
        env.action_space.seed(seed + i)
    mean, std = _obs_statistics(envs, config.norm_warmup_steps, rng)
    policy = make_policy(mean, std, config.hidden)
    value = nn.Sequential(
        nn.Linear(N_OBS, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 1)
    )
    obs_mean = torch.as_tensor(mean, dtype=torch.float32)
    obs_std = torch.as_tensor(std, dtype=torch.float32)

    def v_of(x: torch.Tensor) -> torch.Tensor:
        return value((x - obs_mean) / obs_std).squeeze(-1)

    opt = torch.optim.Adam(list(policy.parameters()) + list(value.parameters()), lr=config.lr, eps=1e-5)
    n_env, T = len(envs), config.rollout_steps
    batch = n_env * T
    updates = max(config.total_steps // batch, 1)
    obs = np.stack([env.reset(seed=int(rng.integers(2**31)))[0] for env in envs]).astype(np.float32)
    ep_ret = np.zeros(n_env)
    log = TrainingLog()
    start = time.perf_counter()

    buf_obs = np.zeros((T, n_env, N_OBS), np.float32)
    buf_act = np.zeros((T, n_env), np.int64)
    buf_logp = np.zeros((T, n_env), np.float32)
    buf_rew = np.zeros((T, n_env), np.float32)
    buf_done = np.zeros((T, n_env), np.float32)  # terminated (no bootstrap)
    buf_end = np.zeros((T, n_env), np.float32)  # terminated or truncated (episode boundary)
    buf_val = np.zeros((T + 1, n_env), np.float32)
    buf_next_val = np.zeros((T, n_env), np.float32)  # bootstrap value at truncation

    for update in range(updates):
        frac = 1.0 - update / updates
        for g in opt.param_groups:
            g["lr"] = config.lr * frac
        finished: list[tuple[float, bool, bool]] = []
        for t in range(T):
            with torch.no_grad():
                x = torch.as_tensor(obs)
                dist = policy.distribution(x)
                a = dist.sample()
                buf_logp[t] = dist.log_prob(a).numpy()
                buf_val[t] = v_of(x).numpy()
            buf_obs[t] = obs
            buf_act[t] = a.numpy()
            for i, env in enumerate(envs):
                o, r, term, trunc, info = env.step(int(buf_act[t, i]))
                buf_rew[t, i] = r
                buf_done[t, i] = float(term)
                buf_end[t, i] = float(term or trunc)
                buf_next_val[t, i] = 0.0
                ep_ret[i] += r
                if term or trunc:
                    if trunc and not term:
                        with torch.no_grad():
                            buf_next_val[t, i] = float(v_of(torch.as_tensor(o, dtype=torch.float32)[None])[0])
                    finished.append((ep_ret[i], bool(info.get("collision")), bool(info.get("arrived"))))
                    ep_ret[i] = 0.0
                    o, _ = env.reset(seed=int(rng.integers(2**31)))
                obs[i] = o
        with torch.no_grad():
            buf_val[T] = v_of(torch.as_tensor(obs)).numpy()
        # GAE; at an episode end the next value is 0 (terminated) or the truncation bootstrap.
        adv = np.zeros((T, n_env), np.float32)
        last = np.zeros(n_env, np.float32)
        for t in reversed(range(T)):
            nxt = np.where(buf_end[t] > 0, buf_next_val[t], buf_val[t + 1])
            delta = buf_rew[t] + config.gamma * nxt - buf_val[t]
            last = delta + config.gamma * config.gae_lambda * (1.0 - buf_end[t]) * last
            adv[t] = last
        ret = adv + buf_val[:T]

        b_obs = torch.as_tensor(buf_obs.reshape(batch, N_OBS))
        b_act = torch.as_tensor(buf_act.reshape(batch))
        b_logp = torch.as_tensor(buf_logp.reshape(batch))
        b_adv = torch.as_tensor(adv.reshape(batch))
        b_ret = torch.as_tensor(ret.reshape(batch))
        entropies = []
        for _ in range(config.epochs):
            perm = torch.as_tensor(rng.permutation(batch))
            for lo in range(0, batch, config.minibatch):
                idx = perm[lo : lo + config.minibatch]
                dist = policy.distribution(b_obs[idx])
                logp = dist.log_prob(b_act[idx])
                a_mb = b_adv[idx]
                a_mb = (a_mb - a_mb.mean()) / (a_mb.std() + 1e-8)
                ratio = (logp - b_logp[idx]).exp()
                pg = -torch.min(ratio * a_mb, ratio.clamp(1 - config.clip, 1 + config.clip) * a_mb).mean()
                vloss = (v_of(b_obs[idx]) - b_ret[idx]).pow(2).mean()
                ent = dist.entropy().mean()
                loss = pg + config.value_coef * vloss - config.entropy_coef * ent
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(list(policy.parameters()) + list(value.parameters()), config.max_grad_norm)
                opt.step()
                entropies.append(ent.item())
        done_steps = (update + 1) * batch
        stats = {
            "mean_return": float(np.mean([f[0] for f in finished])) if finished else float("nan"),
            "collision_rate": float(np.mean([f[1] for f in finished])) if finished else float("nan"),
            "arrival_rate": float(np.mean([f[2] for f in finished])) if finished else float("nan"),
            "entropy": float(np.mean(entropies)),
            "episodes": float(len(finished)),
        }
        log.steps.append(done_steps)
        log.mean_return.append(stats["mean_return"])
        log.collision_rate.append(stats["collision_rate"])
        log.arrival_rate.append(stats["arrival_rate"])
        log.entropy.append(stats["entropy"])
        if progress is not None:
            progress(done_steps, stats)
    log.elapsed_s = time.perf_counter() - start
    for env in envs:
        env.close()
    policy.eval()
    return policy, log


def plot_learning_curve(log: TrainingLog, path: Any, title: str = "meta-policy training (PPO)") -> None:
    """Mean episode return and collision / arrival rates against environment steps, as a PNG."""
    import io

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

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    ax1.plot(log.steps, log.mean_return, color="tab:blue", alpha=0.3, lw=0.8)
    ax1.plot(log.steps, smooth(log.mean_return), color="tab:blue", label="mean episode return (10-update mean)")
    ax1.set_xlabel("environment steps")
    ax1.set_ylabel("mean episode return")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    for values, name, color in ((log.collision_rate, "collision rate", "tab:red"), (log.arrival_rate, "arrival rate", "tab:green")):
        ax2.plot(log.steps, values, color=color, alpha=0.3, lw=0.8)
        ax2.plot(log.steps, smooth(values), color=color, label=name)
    ax2.set_xlabel("environment steps")
    ax2.set_ylim(-0.02, 1.02)
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    from matplotlib.ticker import FuncFormatter

    for ax in (ax1, ax2):
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
    fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
