"""CLO: the IS estimator, its gradient, the Fisher-vector product and the trust-region step."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from hypothesis import example, given, settings
from hypothesis import strategies as st

from runtime.learning.cola.clo import (
    _baseline,
    CLOConfig,
    Fragments,
    LinearHeadModel,
    clo_step,
    conjugate_gradient,
    fisher_vector_product,
    log_ratios,
    mean_kl,
    return_weighted_score,
    surrogate,
    surrogate_grad,
)
from runtime.learning.cola.policy import NumpyPolicy, log_softmax, make_policy

# ---------------------------------------------------------------------------------------------
# A tiny MDP whose K-step value is known by enumeration
# ---------------------------------------------------------------------------------------------

N_STATES, N_ACT, K = 3, 3, 3
FEAT = np.concatenate([np.eye(N_STATES), np.ones((N_STATES, 1))], axis=1)  # one-hot + bias


def _mdp(rng: np.random.Generator):
    trans = rng.dirichlet(np.ones(N_STATES), size=(N_STATES, N_ACT))  # P(s'|s,a)
    reward = rng.normal(size=(N_STATES, N_ACT))
    start = rng.dirichlet(np.ones(N_STATES))
    return trans, reward, start


def _policy(w: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    return np.exp(log_softmax(FEAT @ w.T, mask))  # (S, A)


def _true_value(trans, reward, start, pi) -> float:
    """Exact E_{pi}[sum_k r] by enumerating all K-step trajectories."""
    total = 0.0
    for states in itertools.product(range(N_STATES), repeat=K):
        for acts in itertools.product(range(N_ACT), repeat=K):
            p = start[states[0]]
            for k in range(K):
                p *= pi[states[k], acts[k]]
                if k + 1 < K:
                    p *= trans[states[k], acts[k], states[k + 1]]
            if p:
                total += p * sum(reward[s, a] for s, a in zip(states, acts))
    return total


def _sample(rng, trans, reward, start, mu, n, state_mask=None) -> Fragments:
    states = np.zeros((n, K), dtype=int)
    acts = np.zeros((n, K), dtype=int)
    states[:, 0] = rng.choice(N_STATES, size=n, p=start)
    for k in range(K):
        u = rng.random(n)[:, None]
        acts[:, k] = (u > np.cumsum(mu[states[:, k]], axis=1)).sum(axis=1)
        if k + 1 < K:
            u = rng.random(n)[:, None]
            states[:, k + 1] = (u > np.cumsum(trans[states[:, k], acts[:, k]], axis=1)).sum(axis=1)
    return Fragments(
        features=FEAT[states],
        actions=acts,
        behaviour_logp=np.log(mu[states, acts]),
        rewards=reward[states, acts],
        valid=np.ones((n, K), dtype=bool),
        masks=None if state_mask is None else state_mask[states],
    )


@pytest.mark.parametrize("masked", [False, True])
def test_is_estimator_is_unbiased(masked: bool) -> None:
    """Trajectory IS (the paper's form) and per-decision IS both estimate the exact K-step value."""
    rng = np.random.default_rng(0)
    trans, reward, start = _mdp(rng)
    w_mu = rng.normal(scale=0.5, size=(N_ACT, N_STATES + 1))
    w_new = w_mu + rng.normal(scale=0.5, size=w_mu.shape)
    state_mask = None
    if masked:  # each state forbids one action (as a rule would)
        state_mask = np.ones((N_STATES, N_ACT), dtype=bool)
        state_mask[np.arange(N_STATES), rng.integers(0, N_ACT, N_STATES)] = False
    mu = _policy(w_mu, None)  # the behaviour policy is unmasked, as in D_z
    target = _true_value(trans, reward, start, _policy(w_new, state_mask))
    frag = _sample(rng, trans, reward, start, mu, 40_000, state_mask)
    model = LinearHeadModel(frag.features.reshape(-1, FEAT.shape[1]), N_ACT)
    w = np.exp(log_ratios(model, w_new.ravel(), frag))
    est = w * frag.returns
    se = est.std() / np.sqrt(len(est))
    assert abs(est.mean() - target) < 4 * se, (est.mean(), target, se)
    assert abs(surrogate(model, w_new.ravel(), frag, estimator="trajectory") - est.mean()) < 1e-12
    # per-decision: one estimate per fragment, sum_k prod_{j<=k} ratio_j r_k
    pi_new = _policy(w_new, state_mask)
    states = frag.features[..., :N_STATES].argmax(axis=-1)  # features are one-hot states
    with np.errstate(divide="ignore"):
        step_logr = np.log(pi_new[states, frag.actions]) - frag.behaviour_logp
    ratios = np.exp(np.cumsum(step_logr, axis=1))
    pd = (ratios * frag.rewards).sum(axis=1)
    assert abs(pd.mean() - target) < 4 * pd.std() / np.sqrt(len(pd)), (pd.mean(), target)
    assert abs(surrogate(model, w_new.ravel(), frag, estimator="per_decision") - pd.mean()) < 1e-9
    assert pd.std() < est.std()  # the reason it is CLO's default
    # E_mu[ratio] = 1, masked or not: the mean-return baseline does not bias the objective.
    assert abs(w.mean() - 1.0) < 4 * w.std() / np.sqrt(len(w))
    # and the behaviour policy's own value is estimated by the plain mean return
    assert abs(frag.returns.mean() - _true_value(trans, reward, start, mu)) < 4 * frag.returns.std() / 200


def _random_fragments(rng, m=16, k=5, f=6, a=7, masked=False, with_invalid=True) -> Fragments:
    feats = rng.normal(size=(m, k, f))
    feats[..., -1] = 1.0
    valid = np.ones((m, k), dtype=bool)
    if with_invalid:
        ends = rng.integers(1, k + 1, size=m)
        valid = np.arange(k)[None, :] < ends[:, None]
    masks = None
    if masked:
        masks = rng.random((m, k, a)) < 0.6
        masks[np.arange(m)[:, None], np.arange(k)[None, :], rng.integers(0, a, (m, k))] = True
    mu_w = rng.normal(scale=0.3, size=(a, f))
    logp = log_softmax(feats.reshape(-1, f) @ mu_w.T)
    probs = np.exp(logp)
    acts = np.array([rng.choice(a, p=p) for p in probs]).reshape(m, k)
    blogp = logp[np.arange(m * k), acts.ravel()].reshape(m, k)
    return Fragments(feats, acts, blogp, rng.normal(size=(m, k)), valid, masks), mu_w


@pytest.mark.parametrize("estimator", ["trajectory", "per_decision"])
@pytest.mark.parametrize("masked", [False, True])
def test_surrogate_gradient_matches_finite_differences(masked: bool, estimator: str) -> None:
    rng = np.random.default_rng(1)
    frag, mu_w = _random_fragments(rng, masked=masked)
    model = LinearHeadModel(frag.features.reshape(-1, frag.features.shape[-1]), 7)
    params = (mu_w + rng.normal(scale=0.1, size=mu_w.shape)).ravel()
    b = 0.3 if estimator == "trajectory" else np.linspace(0.1, 0.5, frag.shape[1])
    g = surrogate_grad(model, params, frag, b, estimator)
    eps = 1e-6
    num = np.zeros_like(params)
    for i in range(len(params)):
        e = np.zeros_like(params)
        e[i] = eps
        num[i] = (surrogate(model, params + e, frag, b, estimator) - surrogate(model, params - e, frag, b, estimator)) / (2 * eps)
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("masked", [False, True])
def test_fisher_vector_product_matches_torch_hessian_of_kl(masked: bool) -> None:
    """On a tiny MetaPolicy, F v equals the autograd Hessian of the mean KL in the head parameters."""
    torch.manual_seed(0)
    rng = np.random.default_rng(2)
    net = make_policy(obs_mean=np.zeros(10), obs_std=np.ones(10), hidden=(4,))
    torch.nn.init.normal_(net.head.weight, std=0.5)
    npol = NumpyPolicy.from_torch(net)
    obs = rng.normal(size=(12, 10))
    feats = npol.features(obs)  # (12, 5)
    valid = np.ones((3, 4), dtype=bool)
    valid[2, 3] = False
    masks = (rng.random((3, 4, 7)) < 0.5) if masked else None
    if masks is not None:
        masks[..., 0] = True
    frag = Fragments(feats.reshape(3, 4, 5), np.zeros((3, 4), int), np.zeros((3, 4)), np.zeros((3, 4)), valid, masks)
    model = LinearHeadModel(feats, 7)
    theta = npol.head.ravel()

    h_t = torch.as_tensor(feats)
    m_t = None if masks is None else torch.as_tensor(masks.reshape(-1, 7))
    v_t = torch.as_tensor(valid.ravel())

    def kl_of(flat: torch.Tensor) -> torch.Tensor:
        def lsm(w: torch.Tensor) -> torch.Tensor:
            logits = h_t @ w.reshape(7, 5).T
            if m_t is not None:
                logits = logits.masked_fill(~m_t, -1e30)
            return torch.log_softmax(logits, dim=1)

        ref = lsm(torch.as_tensor(theta))
        p = ref.exp()
        per = (p * (ref - lsm(flat))).sum(dim=1)
        return per[v_t].mean()

    hess = torch.autograd.functional.hessian(kl_of, torch.as_tensor(theta)).numpy()
    for _ in range(3):
        v = rng.normal(size=theta.shape)
        np.testing.assert_allclose(fisher_vector_product(model, theta, frag, v), hess @ v, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(fisher_vector_product(model, theta, frag, v, damping=0.5), hess @ v + 0.5 * v, rtol=1e-6, atol=1e-9)
    # mean_kl agrees with the torch KL away from theta too
    other = theta + rng.normal(scale=0.2, size=theta.shape)
    assert abs(mean_kl(model, theta, other, frag) - float(kl_of(torch.as_tensor(other)))) < 1e-9


def test_conjugate_gradient_solves_spd_system() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(20, 20))
    a = a @ a.T + 0.5 * np.eye(20)
    b = rng.normal(size=20)
    x = conjugate_gradient(lambda v: a @ v, b, iters=60, tol=1e-10)
    # the contract: the squared residual is below tol (|r| < 1e-5), and x is the solution to that accuracy
    assert float((b - a @ x) @ (b - a @ x)) < 1e-10
    np.testing.assert_allclose(x, np.linalg.solve(a, b), atol=1e-5 / 0.5)
    # a tighter tol gives a tighter residual
    x_tight = conjugate_gradient(lambda v: a @ v, b, iters=200, tol=1e-20)
    np.testing.assert_allclose(a @ x_tight, b, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    masked=st.booleans(),
    delta=st.sampled_from([1e-3, 1e-2, 5e-2]),
    estimator=st.sampled_from(["trajectory", "per_decision"]),
)
def test_clo_step_raises_surrogate_within_trust_region(seed: int, masked: bool, delta: float, estimator: str) -> None:
    rng = np.random.default_rng(seed)
    frag, mu_w = _random_fragments(rng, m=64, k=10, masked=masked)
    # Reward the first action, so that there is something to gain.
    frag.rewards = (frag.actions == 0).astype(float) + 0.1 * rng.normal(size=frag.actions.shape)
    model = LinearHeadModel(frag.features.reshape(-1, frag.features.shape[-1]), 7)
    params = mu_w.ravel()
    cfg = CLOConfig(delta=delta, estimator=estimator)
    res = clo_step(model, params, frag, cfg)
    b = _baseline(frag, estimator)
    assert res.accepted
    assert res.kl <= delta
    assert mean_kl(model, params, res.params, frag) <= delta
    assert surrogate(model, res.params, frag, b, estimator) > surrogate(model, params, frag, b, estimator)
    assert res.surrogate_after > res.surrogate_before


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), masked=st.booleans(), delta=st.sampled_from([1e-2, 0.5, 3.0]))
@example(seed=425, masked=True, delta=0.01)  # the masked return-weighted direction is downhill here
def test_return_weighted_step_keeps_kl_and_raises_the_is_surrogate(seed: int, masked: bool, delta: float) -> None:
    rng = np.random.default_rng(seed)
    frag, mu_w = _random_fragments(rng, m=64, k=10, masked=masked)
    frag.rewards = (frag.actions == 0).astype(float) + 0.1 * rng.normal(size=frag.actions.shape)
    model = LinearHeadModel(frag.features.reshape(-1, frag.features.shape[-1]), 7)
    start = mu_w.ravel() + 0.3 * rng.normal(size=mu_w.size)  # not the behaviour: ratios != 1
    res = clo_step(model, start, frag, CLOConfig(delta=delta, direction="return_weighted"))
    b = _baseline(frag, "per_decision")
    before = surrogate(model, start, frag, b, "per_decision")
    if res.accepted:  # a search direction only: acceptance is by the exact IS surrogate and KL
        assert mean_kl(model, start, res.params, frag) <= delta
        assert surrogate(model, res.params, frag, b, "per_decision") > before
    else:
        np.testing.assert_array_equal(res.params, start)
    # From the behaviour policy there is always an improving feasible step (the IS gradient's, if the
    # return-weighted direction is downhill), so the step must gain.
    at_mu = clo_step(model, mu_w.ravel(), frag, CLOConfig(delta=delta, direction="return_weighted"))
    assert at_mu.accepted and at_mu.kl <= delta
    assert surrogate(model, at_mu.params, frag, b, "per_decision") > surrogate(model, mu_w.ravel(), frag, b, "per_decision")
    if not masked:  # every ratio is 1 at mu: the direction is the IS gradient itself, taken first
        assert at_mu.info["direction"] == 1.0


@pytest.mark.parametrize("masked", [False, True])
def test_return_weighted_score_is_the_is_gradient_at_the_unmasked_behaviour(masked: bool) -> None:
    """Unmasked, at mu, the two directions coincide; masked, the forbidden stretches get no credit."""
    rng = np.random.default_rng(425)
    frag, mu_w = _random_fragments(rng, m=64, k=10, masked=masked)
    model = LinearHeadModel(frag.features.reshape(-1, frag.features.shape[-1]), 7)
    params = mu_w.ravel()
    b = _baseline(frag, "per_decision")
    logp = log_softmax(model.logits(params), None if frag.masks is None else frag.masks.reshape(-1, 7))
    rw = return_weighted_score(model, params, logp, frag, b)
    g = surrogate_grad(model, params, frag, b, "per_decision")
    if not masked:
        np.testing.assert_allclose(rw, g, rtol=1e-9, atol=1e-12)
        return
    # Rewards after a forbidden recorded action cannot change the score (their ratio is 0).
    taken_ok = frag.masks[np.arange(64)[:, None], np.arange(10)[None, :], frag.actions]
    dead = np.cumsum(~taken_ok | ~frag.valid, axis=1) > 0
    assert dead.any()
    frag.rewards = np.where(dead, frag.rewards + 100.0, frag.rewards)
    np.testing.assert_allclose(return_weighted_score(model, params, logp, frag, b), rw, rtol=1e-9, atol=1e-12)


def test_clo_step_rejects_when_nothing_to_gain() -> None:
    rng = np.random.default_rng(4)
    frag, mu_w = _random_fragments(rng, m=8, k=4)
    frag.rewards = np.zeros_like(frag.rewards)
    model = LinearHeadModel(frag.features.reshape(-1, frag.features.shape[-1]), 7)
    res = clo_step(model, mu_w.ravel(), frag)
    assert not res.accepted
    np.testing.assert_array_equal(res.params, mu_w.ravel())


@pytest.mark.parametrize("kwargs", [{"delta": 0}, {"cg_iters": 0}, {"damping": -1}, {"backtrack_ratio": 1.0}, {"estimator": "x"}, {"direction": "x"}])
def test_config_rejects_bad_knobs(kwargs) -> None:
    with pytest.raises(ValueError):
        CLOConfig(**kwargs)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_mlp_model_products_are_the_network_jacobian(seed: int) -> None:
    """J v matches central differences of the logits, and J' u is its adjoint: <J v, u> = <v, J' u>."""
    from runtime.learning.cola.clo import MLPModel

    rng = np.random.default_rng(seed)
    shapes = ((5, 4), (3, 5))
    model = MLPModel(rng.normal(size=(6, 4)), shapes, 7)
    n = sum(o * i + o for o, i in shapes) + 7 * 4
    p, v, u = rng.normal(size=n), rng.normal(size=n), rng.normal(size=(6, 7))
    eps = 1e-6
    num = (model.logits(p + eps * v) - model.logits(p - eps * v)) / (2 * eps)
    np.testing.assert_allclose(model.jvp(p, v), num, rtol=1e-5, atol=1e-7)
    assert abs(np.sum(model.jvp(p, v) * u) - model.vjp(p, u) @ v) < 1e-9 * (1 + abs(model.vjp(p, u) @ v))
    # and the head block of the network is exactly the linear head model on the body features
    ws, bs, head = model.unpack(p)
    h = model.inputs
    for w, b in zip(ws, bs):
        h = np.tanh(h @ w.T + b)
    lin = LinearHeadModel(np.concatenate([h, np.ones((6, 1))], axis=1), 7)
    np.testing.assert_allclose(model.logits(p), lin.logits(head.ravel()), atol=1e-12)


def test_clo_step_on_the_whole_network_raises_the_surrogate_within_the_region() -> None:
    from runtime.learning.cola.clo import MLPModel

    rng = np.random.default_rng(5)
    m, k = 32, 6
    shapes = ((8, 4), (8, 8))
    inputs = rng.normal(size=(m * k, 4))
    n = sum(o * i + o for o, i in shapes) + 7 * 9
    theta = 0.3 * rng.normal(size=n)
    model = MLPModel(inputs, shapes, 7)
    logp = log_softmax(model.logits(theta))
    acts = np.array([rng.choice(7, p=np.exp(row)) for row in logp])
    frag = Fragments(
        features=inputs.reshape(m, k, 4), actions=acts.reshape(m, k),
        behaviour_logp=logp[np.arange(m * k), acts].reshape(m, k),
        rewards=(acts == 0).astype(float).reshape(m, k), valid=np.ones((m, k), dtype=bool),
    )  # fmt: skip
    res = clo_step(model, theta, frag, CLOConfig(delta=0.05))
    b = _baseline(frag, "per_decision")
    assert res.accepted and mean_kl(model, theta, res.params, frag) <= 0.05
    assert surrogate(model, res.params, frag, b, "per_decision") > surrogate(model, theta, frag, b, "per_decision")
