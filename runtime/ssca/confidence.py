"""Upper confidence bounds on a Bernoulli risk (exact Clopper-Pearson, Hoeffding for comparison).

scipy is not a dependency, so the Clopper-Pearson bound is found by bisection on the binomial
CDF, computed exactly enough in log space for the sample sizes SSCA uses (n up to a few thousand).
"""

from __future__ import annotations

import math


def binomial_cdf(k: int, n: int, p: float) -> float:
    """P(X <= k) for X ~ Binomial(n, p)."""
    if k < 0:
        return 0.0
    if k >= n or p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 0.0
    logp, logq = math.log(p), math.log1p(-p)
    terms = [
        math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * logp + (n - i) * logq
        for i in range(k + 1)
    ]
    top = max(terms)
    return min(1.0, math.exp(top) * sum(math.exp(t - top) for t in terms))


def clopper_pearson_upper(k: int, n: int, delta: float) -> float:
    """One-sided (1 - delta) upper bound on p after k events in n trials: P(X <= k; n, p) = delta."""
    if n <= 0:
        return 1.0
    if not 0 < delta < 1:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    if k >= n:
        return 1.0
    if k == 0:  # closed form: (1 - p)^n = delta
        return 1.0 - delta ** (1.0 / n)
    lo, hi = k / n, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        if binomial_cdf(k, n, mid) > delta:
            lo = mid
        else:
            hi = mid
    return hi


def hoeffding_upper(k: int, n: int, delta: float) -> float:
    """The looser distribution-free bound p_hat + sqrt(ln(1/delta) / 2n)."""
    if n <= 0:
        return 1.0
    return min(1.0, k / n + math.sqrt(math.log(1.0 / delta) / (2 * n)))
