"""D_z: collection, storage, fragment rows, and the rules' masks over it; the shipped copy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import numerla_dsl
from runtime.learning.cola.constraints import dz_masks, env_order, to_env_mask
from runtime.learning.cola.offline_data import DEFAULT_DATA_PATH, OfflineData, collect
from runtime.learning.cola.policy import NumpyPolicy, log_softmax, policy_fingerprint
from runtime.learning.cola.sampler import FragmentSampler
from runtime.scenarios.envs import ENVS

RULES = Path(__file__).resolve().parents[4] / "rules" / "crosswalk.ssc"


@pytest.fixture(scope="module")
def policy() -> NumpyPolicy:
    return NumpyPolicy.load()


@pytest.fixture(scope="module")
def small(policy: NumpyPolicy) -> OfflineData:
    return collect(policy, ENVS["highway"].tasks(gaps=(15, 35)), episodes_per_task=2, seed=4)


def test_collect_records_every_mode_with_behaviour_logprobs(small: OfflineData, policy: NumpyPolicy) -> None:
    assert set(small.modes) >= {"well_behaved", "jaywalking"}
    assert set(np.unique(small.data_mode)) == set(range(len(small.modes)))
    # the stored log-probabilities are the meta-policy's at the stored states and actions
    logp = log_softmax(policy.logits(small.obs.astype(np.float64)))
    np.testing.assert_allclose(small.behaviour_logp, logp[np.arange(len(small)), small.actions], atol=1e-5)
    # episodes are contiguous and end exactly at `done`; next_obs chains within an episode
    ends = np.flatnonzero(small.done)
    assert ends[-1] == len(small) - 1
    assert len(ends) == len(np.unique(small.episode))
    inner = np.setdiff1d(np.arange(len(small) - 1), ends)
    np.testing.assert_array_equal(small.next_obs[inner], small.obs[inner + 1])
    assert small.meta["policy"] == policy_fingerprint(policy)
    # the true mode of a stationary task is the task's mode
    np.testing.assert_array_equal(small.true_mode, small.data_mode)


def test_brake_hold_stores_the_true_behaviour_logprobs(policy: NumpyPolicy) -> None:
    from runtime.learning.cola.offline_data import HOLD_COVER, HOLD_RANGE, HOLD_STEPS

    tasks = ENVS["highway"].tasks(gaps=(15, 35), behaviours=("well_behaved",))
    (brake,) = tasks.brakes
    assert tasks.actions[brake] == -1.0
    data = collect(policy, tasks, episodes_per_task=3, seed=2, brake_hold=0.3)
    meta = np.exp(log_softmax(policy.logits(data.obs.astype(np.float64))))
    rows = np.arange(len(data))
    free = np.log(meta[rows, data.actions])
    held = np.log(HOLD_COVER * meta[rows, data.actions] + (1 - HOLD_COVER) * (data.actions == brake))
    # each step's stored log mu is the meta-policy's (no hold) or the hold mixture's, nothing else
    in_hold = np.isclose(data.behaviour_logp, held, atol=1e-5) & ~np.isclose(held, free, atol=1e-5)
    assert (np.isclose(data.behaviour_logp, free, atol=1e-5) | in_hold).all()
    assert in_hold.sum() > 20  # holds happened, and they brake
    assert (data.actions[in_hold] == brake).mean() > 0.8
    # a hold starts only near the crossing and holds for at least HOLD_STEPS[0] steps (or to the end)
    starts = np.flatnonzero(in_hold & ~np.r_[False, in_hold[:-1]])
    assert all(tasks.crossing_distance(o) < HOLD_RANGE for o in data.obs[starts])
    for i in starts:
        stretch = in_hold[i : i + HOLD_STEPS[0]]
        cut = np.flatnonzero(data.done[i : i + HOLD_STEPS[0]])
        assert stretch[: (cut[0] + 1 if len(cut) else HOLD_STEPS[0])].all()
    assert data.meta["brake_hold"] == 0.3


def test_save_load_round_trip(small: OfflineData, tmp_path: Path) -> None:
    path = tmp_path / "dz.npz"
    small.save(path)
    back = OfflineData.load(path)
    assert back.modes == small.modes and back.mode_columns == small.mode_columns
    assert back.meta == small.meta
    for name in ("obs", "actions", "behaviour_logp", "rewards", "done", "rule_mode", "true_mode"):
        np.testing.assert_array_equal(getattr(back, name), getattr(small, name))
    with pytest.raises(FileNotFoundError, match="numerla collect"):
        OfflineData.load(tmp_path / "missing.npz")


def test_fragments_stop_at_episode_ends(small: OfflineData) -> None:
    rows, valid = small.fragment_rows(10)
    for i in range(len(small)):
        assert valid[i, 0]
        for k in range(1, 10):
            expected = i + k < len(small) and not small.done[i : i + k].any()
            assert valid[i, k] == expected
            if expected:
                assert rows[i, k] == i + k and small.episode[rows[i, k]] == small.episode[i]


def test_dz_masks_agree_with_per_row_decisions(small: OfflineData) -> None:
    ruleset = numerla_dsl.load(RULES)
    masks = dz_masks(ruleset, small)
    choices = [c for c in ruleset.ir.controls if c.name == "throttle"][0].choices
    order = env_order(choices)
    for r, mode in zip(range(0, len(small), 7), small.rule_mode_dicts(np.arange(0, len(small), 7))):
        expected = to_env_mask(np.asarray(ruleset.decide(mode).masks["throttle"], bool), order)
        np.testing.assert_array_equal(masks[r], expected)
        assert masks[r].any()


def test_sampler_draws_by_mode_weight_near_the_state(small: OfflineData, policy: NumpyPolicy) -> None:
    sampler = FragmentSampler(small, policy, horizon=5, neighbours=8)
    rng = np.random.default_rng(0)
    obs = small.obs[len(small) // 2].astype(np.float64)
    frag = sampler.sample(obs, np.array([1.0, 0.0]), 6, rng)  # 6 <= neighbours: the pool is the 8 nearest
    assert frag.actions.shape == (6, 5)
    assert frag.features.shape[:2] == (6, 5)
    # all from the first mode's D_z
    wb = small.indices(small.modes[0])
    assert frag.rows is not None
    starts = frag.rows[:, 0]
    np.testing.assert_array_equal(frag.features, sampler.features[frag.rows])
    assert np.isin(starts, wb).all()
    # and among its 8 nearest states
    norm = policy.normalise(small.obs[wb])
    dist = np.linalg.norm(norm - policy.normalise(obs), axis=1)
    radius = np.sort(dist)[7] + 1e-9
    for s in starts:
        assert np.linalg.norm(policy.normalise(small.obs[s]) - policy.normalise(obs)) <= radius


def test_shipped_data_belongs_to_the_shipped_policy(policy: NumpyPolicy) -> None:
    data = OfflineData.load()
    assert data.meta["policy"] == policy_fingerprint(policy)
    assert DEFAULT_DATA_PATH.stat().st_size < 5e6  # the shipped copy stays small
    assert len(data) > 5000
    # the meta-policy is imperfect: D_z has collisions and arrivals
    assert 0 < (data.terminated & (data.rewards < -5)).sum() < data.done.sum()
