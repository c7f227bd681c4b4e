"""Upper confidence bounds on a Bernoulli risk (exact Clopper-Pearson, Hoeffding for comparison).

Clopper-Pearson is the Beta quantile (scipy.stats), which is what the binomial-CDF inversion
`binomial_cdf(k, n, p) = delta` solves in closed form.
"""

from __future__ import annotations

import math

from scipy import stats


def binomial_cdf(k: int, n: int, p: float) -> float:
    """P(X <= k) for X ~ Binomial(n, p)."""
    return float(stats.binom.cdf(k, n, p))


def clopper_pearson_upper(k: int, n: int, delta: float) -> float:
    """One-sided (1 - delta) upper bound on p after k events in n trials: P(X <= k; n, p) = delta."""
    if n <= 0:
        return 1.0
    if not 0 < delta < 1:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    if k >= n:
        return 1.0
    return float(stats.beta.ppf(1.0 - delta, k + 1, n - k))


def hoeffding_upper(k: int, n: int, delta: float) -> float:
    """The looser distribution-free bound p_hat + sqrt(ln(1/delta) / 2n)."""
    if n <= 0:
        return 1.0
    return min(1.0, k / n + math.sqrt(math.log(1.0 / delta) / (2 * n)))
