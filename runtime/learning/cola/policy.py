"""The meta-policy pi(a|s; theta): an MLP on the crosswalk's 10-value state, categorical over 7 actions.

Two views of the same network:

* `MetaPolicy` (torch) is what PPO trains and what `meta_policy.pt` stores.
* `NumpyPolicy` is the frozen network as numpy arrays. The agent's hot path uses it because a
  single-state torch forward costs ~30 us of dispatch overhead, a numpy one a few microseconds.
  It also splits the network into the frozen body (features) and the linear head that CLO adapts.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

if TYPE_CHECKING:  # torch stays out of module import time for `numerla lint`
    import torch

N_OBS = 10
N_ACTIONS = 7
DEFAULT_POLICY_PATH = Path(__file__).resolve().parents[2] / "data" / "meta_policy.pt"


def _torch_module() -> Any:
    import torch
    from torch import nn

    class MetaPolicy(nn.Module):
        """Normalise the state with frozen statistics, then tanh MLP -> 7 logits."""

        def __init__(
            self,
            obs_mean: Sequence[float] | None = None,
            obs_std: Sequence[float] | None = None,
            hidden: Sequence[int] = (64, 64),
        ) -> None:
            super().__init__()
            mean = torch.zeros(N_OBS) if obs_mean is None else torch.as_tensor(obs_mean, dtype=torch.float32)
            std = torch.ones(N_OBS) if obs_std is None else torch.as_tensor(obs_std, dtype=torch.float32)
            self.register_buffer("obs_mean", mean.clone())
            self.register_buffer("obs_std", std.clamp_min(1e-3).clone())
            self.hidden = tuple(int(h) for h in hidden)
            layers: list[nn.Module] = []
            width = N_OBS
            for h in self.hidden:
                layers += [nn.Linear(width, h), nn.Tanh()]
                width = h
            self.body = nn.Sequential(*layers)
            self.head = nn.Linear(width, N_ACTIONS)
            # Small head init: the untrained policy starts near uniform (the usual PPO choice).
            nn.init.orthogonal_(self.head.weight, gain=0.01)
            nn.init.zeros_(self.head.bias)

        def features(self, obs: torch.Tensor) -> torch.Tensor:
            return self.body((obs - self.obs_mean) / self.obs_std)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.head(self.features(obs))

        def distribution(self, obs: torch.Tensor) -> torch.distributions.Categorical:
            return torch.distributions.Categorical(logits=self(obs))

    return MetaPolicy


_META_POLICY_CLASS: Any = None


def meta_policy_class() -> Any:
    """The torch `MetaPolicy` class (built lazily so that importing this module does not load torch)."""
    global _META_POLICY_CLASS
    if _META_POLICY_CLASS is None:
        _META_POLICY_CLASS = _torch_module()
    return _META_POLICY_CLASS


def make_policy(
    obs_mean: Sequence[float] | None = None,
    obs_std: Sequence[float] | None = None,
    hidden: Sequence[int] = (64, 64),
) -> Any:
    return meta_policy_class()(obs_mean, obs_std, hidden)


def save_policy(policy: Any, path: str | Path, meta: dict[str, Any] | None = None) -> None:
    """Write the weights and the training metadata atomically (torch.save into memory, then rename)."""
    import torch

    from numerla_dsl.atomic_write import atomic_write_bytes

    buf = io.BytesIO()
    torch.save(
        {"hidden": list(policy.hidden), "state_dict": policy.state_dict(), "meta": dict(meta or {})}, buf
    )
    atomic_write_bytes(path, buf.getvalue())


def load_policy(path: str | Path | None = None) -> Any:
    """Load a `MetaPolicy` (the shipped one by default), in eval mode."""
    import torch

    target = Path(path) if path is not None else DEFAULT_POLICY_PATH
    if not target.exists():
        raise FileNotFoundError(f"no meta-policy at {target}; run `numerla train` to make one")
    blob = torch.load(target, map_location="cpu", weights_only=False)
    policy = make_policy(hidden=blob["hidden"])
    policy.load_state_dict(blob["state_dict"])
    policy.meta = blob.get("meta", {})
    policy.eval()
    return policy


def log_softmax(logits: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Row-wise log-softmax; disallowed entries (mask False) get -inf and no probability."""
    if mask is not None:
        logits = np.where(mask, logits, -np.inf)
    top = np.max(logits, axis=-1, keepdims=True)
    shifted = logits - top
    return shifted - np.log(np.sum(np.exp(shifted), axis=-1, keepdims=True))


@dataclass
class NumpyPolicy:
    """The frozen network in numpy: `features(obs)` is the body, `head` the (7, h+1) last layer.

    The last column of `head` is the bias, so that logits = [features, 1] @ head.T; CLO adapts this
    matrix and keeps the body fixed (see `runtime.learning.cola.clo`).
    """

    obs_mean: np.ndarray
    obs_std: np.ndarray
    weights: list[np.ndarray]  # body layers, each (out, in)
    biases: list[np.ndarray]
    head: np.ndarray  # (N_ACTIONS, h + 1)

    @classmethod
    def from_torch(cls, policy: Any) -> "NumpyPolicy":
        import torch

        linears = [m for m in policy.body if isinstance(m, torch.nn.Linear)]
        with torch.no_grad():
            head = torch.cat([policy.head.weight, policy.head.bias[:, None]], dim=1)
            return cls(
                obs_mean=policy.obs_mean.numpy().astype(np.float64),
                obs_std=policy.obs_std.numpy().astype(np.float64),
                weights=[m.weight.numpy().astype(np.float64) for m in linears],
                biases=[m.bias.numpy().astype(np.float64) for m in linears],
                head=head.numpy().astype(np.float64),
            )

    @classmethod
    def load(cls, path: str | Path | None = None) -> "NumpyPolicy":
        return cls.from_torch(load_policy(path))

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        return (np.asarray(obs, dtype=np.float64) - self.obs_mean) / self.obs_std

    def features(self, obs: np.ndarray) -> np.ndarray:
        """Body output with a trailing 1 (for the bias): (..., h + 1)."""
        h = self.normalise(obs)
        for w, b in zip(self.weights, self.biases):
            h = np.tanh(h @ w.T + b)
        ones = np.ones(h.shape[:-1] + (1,))
        return np.concatenate([h, ones], axis=-1)

    def logits(self, obs: np.ndarray, head: np.ndarray | None = None) -> np.ndarray:
        return self.features(obs) @ (self.head if head is None else head).T

    def probs(self, obs: np.ndarray, head: np.ndarray | None = None, mask: np.ndarray | None = None) -> np.ndarray:
        return np.exp(log_softmax(self.logits(obs, head), mask))


def policy_fingerprint(policy: NumpyPolicy) -> str:
    """A short hash of the weights: D_z records it, so that data from another policy (whose
    log-probabilities would be the wrong importance-sampling denominators) is refused."""
    import hashlib

    h = hashlib.sha256()
    for arr in (policy.obs_mean, policy.obs_std, *policy.weights, *policy.biases, policy.head):
        h.update(np.ascontiguousarray(arr, dtype=np.float32).tobytes())
    return h.hexdigest()[:16]
