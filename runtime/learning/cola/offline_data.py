"""D_z: per known mode, transitions of the behaviour policy with its log-probabilities.

This is the off-policy data that CLO reuses (the paper's {D_z}). The behaviour mu is the meta-policy,
optionally widened by exploration options (the shipped copy: "brake for a while", see `collect`).
Each transition stores the state, the action, log mu(a|s) of the behaviour that chose it, the reward, the next state, whether the
episode ended, the rule-mode features (`info["mode"]`, light as its observation code) and the true
mode in force. Transitions are stored episode after episode, so a K-step fragment starting at row i
is rows i..i+K-1 up to the first episode end.

Stored as one compressed `.npz` (float32 / small ints) so that the shipped copy stays small.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

if TYPE_CHECKING:
    from runtime.learning.cola.tasks import TaskSet

DEFAULT_DATA_PATH = Path(__file__).resolve().parents[2] / "data" / "offline_data.npz"
MODE_COLUMNS = ("d_car", "v_car", "d_ped", "v_ped", "light")
LIGHT_CODES = {"unseen": -1.0, "red": 0.0, "yellow": 1.0, "green": 2.0}

# The "brake for a while" exploration option of `collect` (see its docstring).
HOLD_RANGE = 25.0  # [m] to the crossing line: holds start only this close (sensing is at 15 m)
HOLD_STEPS = (5, 15)  # hold length in steps (0.5-1.5 s: ~1 s of full braking stops the car)
HOLD_COVER = 0.1  # the meta-policy's share during a hold (coverage for importance sampling)

_ARRAYS = (
    "obs", "actions", "behaviour_logp", "rewards", "next_obs", "done", "terminated",
    "rule_mode", "true_mode", "data_mode", "gap", "episode",
)  # fmt: skip


@dataclass
class OfflineData:
    modes: tuple[str, ...]  # the known modes; `true_mode` / `data_mode` index into this
    mode_columns: tuple[str, ...]  # column names of `rule_mode`
    obs: np.ndarray  # (N, 10) float32
    actions: np.ndarray  # (N,) int8
    behaviour_logp: np.ndarray  # (N,) float32, log mu(a|s)
    rewards: np.ndarray  # (N,) float32
    next_obs: np.ndarray  # (N, 10) float32
    done: np.ndarray  # (N,) bool: the episode ended here (terminated or truncated)
    terminated: np.ndarray  # (N,) bool: arrival or collision
    rule_mode: np.ndarray  # (N, C) float32: info["mode"] at s (light as -1..2)
    true_mode: np.ndarray  # (N,) int8: the mode in force at s
    data_mode: np.ndarray  # (N,) int8: the D_z the transition belongs to (the task's behaviour)
    gap: np.ndarray  # (N,) int16
    episode: np.ndarray  # (N,) int32, global episode index
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.actions)

    def indices(self, mode: str) -> np.ndarray:
        """Rows of D_z for `mode`."""
        return np.flatnonzero(self.data_mode == self.modes.index(mode))

    def fragment_rows(self, horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """(N, K) row index of step k of the fragment starting at each row, and (N, K) validity
        (False from the step after the episode's last transition on)."""
        n = len(self)
        rows = np.minimum(np.arange(n)[:, None] + np.arange(horizon)[None, :], n - 1)
        # steps k >= 1 are valid only if no episode end occurred at rows i..i+k-1
        ended = np.zeros((n, horizon), dtype=bool)
        for k in range(1, horizon):
            ended[:, k] = ended[:, k - 1] | self.done[rows[:, k - 1]]
        beyond = (np.arange(n)[:, None] + np.arange(horizon)[None, :]) >= n
        return rows, ~(ended | beyond)

    def rule_mode_dicts(self, rows: np.ndarray) -> list[dict[str, Any]]:
        """The rule modes of `rows` as `info["mode"]`-style dicts (light by name)."""
        names = {v: k for k, v in LIGHT_CODES.items()}
        out = []
        for r in np.asarray(rows).ravel():
            d: dict[str, Any] = {c: float(v) for c, v in zip(self.mode_columns, self.rule_mode[r])}
            if "light" in d:
                d["light"] = names.get(d["light"], "unseen")
            out.append(d)
        return out

    # ------------------------------------------------------------------ storage
    def save(self, path: str | Path) -> None:
        from numerla_dsl.atomic_write import atomic_write_bytes

        buf = io.BytesIO()
        header = {"modes": list(self.modes), "mode_columns": list(self.mode_columns), "meta": self.meta}
        np.savez_compressed(buf, header=np.array(json.dumps(header)), **{k: getattr(self, k) for k in _ARRAYS})
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path | None = None) -> "OfflineData":
        target = Path(path) if path is not None else DEFAULT_DATA_PATH
        if not target.exists():
            raise FileNotFoundError(f"no offline data at {target}; run `numerla collect` to make it")
        with np.load(target, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in _ARRAYS}
        return cls(tuple(header["modes"]), tuple(header["mode_columns"]), meta=header.get("meta", {}), **arrays)


def rule_mode_row(mode: dict[str, Any], columns: Sequence[str] = MODE_COLUMNS) -> list[float]:
    return [LIGHT_CODES.get(mode[c], -1.0) if c == "light" else float(mode[c]) for c in columns]


def collect(
    policy: Any,
    tasks: "TaskSet",
    episodes_per_task: int = 60,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    exploration: float = 0.0,
    brake_hold: float = 0.0,
) -> OfflineData:
    """Run the meta-policy (a `NumpyPolicy`, sampling) on every (mode, gap) task of `tasks` and
    record D_z. The tasks (`tasks.TaskSet`) are the scenario's: its env factory, known modes, gaps,
    the throttle of each action, its full-braking actions and the distance to its crossing line.

    `exploration` > 0 tilts each episode's policy by a random per-episode bias
    `beta * throttle(a)`, `beta ~ U(-exploration, exploration)`, from a random onset step
    (uniform in 0..39) on: some episodes brake more, some speed more, each consistently from the
    onset, so D_z holds "drive as usual, then brake" from the same states the agent meets. The stored log-probabilities are those of
    the tilted policy actually used, so importance sampling stays exact; the tilt only widens what
    D_z covers (a meta-policy that brakes hard 2% of the time almost never shows a full stop,
    which is exactly what CLO has to be able to evaluate).

    `brake_hold` > 0 is the "brake for a while" option: at each step within `HOLD_RANGE` m of the
    crossing line (and not already holding), an independent coin with this probability starts a
    hold of `HOLD_STEPS` steps (uniform) on full braking (one of `tasks.brakes`); during a hold the behaviour is
    `mu = (1 - HOLD_COVER) onehot(brake) + HOLD_COVER pi_theta`. The coin and the hold's length are
    drawn before the action and independently of the environment, so `mu(a | s, hold state)` is the
    true behaviour probability and the stored log-probabilities keep CLO's ratio pi'/mu exact; the
    HOLD_COVER share of the meta-policy keeps mu > 0 wherever pi' > 0 (coverage). Why: whether a
    moving car avoids a walking pedestrian is decided by ~1 s of steady braking, which the
    meta-policy (full brake ~0.1% of steps) essentially never shows.
    """
    from runtime.learning.cola.policy import log_softmax

    names = tuple(tasks.behaviours)
    gaps = tuple(tasks.gaps)
    throttle = np.asarray(tasks.actions, dtype=np.float64)
    rng = np.random.default_rng(seed)
    cols: dict[str, list[Any]] = {k: [] for k in _ARRAYS}
    episode = 0
    for zi, mode in enumerate(names):
        for gap in gaps:
            sim = tasks.make(int(gap), mode)
            for _ in range(episodes_per_task):
                obs, info = sim.reset(seed=int(rng.integers(2**31)))
                tilt = float(rng.uniform(-exploration, exploration)) * throttle if exploration > 0 else 0.0
                onset = int(rng.integers(0, 40)) if exploration > 0 else 0
                t = hold = 0
                held = tasks.brakes[0]
                while True:
                    logp = log_softmax(policy.logits(obs) + (tilt if t >= onset else 0.0))
                    t += 1
                    near = tasks.crossing_distance(obs) < HOLD_RANGE
                    if brake_hold > 0 and hold == 0 and near and rng.random() < brake_hold:
                        hold = int(rng.integers(HOLD_STEPS[0], HOLD_STEPS[1] + 1))
                        held = int(rng.choice(tasks.brakes))
                    if hold > 0:
                        mu = HOLD_COVER * np.exp(logp)
                        mu[held] += 1.0 - HOLD_COVER
                        logp = np.log(mu / mu.sum())
                        hold -= 1
                    a = int(rng.choice(len(logp), p=np.exp(logp)))
                    nxt, r, term, trunc, nxt_info = sim.step(a)
                    cols["obs"].append(obs)
                    cols["actions"].append(a)
                    cols["behaviour_logp"].append(logp[a])
                    cols["rewards"].append(r)
                    cols["next_obs"].append(nxt)
                    cols["done"].append(term or trunc)
                    cols["terminated"].append(term)
                    cols["rule_mode"].append(rule_mode_row(info["mode"]))
                    cols["true_mode"].append(names.index(info["true_mode"]) if info["true_mode"] in names else -1)
                    cols["data_mode"].append(zi)
                    cols["gap"].append(gap)
                    cols["episode"].append(episode)
                    obs, info = nxt, nxt_info
                    if term or trunc:
                        break
                episode += 1
                if progress is not None:
                    progress(episode)
            sim.close()
    dtypes = {
        "obs": np.float32, "actions": np.int8, "behaviour_logp": np.float32, "rewards": np.float32,
        "next_obs": np.float32, "done": bool, "terminated": bool, "rule_mode": np.float32,
        "true_mode": np.int8, "data_mode": np.int8, "gap": np.int16, "episode": np.int32,
    }  # fmt: skip
    arrays = {k: np.asarray(v, dtype=dtypes[k]) for k, v in cols.items()}
    from runtime.learning.cola.policy import policy_fingerprint

    meta = {
        "seed": seed,
        "episodes_per_task": episodes_per_task,
        "gaps": list(gaps),
        "policy": policy_fingerprint(policy),
        "exploration": exploration,
        "brake_hold": brake_hold,
        "env": tasks.name,
    }
    return OfflineData(names, MODE_COLUMNS, meta=meta, **arrays)
