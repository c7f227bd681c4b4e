"""`numerla bench --only dsl`: the compiled SSC function against the reference interpreter.

Figures (each next to the interpreter measured in the same run):

* single-mode decision latency, median and p99, for generated 20-rule and 200-rule files
  (goal: median <= 10 us at 20 rules, more than 20x faster than the interpreter);
* (v2) single-mode decide on the rewritten crosswalk files (rule families; v^2) against the
  version-1 file in the same run (goal: within 1.5x);
* decisions with moving interval ends (30 rules; float-exact ends): single-mode latency against
  the interpreter, and the batch against the single-mode function called once per mode (the
  batch rounds a `+-x + c` end vectorised, any other moving end in a loop over the rows);
* batch throughput in modes per second for 10^6 modes (goal: >= 5e6 modes/s at 20 rules on one
  core). The batch runs in a child process started with OPENBLAS/OMP/MKL threads = 1 (and torch
  threads = 1): the BLAS thread count is fixed when numpy loads, so it cannot be lowered later.

The rule files are generated (seeded) in the shape of `rules/crosswalk.ssc`: speed bands with a
stopping-distance comparison over two variables, pedestrian and light tests, some allowed sets
with bounds that move with the mode, and an `otherwise`. They go through the real front end.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time
from typing import Any

from numerla_dsl.random_rules import crosswalk_like as rule_text
from runtime.applications.bench import BenchResult

GROUP = "dsl"


def random_modes(n: int, seed: int = 1) -> list[dict[str, Any]]:
    rng = random.Random(seed)
    lights = ["unseen", "red", "yellow", "green"]
    return [
        {
            "d_car": rng.uniform(0, 120),
            "v_car": rng.uniform(0, 20),
            "d_ped": rng.uniform(-1, 20),
            "v_ped": rng.uniform(-1, 3),
            "light": rng.choice(lights),
        }
        for _ in range(n)
    ]


def _latencies(fn: Any, modes: list[dict[str, Any]], repeat: int) -> list[float]:
    """Per-call wall time in us (perf_counter_ns around each call; its own cost is ~0.05 us)."""
    clock = time.perf_counter_ns
    out: list[float] = []
    for _ in range(repeat):
        for m in modes:
            t0 = clock()
            fn(m)
            out.append((clock() - t0) / 1000.0)
    return out


def _pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))]


def _single(n_rules: int, quick: bool) -> list[BenchResult]:
    import numerla_dsl
    from numerla_dsl.interpreter import Interpreter

    rs = numerla_dsl.parse(rule_text(n_rules), f"bench{n_rules}.ssc")
    oracle = Interpreter(rs.ir)
    modes = random_modes(2000 if not quick else 300)
    for m in modes[:200]:  # warm up, and make sure both agree on what is being timed
        assert rs.decide(m).rule == oracle.decide(m).rule
    fast = _latencies(rs.decide, modes, 5 if not quick else 2)
    slow = _latencies(oracle.decide, modes[: (500 if not quick else 100)], 1)
    goal_med = "<= 10 us, > 20x faster than the interpreter" if n_rules == 20 else "> 20x faster than the interpreter"
    # The worst case: modes where `otherwise` decides, so every guard is evaluated.
    worst = [m for m in modes if rs.decide(m).source == "otherwise"][:300]
    extra = []
    if worst:
        w_fast = _latencies(rs.decide, worst, 5 if not quick else 2)
        w_slow = _latencies(oracle.decide, worst[:100], 1)
        extra.append(
            BenchResult(
                GROUP,
                f"decide, {n_rules} rules, every guard tried (otherwise decides), median",
                _pct(w_fast, 0.5),
                "us",
                baseline=_pct(w_slow, 0.5),
                baseline_name="interpreter median",
            )
        )
    return extra + [
        BenchResult(
            GROUP,
            f"decide, {n_rules} rules, median",
            _pct(fast, 0.5),
            "us",
            baseline=_pct(slow, 0.5),
            baseline_name="interpreter median",
            goal=goal_med,
        ),
        BenchResult(
            GROUP,
            f"decide, {n_rules} rules, p99",
            _pct(fast, 0.99),
            "us",
            baseline=_pct(slow, 0.99),
            baseline_name="interpreter p99",
        ),
    ]


def _batch_worker(n_rules: int, n_modes: int, reps: int) -> dict[str, float]:
    """Runs in the child process (one BLAS / torch thread)."""
    import numpy as np
    import torch

    torch.set_num_threads(1)
    import numerla_dsl
    from numerla_dsl.interpreter import Interpreter

    rs = numerla_dsl.parse(rule_text(n_rules), f"bench{n_rules}.ssc")
    rng = np.random.default_rng(3)
    X = np.column_stack(
        [
            rng.uniform(0, 120, n_modes),
            rng.uniform(0, 20, n_modes),
            rng.uniform(-1, 20, n_modes),
            rng.uniform(-1, 3, n_modes),
            rng.integers(0, 4, n_modes).astype(float),
        ]
    )
    rs.decide_batch(X[:1000])  # warm up
    runs = [_timed(lambda: rs.decide_batch(X)) for _ in range(reps)]
    oracle = Interpreter(rs.ir)
    sample = X[:300].tolist()
    wall, cpu = _timed(lambda: [oracle.decide(v) for v in sample])
    return {
        "batch": n_modes / min(w for w, _ in runs),
        "batch_cpu": n_modes / min(c for _, c in runs),
        "interpreter": len(sample) / wall,
        "interpreter_cpu": len(sample) / cpu,
    }


def _timed(fn: Any) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process). On a shared machine the CPU time is what one
    core would take; the wall time also counts waiting for a core."""
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def _batch(n_rules: int, quick: bool) -> list[BenchResult]:
    n_modes = 10**5 if quick else 10**6
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-m", "runtime.applications.bench.dsl", "batch", str(n_rules), str(n_modes), "2" if quick else "3"],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    return [
        BenchResult(
            GROUP,
            f"decide_batch, {n_rules} rules, {n_modes:.0e} modes, 1 thread, {clock}",
            got[key],
            "modes/s",
            baseline=got[base],
            baseline_name=f"interpreter, one mode at a time, {clock}",
            goal=">= 5e6 modes/s" if n_rules == 20 else None,
        )
        for clock, key, base in (("wall clock", "batch", "interpreter"), ("CPU time", "batch_cpu", "interpreter_cpu"))
    ]


def _crosswalk_modes(n: int, seed: int = 2) -> list[dict[str, Any]]:
    """Modes of the shipped crosswalk's space (seen and unseen pedestrians, as the env gives them)."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        d_car = rng.uniform(0, 80)
        seen = d_car - 20 <= 15
        out.append({"d_car": d_car, "v_car": rng.uniform(0, 20),
                    "d_ped": rng.uniform(0, 10) if seen else -1.0, "v_ped": rng.choice([0.0, rng.uniform(0, 1.4)]) if seen else -1.0,
                    "light": rng.choice(["red", "yellow", "green"]) if seen else "unseen"})
    return out


def _crosswalk(quick: bool) -> list[BenchResult]:
    """Decide on the rewritten crosswalk files (grammar v2) against the version-1 file, same run."""
    from pathlib import Path

    import numerla_dsl

    root = Path(__file__).resolve().parents[3]
    v1 = numerla_dsl.load(root / "tests" / "numerla_dsl" / "analysis" / "crosswalk_v1.ssc")
    modes = _crosswalk_modes(3000 if not quick else 500)
    base = _pct(_latencies(v1.decide, modes, 5 if not quick else 2), 0.5)
    out = [BenchResult(GROUP, "decide, crosswalk v1 file (66 rules), median", base, "us")]
    for label, path in (("families + named predicates, rules/crosswalk.ssc", "rules/crosswalk.ssc"),
                        ("v^2, rules/exact/crosswalk.ssc", "rules/exact/crosswalk.ssc")):
        rs = numerla_dsl.load(root / path)
        for m in modes[:200]:
            rs.decide(m)
        med = _pct(_latencies(rs.decide, modes, 5 if not quick else 2), 0.5)
        out.append(BenchResult(GROUP, f"decide, crosswalk v2 ({label}), median", med, "us", baseline=base,
                               baseline_name="crosswalk v1 file, same run", goal="within 1.5x of v1"))
    return out


def interval_rules(n_rules: int) -> str:
    """A file whose allowed sets are intervals with ends that move with the mode: `x - c` (TwoSum,
    the vectorised batch path), `x / 3 + y / 7` (exact integers, `float_sets.linear_end`), and
    a band cut by both, so every decision rounds its ends to floats of the exact set."""
    rules = "".join(
        f"rule r{k}: when x >= {k} and x < {k + 1} allow "
        + ("p >= x - 0.5, p <= x + y" if k % 3 == 0 else "p >= x / 3 + y / 7, p <= x + 10" if k % 3 == 1
           else "p > 0.1 * x - 0.2 * y, p < x / 10 + 1")
        + "\n" for k in range(n_rules))
    return (f'ruleset intervals "moving interval bounds"\nmode {{\n  x : real [0, {n_rules}]\n  y : real [0, 10]\n}}\n'
            f"param p : real [-10, {n_rules + 20}]\n{rules}otherwise allow *\nfallback p = 0\n")


def _intervals(quick: bool) -> list[BenchResult]:
    """Decisions whose allowed sets are intervals with moving ends (float-exact ends, issue 19):
    the compiled single-mode function against the interpreter (exact Fractions), and the batch
    against the single-mode function called once per mode, in the same run."""
    import numpy as np

    import numerla_dsl
    from numerla_dsl.interpreter import Interpreter

    n_rules = 30
    rs = numerla_dsl.parse(interval_rules(n_rules), "intervals.ssc")
    oracle = Interpreter(rs.ir)
    rng = random.Random(4)
    modes = [{"x": rng.uniform(0, n_rules), "y": rng.uniform(0, 10)} for _ in range(2000 if not quick else 300)]
    for m in modes[:100]:
        assert rs.decide(m).intervals == oracle.decide(m).intervals
    fast = _latencies(rs.decide, modes, 5 if not quick else 2)
    slow = _latencies(oracle.decide, modes[:300], 1)
    X = np.array([[m["x"], m["y"]] for m in modes] * (50 if not quick else 10))
    rs.decide_batch(X[:500])
    batch_wall, _ = _timed(lambda: rs.decide_batch(X))
    rows = X.tolist()[:5000]
    single_wall, _ = _timed(lambda: [rs.decide(r) for r in rows])
    return [
        BenchResult(GROUP, f"decide, {n_rules} rules with moving interval ends, median", _pct(fast, 0.5), "us",
                    baseline=_pct(slow, 0.5), baseline_name="interpreter median (exact Fractions)"),
        BenchResult(GROUP, f"decide_batch, {n_rules} rules with moving interval ends", len(X) / batch_wall, "modes/s",
                    baseline=len(rows) / single_wall, baseline_name="decide, one mode at a time"),
    ]


def run(quick: bool) -> list[BenchResult]:
    results: list[BenchResult] = []
    results += _intervals(quick)
    results += _crosswalk(quick)
    for n_rules in (20, 200):
        results += _single(n_rules, quick)
    for n_rules in (20, 200):
        results += _batch(n_rules, quick)
    return results


if __name__ == "__main__":  # the batch child: python -m runtime.applications.bench.dsl batch N_RULES N_MODES REPS
    if len(sys.argv) == 5 and sys.argv[1] == "batch":
        print(json.dumps(_batch_worker(int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]))))
    else:
        raise SystemExit("usage: python -m runtime.applications.bench.dsl batch N_RULES N_MODES REPS")
