"""Conjectural lookahead optimisation (CLO): the paper's equation (CLO), solved as a trust-region step.

    max_theta'  E_{q(.; b_t, theta)} [ prod_k pi(a_k|s_k; theta') / mu(a_k|s_k)  *  sum_k r_k ]
    s.t.        E_s KL(pi(.|s; theta) || pi(.|s; theta')) <= delta

over M fragments of K steps drawn from D_z (mu is the behaviour policy stored with the data: the
meta-policy that collected it, so at theta' = theta the ratios are 1).

The step is TRPO's: the gradient g of the importance-sampled surrogate, the natural direction
x = F^-1 g by conjugate gradient with Fisher-vector products F v (F is the Hessian of the mean KL at
theta' = theta), the largest step beta = sqrt(2 delta / x'Fx), then a backtracking line search that
accepts the first step whose exact mean KL is <= delta and whose surrogate beats the start.

What is adapted (the agent's `adapt`): by default the policy's last (linear) layer, on the frozen
body features (`LinearHeadModel`); `MLPModel` adapts the whole network. Why: the body is the
representation meta-learned across modes, the head is where a mode changes the action preferences,
and with a fixed body the features of every D_z state are precomputed once, so a CLO step at
M=64, K=10 is a few small matrix products (well under the 5 ms budget) and the KL, its gradient and
the Fisher-vector product are exact closed forms (`F v = J' (diag p - p p') J v / N` with J the
features). The solver itself only sees `logits/jvp/vjp`, so a full-network model can plug in.

NUMERLA: each fragment step may carry a bool mask of the allowed actions (what the monitor imposes
in that state). The policies in the ratio and in the KL are then the masked ones: a fragment whose
recorded action the rules forbid has ratio 0, so the objective is the value of the constrained
policy. Because mu gives every action positive probability, E_mu[ratio] = 1 still holds and the
mean-return baseline stays an unbiased control variate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Literal, Protocol

import numpy as np

from runtime.learning.cola.policy import log_softmax


@dataclass(frozen=True)
class CLOConfig:
    """The knobs of one CLO step (defaults are what the agent uses; see `runtime.learning.agent`).

    damping 0.1 and 10 CG iterations are TRPO's defaults and solve the 455-dim head system to
    ~1e-3 relative residual. delta 0.01 is TRPO's KL radius (the agent uses a wider one, see
    `runtime.learning.agent`). The per-decision estimator is the default: the same objective with lower
    variance; "trajectory" is the paper's (CLO) written literally.
    """

    delta: float = 0.01
    cg_iters: int = 10
    damping: float = 0.1
    backtracks: int = 10
    backtrack_ratio: float = 0.5
    baseline: bool = True  # subtract the mean return / step reward (control variate; E_mu[ratio] = 1)
    estimator: Literal["per_decision", "trajectory"] = "per_decision"
    # The search direction (see `clo_step`): "gradient" is TRPO's F^-1 grad of the IS surrogate;
    # "return_weighted" is F^-1 of the D_z actions' score weighted by their reward-to-go.
    direction: Literal["gradient", "return_weighted"] = "gradient"

    def __post_init__(self) -> None:
        if not self.delta > 0:
            raise ValueError(f"delta must be > 0, got {self.delta}")
        if self.cg_iters < 1:
            raise ValueError(f"cg_iters must be >= 1, got {self.cg_iters}")
        if self.damping < 0:
            raise ValueError(f"damping must be >= 0, got {self.damping}")
        if self.estimator not in ("per_decision", "trajectory"):
            raise ValueError(f"estimator must be 'per_decision' or 'trajectory', got {self.estimator!r}")
        if self.direction not in ("gradient", "return_weighted"):
            raise ValueError(f"direction must be 'gradient' or 'return_weighted', got {self.direction!r}")
        if not 0 < self.backtrack_ratio < 1:
            raise ValueError(f"backtrack_ratio must be in (0, 1), got {self.backtrack_ratio}")


@dataclass
class Fragments:
    """M fragments of K steps, flattened to N = M*K rows for the model.

    `valid[i, k]` is False past the end of an episode (no reward, ratio 1, no KL term).
    `masks` is None (COLA) or (M, K, A) bool allowed actions (NUMERLA).
    """

    features: np.ndarray  # (M, K, F): the model input of each step (for the head model, body features)
    actions: np.ndarray  # (M, K) int
    behaviour_logp: np.ndarray  # (M, K): log mu(a|s) stored in D_z
    rewards: np.ndarray  # (M, K)
    valid: np.ndarray  # (M, K) bool
    masks: np.ndarray | None = None  # (M, K, A) bool
    rows: np.ndarray | None = None  # (M, K) the D_z rows the steps came from (for inspection)

    @property
    def shape(self) -> tuple[int, int]:
        return self.actions.shape  # type: ignore[return-value]

    @property
    def returns(self) -> np.ndarray:
        return np.sum(np.where(self.valid, self.rewards, 0.0), axis=1)


class PolicyModel(Protocol):
    """Logits as a function of flat params, with its Jacobian products (what the solver needs)."""

    def logits(self, params: np.ndarray) -> np.ndarray: ...  # (N, A)
    def jvp(self, params: np.ndarray, v: np.ndarray) -> np.ndarray: ...  # (N, A) = J v
    def vjp(self, params: np.ndarray, u: np.ndarray) -> np.ndarray: ...  # (P,) = J' u


@dataclass
class LinearHeadModel:
    """logits = H @ W.T with W = params.reshape(A, F): linear, so J v and J' u are exact products."""

    features: np.ndarray  # (N, F)
    n_actions: int

    def _w(self, params: np.ndarray) -> np.ndarray:
        return params.reshape(self.n_actions, self.features.shape[1])

    def logits(self, params: np.ndarray) -> np.ndarray:
        return self.features @ self._w(params).T

    def jvp(self, params: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.features @ self._w(v).T

    def vjp(self, params: np.ndarray, u: np.ndarray) -> np.ndarray:
        return (u.T @ self.features).ravel()


@dataclass
class MLPModel:
    """The whole tanh MLP as the adapted model (the paper adapts theta, not only a layer).

    params = [W_1, b_1, ..., W_L, b_L, head] flattened (`flatten_policy`), inputs the normalised
    states (N, 10); J v and J' u are the forward- and reverse-mode products of the network, written
    out (two tanh layers: a few (N, 64) matrix products each), with the activations cached per
    parameter vector, since CG calls them many times at one point. No torch: a single-state torch
    forward costs more than the whole product here (see `runtime.learning.cola.policy`).
    """

    inputs: np.ndarray  # (N, n_obs) normalised states
    shapes: tuple[tuple[int, int], ...]  # (out, in) of each body layer
    n_actions: int
    _cache: tuple[np.ndarray, list[np.ndarray]] | None = field(default=None, repr=False)

    def unpack(self, params: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
        ws, bs, i = [], [], 0
        for o, n in self.shapes:
            ws.append(params[i : i + o * n].reshape(o, n))
            i += o * n
            bs.append(params[i : i + o])
            i += o
        head = params[i:].reshape(self.n_actions, self.shapes[-1][0] + 1)
        return ws, bs, head

    def _acts(self, params: np.ndarray) -> list[np.ndarray]:
        if self._cache is not None and self._cache[0] is params:
            return self._cache[1]
        ws, bs, _ = self.unpack(params)
        hs = [self.inputs]
        for w, b in zip(ws, bs):
            hs.append(np.tanh(hs[-1] @ w.T + b))
        self._cache = (params, hs)
        return hs

    def logits(self, params: np.ndarray) -> np.ndarray:
        h = self._acts(params)[-1]
        head = self.unpack(params)[2]
        return h @ head[:, :-1].T + head[:, -1]

    def jvp(self, params: np.ndarray, v: np.ndarray) -> np.ndarray:
        hs = self._acts(params)
        ws, _, head = self.unpack(params)
        dws, dbs, dhead = self.unpack(v)
        dh = np.zeros_like(hs[0])
        for l, (w, dw, db) in enumerate(zip(ws, dws, dbs)):
            dh = (1.0 - hs[l + 1] ** 2) * (dh @ w.T + hs[l] @ dw.T + db)
        return dh @ head[:, :-1].T + hs[-1] @ dhead[:, :-1].T + dhead[:, -1]

    def vjp(self, params: np.ndarray, u: np.ndarray) -> np.ndarray:
        hs = self._acts(params)
        ws, _, head = self.unpack(params)
        parts: list[np.ndarray] = [np.concatenate([u.T @ hs[-1], u.sum(axis=0)[:, None]], axis=1).ravel()]
        g = u @ head[:, :-1]
        for l in range(len(ws) - 1, -1, -1):
            gz = g * (1.0 - hs[l + 1] ** 2)
            parts.append(gz.sum(axis=0))
            parts.append((gz.T @ hs[l]).ravel())
            g = gz @ ws[l]
        return np.concatenate(parts[::-1]).astype(params.dtype, copy=False)


@dataclass
class CLOResult:
    params: np.ndarray
    accepted: bool
    surrogate_before: float
    surrogate_after: float
    kl: float
    step_fraction: float  # the accepted fraction of the full step (0 when rejected)
    grad_norm: float
    info: dict[str, float] = field(default_factory=dict)


def _flat_masks(frag: Fragments) -> np.ndarray | None:
    if frag.masks is None:
        return None
    m = frag.masks.reshape(-1, frag.masks.shape[-1])
    # A row with nothing allowed cannot come from a monitor (its fallback is never empty); treat it
    # as unconstrained rather than divide by zero.
    empty = ~m.any(axis=1)
    if empty.any():
        m = m.copy()
        m[empty] = True
    return m


def _step_logp(model: PolicyModel, params: np.ndarray, frag: Fragments) -> np.ndarray:
    """(N, A) log-probabilities of the (masked) policy at every fragment step."""
    return log_softmax(model.logits(params), _flat_masks(frag))


def _taken_log_ratios(logp: np.ndarray, frag: Fragments) -> np.ndarray:
    m, k = frag.shape
    taken = logp[np.arange(m * k), frag.actions.ravel()].reshape(m, k)
    with np.errstate(invalid="ignore"):
        terms = np.where(frag.valid, taken - frag.behaviour_logp, 0.0)
    return terms.sum(axis=1)


def log_ratios(model: PolicyModel, params: np.ndarray, frag: Fragments) -> np.ndarray:
    """(M,) log prod_k pi'(a_k|s_k)/mu(a_k|s_k) over the valid steps (-inf if a step is forbidden)."""
    return _taken_log_ratios(_step_logp(model, params, frag), frag)


Estimator = Literal["per_decision", "trajectory"]


def _step_weights(logp: np.ndarray, frag: Fragments) -> np.ndarray:
    """(M, K) per-decision weights prod_{j<=k} pi'/mu (0 past a forbidden step and on invalid steps)."""
    m, k = frag.shape
    taken = logp[np.arange(m * k), frag.actions.ravel()].reshape(m, k)
    with np.errstate(invalid="ignore"):
        terms = np.where(frag.valid, taken - frag.behaviour_logp, 0.0)
    return np.exp(np.cumsum(terms, axis=1)) * frag.valid


def _baseline(frag: Fragments, estimator: Estimator) -> np.ndarray | float:
    """The control variate: the mean return (trajectory) or the mean reward of each step k."""
    if estimator == "trajectory":
        return float(frag.returns.mean())
    r = np.where(frag.valid, frag.rewards, 0.0)
    n = np.maximum(frag.valid.sum(axis=0), 1)
    return r.sum(axis=0) / n


def _surrogate_from(logp: np.ndarray, frag: Fragments, baseline: np.ndarray | float, estimator: Estimator) -> float:
    if estimator == "trajectory":
        w = np.exp(_taken_log_ratios(logp, frag))
        return float(np.mean(w * (frag.returns - baseline)))
    w = _step_weights(logp, frag)
    return float(np.sum(w * (frag.rewards - baseline)) / frag.shape[0])


def surrogate(
    model: PolicyModel,
    params: np.ndarray,
    frag: Fragments,
    baseline: np.ndarray | float = 0.0,
    estimator: Estimator = "trajectory",
) -> float:
    """The IS estimate of the K-step return of pi_params, minus the baseline's.

    trajectory (the paper's (CLO) literally): (1/M) sum_i [prod_k pi'/mu] (R_i - b);
    per_decision: (1/M) sum_i sum_k [prod_{j<=k} pi'/mu] (r_ik - b_k). Both are unbiased for the
    same objective (a reward cannot depend on later actions); the second has far lower variance.
    """
    return _surrogate_from(_step_logp(model, params, frag), frag, baseline, estimator)


def _grad_from(
    model: PolicyModel,
    params: np.ndarray,
    logp: np.ndarray,
    frag: Fragments,
    baseline: np.ndarray | float,
    estimator: Estimator,
) -> np.ndarray:
    m, k = frag.shape
    p = np.exp(logp)
    if estimator == "trajectory":
        w = np.exp(_taken_log_ratios(logp, frag))
        credit = np.broadcast_to((w * (frag.returns - baseline))[:, None], (m, k))  # every step: R_i
    else:
        wc = _step_weights(logp, frag) * (frag.rewards - baseline)
        credit = np.cumsum(wc[:, ::-1], axis=1)[:, ::-1]  # step j: sum_{k>=j} w_ik (r_ik - b_k)
    # d log softmax(a) / d logits = onehot(a) - p; masked entries have p = 0 and no gradient.
    u = -p
    u[np.arange(m * k), frag.actions.ravel()] += 1.0
    u *= (credit * frag.valid / m).reshape(-1, 1)
    return model.vjp(params, u)


def surrogate_grad(
    model: PolicyModel,
    params: np.ndarray,
    frag: Fragments,
    baseline: np.ndarray | float = 0.0,
    estimator: Estimator = "trajectory",
) -> np.ndarray:
    """d/dparams of `surrogate` (same estimator and baseline)."""
    return _grad_from(model, params, _step_logp(model, params, frag), frag, baseline, estimator)


def _kl_from(lp_ref: np.ndarray, lp: np.ndarray, frag: Fragments) -> float:
    p_ref = np.exp(lp_ref)
    with np.errstate(invalid="ignore"):
        per = np.where(p_ref > 0, p_ref * (lp_ref - lp), 0.0).sum(axis=1)
    valid = frag.valid.ravel()
    return float(per[valid].mean()) if valid.any() else 0.0


def mean_kl(model: PolicyModel, ref_params: np.ndarray, params: np.ndarray, frag: Fragments) -> float:
    """E_s KL(pi_ref(.|s) || pi(.|s)) over the valid fragment states (masked policies for NUMERLA)."""
    return _kl_from(_step_logp(model, ref_params, frag), _step_logp(model, params, frag), frag)


def _fisher_operator(
    model: PolicyModel, params: np.ndarray, logp: np.ndarray, frag: Fragments, damping: float
) -> Callable[[np.ndarray], np.ndarray]:
    p = np.exp(logp)
    valid = frag.valid.ravel()
    pw = p * (valid[:, None] / max(int(valid.sum()), 1))  # p with the 1/N over valid states folded in

    def fvp(v: np.ndarray) -> np.ndarray:
        jv = model.jvp(params, v)
        hv = pw * jv - pw * np.sum(p * jv, axis=1, keepdims=True)
        return model.vjp(params, hv) + damping * v

    return fvp


def fisher_vector_product(
    model: PolicyModel, params: np.ndarray, frag: Fragments, v: np.ndarray, damping: float = 0.0
) -> np.ndarray:
    """F v + damping v, F the Hessian of `mean_kl(params, .)` at `params` (the Fisher matrix).

    For a categorical policy the KL Hessian in logit space is diag(p) - p p', so
    F v = J' [(diag p - p p') J v] / N over the N valid states.
    """
    return _fisher_operator(model, params, _step_logp(model, params, frag), frag, damping)(v)


def conjugate_gradient(
    matvec: Callable[[np.ndarray], np.ndarray], b: np.ndarray, iters: int, tol: float = 1e-10
) -> np.ndarray:
    """Solve A x = b for symmetric positive-definite A given only x -> A x.

    Stops after `iters` steps or once the squared residual norm |b - A x|^2 is below `tol`.
    """
    x = np.zeros_like(b)
    r = b.copy()
    d = r.copy()
    rr = float(r @ r)
    for _ in range(iters):
        if rr < tol:
            break
        ad = matvec(d)
        alpha = rr / float(d @ ad)
        x += alpha * d
        r -= alpha * ad
        rr_new = float(r @ r)
        d = r + (rr_new / rr) * d
        rr = rr_new
    return x


def return_weighted_score(
    model: PolicyModel, params: np.ndarray, logp: np.ndarray, frag: Fragments, baseline: np.ndarray | float
) -> np.ndarray:
    """sum_ik live_ik (sum_{k'>=k} live_ik' (r_ik' - b_k')) grad log pi(a_ik|s_ik) / M: the surrogate's
    gradient with every positive importance weight set to 1, i.e. "make the D_z actions that were
    followed by a better K-step return more likely". `live` is 0 from a fragment's first step whose
    recorded action the (masked) policy forbids: such a stretch has ratio 0 in the objective, so it
    earns no credit and its forbidden action no score. Only a search direction: CLO still accepts a
    step by the exact IS surrogate.
    """
    m, k = frag.shape
    live = _step_weights(logp, frag) > 0
    r = np.where(live, frag.rewards - baseline, 0.0)
    credit = np.cumsum(r[:, ::-1], axis=1)[:, ::-1]
    u = -np.exp(logp)
    u[np.arange(m * k), frag.actions.ravel()] += 1.0
    u *= (credit * live / m).reshape(-1, 1)
    return model.vjp(params, u.astype(params.dtype, copy=False))


def _trust_region_search(
    model: PolicyModel,
    params: np.ndarray,
    frag: Fragments,
    logp0: np.ndarray,
    direction: np.ndarray,
    before: float,
    baseline: np.ndarray | float,
    config: CLOConfig,
) -> CLOResult | None:
    """The natural step along F^-1 direction scaled to the KL radius, then the backtracking search;
    None when no fraction of it is feasible and improving."""
    est = config.estimator
    gnorm = float(np.linalg.norm(direction))
    if not np.isfinite(gnorm) or gnorm < 1e-12:
        return None
    fvp = _fisher_operator(model, params, logp0, frag, config.damping)
    x = conjugate_gradient(fvp, direction, config.cg_iters)
    shs = float(x @ fvp(x))
    if not np.isfinite(shs) or shs <= 0:
        return None
    full = np.sqrt(2.0 * config.delta / shs) * x
    frac = 1.0
    for _ in range(config.backtracks + 1):
        cand = params + frac * full
        logp = _step_logp(model, cand, frag)
        kl = _kl_from(logp0, logp, frag)
        after = _surrogate_from(logp, frag, baseline, est)
        if kl <= config.delta and after > before and np.isfinite(after):
            return CLOResult(cand, True, before, after, kl, frac, gnorm)
        frac *= config.backtrack_ratio
    return None


def clo_step(
    model: PolicyModel,
    params: np.ndarray,
    frag: Fragments,
    config: CLOConfig = CLOConfig(),
) -> CLOResult:
    """One trust-region step of CLO from `params` (the policy that the KL bound is measured from).

    Computes in the dtype of `params` (the agent uses float32, the tests float64).

    `config.direction` "return_weighted" searches along F^-1 of `return_weighted_score` instead of
    the IS gradient. Why: at theta the IS gradient weighs a D_z stretch by prod pi_theta/mu, which is
    ~0 for a stretch of braking (pi_theta(brake) ~ 0.001 per step), so it only sees one-step
    advantages under the meta-policy's continuation and cannot find "brake for 1 s"; the
    return-weighted score does see it. The step is still scaled to the KL radius and accepted only
    where the exact mean KL <= delta and the exact IS surrogate (ratios pi'/mu) improves, so the
    result is a feasible, improving point of the same CLO problem.

    The return-weighted direction need not be an ascent direction of the IS surrogate: without masks
    it equals the IS gradient at the behaviour policy (every ratio is 1), but with masks the masked
    policy's ratios at mu are 1/Z(s) per allowed step (and 0 after a forbidden one), and the
    reweighting can turn it downhill (seed 425 of the step test: cosine -0.03 with the gradient).
    So when no fraction of it is accepted, the step falls back to the IS gradient's direction;
    `info["direction"]` says which one was taken.
    """
    est = config.estimator
    b = _baseline(frag, est) if config.baseline else 0.0
    logp0 = _step_logp(model, params, frag)
    before = _surrogate_from(logp0, frag, b, est)
    g = _grad_from(model, params, logp0, frag, b, est)
    if config.direction == "return_weighted":
        rw = return_weighted_score(model, params, logp0, frag, b if est == "per_decision" else 0.0)
        res = _trust_region_search(model, params, frag, logp0, rw, before, b, config)
        if res is not None:
            res.info["direction"] = 1.0  # 1: return-weighted, 0: the IS gradient
            return res
    res = _trust_region_search(model, params, frag, logp0, g, before, b, config)
    if res is not None:
        res.info["direction"] = 0.0
        return res
    return CLOResult(params, False, before, before, 0.0, 0.0, float(np.linalg.norm(g)))
