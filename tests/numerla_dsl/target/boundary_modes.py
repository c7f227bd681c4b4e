"""Vectorised modes for the differential tests of the code generators, biased to where a target can
go wrong: exactly on every float threshold of a compiled row and one or two ulps either side, on
the zero set of multi-variable rows (near-ties, exact ties on dyadic values), range ends, signed
zeros and subnormals, and outside the mode space (NaN, infinities, out of range, non-integer or
unknown enumeration indices). Seeded: the same call gives the same modes.
"""

from __future__ import annotations

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.compiled import Ruleset

_SPECIAL = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e300, -1e300])


def _nudge(x: np.ndarray, k: np.ndarray) -> np.ndarray:
    """x moved by k ulps (k in -2..2)."""
    x = x.copy()
    for step in (1, 2):
        up, down = k >= step, k <= -step
        x[up] = np.nextafter(x[up], np.inf)
        x[down] = np.nextafter(x[down], -np.inf)
    return x


def thresholds(rs: Ruleset) -> dict[int, list[float]]:
    """Per column, the floats nearest to the exact thresholds of its one-variable rows."""
    out: dict[int, list[float]] = {}
    for row in rs.lowered().rows:
        if len(row.coeffs) == 1:
            (p, c), = row.coeffs
            try:
                out.setdefault(p, []).append(float(-row.const / c))
            except OverflowError:
                pass
    return out


def boundary_modes(rs: Ruleset, n: int, seed: int = 0, bad: float = 0.01, ties: float = 0.01) -> np.ndarray:
    """(n, n_mode_vars) float64 modes; `bad` is the per-column rate of out-of-space values."""
    rng = np.random.default_rng(seed)
    ir = rs.ir
    X = np.empty((n, len(ir.mode)))
    ths = thresholds(rs)
    for p, v in enumerate(ir.mode):
        if isinstance(v, I.RealVar):
            lo, hi = float(v.lo), float(v.hi)
            width = max(hi - lo, 1.0)
            col = rng.uniform(lo - 0.02 * width, hi + 0.02 * width, n)
            cands = np.array(ths.get(p, []) + [lo, hi] + ([0.0] if lo <= 0 <= hi else []))
            on = rng.random(n) < 0.5
            col[on] = _nudge(cands[rng.integers(0, cands.size, on.sum())], rng.integers(-2, 3, on.sum()))
            quarter = rng.random(n) < 0.1  # dyadic values: exact ties of multi-variable rows happen
            col[quarter] = np.round(col[quarter] * 4) / 4
            special = rng.random(n) < bad
            col[special] = _SPECIAL[rng.integers(0, _SPECIAL.size, special.sum())]
        else:
            k = len(v.members)
            col = rng.integers(0, k, n).astype(float)
            special = rng.random(n) < bad
            col[special] = np.array([np.nan, np.inf, -1.0, float(k), 0.5, -0.0, 1e9])[rng.integers(0, 7, special.sum())]
        X[:, p] = col
    multi = [r for r in rs.lowered().rows if len(r.coeffs) > 1]
    if multi and ties > 0:
        idx = np.nonzero(rng.random(n) < ties)[0]
        which = rng.integers(0, len(multi), idx.size)
        for j, row in enumerate(multi):
            sel = idx[which == j]
            if not sel.size:
                continue
            coeffs = [(p, float(c)) for p, c in row.coeffs]
            pivot = rng.integers(0, len(coeffs), sel.size)
            for a, (p, c) in enumerate(coeffs):
                rows = sel[pivot == a]
                rest = np.full(rows.size, float(row.const))
                for q, cq in coeffs:
                    if q != p:
                        rest += cq * X[rows, q]
                X[rows, p] = _nudge(-rest / c, rng.integers(-2, 3, rows.size))
    return X


def assert_same_as_batch(got: np.ndarray, rs: Ruleset, X: np.ndarray, what: str, b=None) -> None:  # noqa: ANN001
    """`got` (a C / ONNX decision array, see CSource.decision_dtype) equals decide_batch (`b`, computed
    if not given) bit for bit."""
    b = rs.decide_batch(X) if b is None else b
    bad = (got["rule"] != b.rule_index) | (got["reason"] != b.reason_index) | (got["bad_column"] != b.bad_column)
    bad |= got["out_of_space"].astype(bool) != b.out_of_space
    for name, m in b.masks.items():
        bad |= (got["masks"][name].astype(bool) != m).any(axis=1)
    for name, iv in b.intervals.items():
        g = got["intervals"][name]
        bad |= (g["lo"].view(np.int64) != iv[:, 0].copy().view(np.int64))
        bad |= (g["hi"].view(np.int64) != iv[:, 1].copy().view(np.int64))
        bad |= (g["lo_open"].astype(bool) != b.interval_open[name][:, 0]) | (g["hi_open"].astype(bool) != b.interval_open[name][:, 1])
    if bad.any():
        i = int(np.nonzero(bad)[0][0])
        mode = {v.name: X[i, p] for p, v in enumerate(rs.ir.mode)}
        raise AssertionError(
            f"{what}: {int(bad.sum())} of {len(X)} modes differ; first: mode {mode!r} ({X[i].tolist()!r}):"
            f" {what} rule {got['rule'][i]}, reason {got['reason'][i]}, bad column {got['bad_column'][i]},"
            f" masks { {k: got['masks'][k][i].tolist() for k in b.masks} }; decide_batch rule {b.rule_index[i]}, reason {b.reason_index[i]},"
            f" bad column {b.bad_column[i]}, masks { {k: m[i].tolist() for k, m in b.masks.items()} }"
        )


def assert_batch_agrees_with_decide(rs: Ruleset, X: np.ndarray, b, sample: int, seed: int = 0) -> None:  # noqa: ANN001
    """decide_batch's `b` (the reference of the targets' tests) equals decide on a sample of X."""
    rng = np.random.default_rng(seed)
    reasons = b.reason_code  # a property over the whole batch: once
    for i in rng.choice(len(X), size=min(sample, len(X)), replace=False).tolist():
        d = rs.decide(X[i])
        index = d.index if d.source == "rule" else (-1 if d.source == "otherwise" else -2)
        code = d.reason_code or ""
        assert (index, code) == (int(b.rule_index[i]), reasons[i]), (X[i].tolist(), d, b.rule_index[i])
        for name, m in d.masks.items():
            assert np.array_equal(m, b.masks[name][i]), X[i].tolist()
        for name, (lo, hi) in d.intervals.items():
            assert (lo, hi) == tuple(b.intervals[name][i]), X[i].tolist()
            assert tuple(d.interval_open[name]) == tuple(b.interval_open[name][i]), X[i].tolist()

