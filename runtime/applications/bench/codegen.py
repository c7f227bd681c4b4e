"""Bench group `codegen`: what one decision costs in the generated C, next to the Python decide.

For every shipped rule file (rules/*.ssc): the C code from `numerla compile --target c`, built with
gcc -O2 under the strict flags, decides N seeded modes drawn uniformly from the mode space
(`<prefix>_decide_batch`, one ctypes call, so the figure is the C loop itself); the baseline is
`Ruleset.decide` on a vector in the same run, one call per mode. Also `decide_batch` per mode, for
scale. Figures are the best of three repetitions (these machines are shared and noisy).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from runtime.applications.bench import BenchResult, timings

RULES = Path(__file__).resolve().parents[3] / "rules"


def _modes(ruleset, n: int, seed: int = 0) -> np.ndarray:  # noqa: ANN001
    from numerla_dsl.ir import RealVar

    rng = np.random.default_rng(seed)
    cols = []
    for v in ruleset.ir.mode:
        if isinstance(v, RealVar):
            cols.append(rng.uniform(float(v.lo), float(v.hi), n))
        else:
            cols.append(rng.integers(0, len(v.members), n).astype(float))
    return np.stack(cols, axis=1)


def run(quick: bool) -> list[BenchResult]:
    import numerla_dsl
    from numerla_dsl.target.c import generate
    from numerla_dsl.target.c_build import CLibrary, build

    n_c, n_py = (100_000, 5_000) if quick else (1_000_000, 50_000)
    out: list[BenchResult] = []
    with tempfile.TemporaryDirectory() as folder:
        for path in sorted(RULES.glob("*.ssc")):
            rs = numerla_dsl.load(path)
            src = generate(rs, prefix=path.stem)
            lib = CLibrary(build(src, folder, "gcc", "-O2"), src)
            X = _modes(rs, n_c)
            c_ns = timings(lambda: lib.decide_batch(X), 3)[0] / n_c * 1e9
            rows = X[:n_py].tolist()
            decide = rs.decide
            py_ns = timings(lambda: [decide(r) for r in rows], 3)[0] / n_py * 1e9
            batch_ns = timings(lambda: rs.decide_batch(X[:n_py * 4]), 3)[0] / (n_py * 4) * 1e9
            name = path.name
            out.append(BenchResult("codegen", f"C decide ({name})", c_ns, "ns/decision", py_ns, None,
                                   "Python Ruleset.decide", "tens of ns"))
            out.append(BenchResult("codegen", f"Python decide_batch ({name})", batch_ns, "ns/decision", py_ns, None,
                                   "Python Ruleset.decide"))
    return out
