"""Drawing CLO's M K-step fragments from D_z: modes by the forecast belief, starts near the state.

Everything that does not depend on the current state is precomputed once per agent: the body
features of every D_z state (the head model's input), the (N, K) fragment rows and their validity,
the monitor's allowed-action masks of every D_z transition (NUMERLA), and one KD-tree per mode over
the normalised states. A draw is then M multinomial mode picks, one KD-tree query per picked mode,
and fancy indexing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from runtime.learning.cola.clo import Fragments
from runtime.learning.cola.offline_data import OfflineData
from runtime.learning.cola.policy import NumpyPolicy


@dataclass
class _ModeIndex:
    rows: np.ndarray  # D_z rows of this mode that start a fragment
    tree: cKDTree


class FragmentSampler:
    """`sample(obs, mode_weights, m, rng) -> Fragments` over `data` for `policy`'s head model.

    `neighbours` is the pool a fragment start is drawn from (the nearest D_z states of the mode,
    on normalised state); `masks` (N, A) bool are the allowed actions at each D_z transition.
    """

    def __init__(
        self,
        data: OfflineData,
        policy: NumpyPolicy,
        horizon: int,
        neighbours: int = 32,
        masks: np.ndarray | None = None,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if neighbours < 1:
            raise ValueError(f"neighbours must be >= 1, got {neighbours}")
        self.data = data
        self.horizon = horizon
        self.neighbours = neighbours
        # float32: CLO's products run at the features' precision, twice as fast as float64 and
        # ample for a trust-region step (the tests check the maths in float64).
        self.features = policy.features(data.obs).astype(np.float32)  # (N, F)
        self.rows, self.valid = data.fragment_rows(horizon)
        self.masks = masks
        norm = policy.normalise(data.obs)
        self._normalise = policy.normalise
        self.modes = data.modes
        self._index: list[_ModeIndex | None] = []
        for name in data.modes:
            rows = data.indices(name)
            self._index.append(_ModeIndex(rows, cKDTree(norm[rows])) if len(rows) else None)

    def sample(self, obs: np.ndarray, mode_weights: np.ndarray, m: int, rng: np.random.Generator) -> Fragments:
        w = np.asarray(mode_weights, dtype=np.float64)
        w = np.where([ix is not None for ix in self._index], w, 0.0)
        if w.sum() <= 0:
            raise ValueError("no D_z data for any mode with positive weight")
        counts = rng.multinomial(m, w / w.sum())
        x = self._normalise(obs)
        starts = []
        for z, c in enumerate(counts):
            if c == 0:
                continue
            ix = self._index[z]
            assert ix is not None
            k = min(max(self.neighbours, int(c)), len(ix.rows))
            _, nn = ix.tree.query(x, k=k)
            nn = np.atleast_1d(nn)
            starts.append(ix.rows[nn[rng.integers(0, len(nn), size=int(c))]])
        start = np.concatenate(starts)
        rows = self.rows[start]  # (M, K)
        d = self.data
        return Fragments(
            features=self.features[rows],
            actions=d.actions[rows].astype(np.int64),
            behaviour_logp=d.behaviour_logp[rows],
            rewards=d.rewards[rows],
            valid=self.valid[start],
            masks=None if self.masks is None else self.masks[rows],
            rows=rows,
        )
