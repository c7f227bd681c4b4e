"""`numerla bench --only analysis`: the Z3 analyses (SSC101-SSC108) on generated rule files.

Files of 10, 100 and 1000 rules over 5 mode variables (4 real, 1 enumeration), one discrete action,
one moving-bound param and two requirements, generated with a fixed seed (see `generate`).
Each figure is the full `run_all` time (best of 5 runs; it includes building the compiled
function for the replays, reported separately too); its baseline, measured in the same run, is the
naive approach: a fresh solver (space, assumptions, query) for every rule query, without prefilters
or overlap filtering (for 1000 rules measured on every 10th rule and scaled, see `naive`). The growth with the rule count is reported as the exponent of a power law fitted to
the three sizes.
"""

from __future__ import annotations

import math
import time

from numerla_dsl.random_rules import generate, poly_generate
from runtime.applications.bench import BenchResult, timings

SIZES = (10, 100, 1000)
def _lint_v2(quick: bool) -> list[BenchResult]:
    """(v2) Lint of the rewritten crosswalk against the version-1 file, and a 1000-rule file with
    polynomial guards (its SSC107 count says where Z3 ran out of time: reported, never a pass)."""
    from pathlib import Path

    from numerla_dsl.lint import LintOptions, lint_text

    root = Path(__file__).resolve().parents[3]
    repeat = 1 if quick else 3
    texts = {"v1": (root / "tests" / "numerla_dsl" / "analysis" / "crosswalk_v1.ssc").read_text(),
             "v2": (root / "rules" / "crosswalk.ssc").read_text(),
             "exact": (root / "rules" / "exact" / "crosswalk.ssc").read_text()}
    times = {k: _time(lambda t=t: lint_text(t, f"{k}.ssc", LintOptions(timeout=60.0)), repeat) for k, t in texts.items()}
    out = [BenchResult("analysis", "lint crosswalk v1 file", times["v1"], "s")]
    out.append(BenchResult("analysis", "lint crosswalk v2 (rules/crosswalk.ssc)", times["v2"], "s", baseline=times["v1"],
                           baseline_name="crosswalk v1 file, same run", goal="no slower than v1"))
    out.append(BenchResult("analysis", "lint crosswalk v2 with v^2 (rules/exact/crosswalk.ssc)", times["exact"], "s",
                           baseline=times["v1"], baseline_name="crosswalk v1 file, same run"))
    linear = generate(1000)
    poly = poly_generate(1000)
    lin_s = _time(lambda: lint_text(linear, "g.ssc", LintOptions(timeout=60.0)), 1)
    t0 = time.perf_counter()
    diags = lint_text(poly, "poly.ssc", LintOptions(timeout=60.0))
    poly_s = time.perf_counter() - t0
    unknown = sum(d.code == "SSC107" for d in diags)
    out.append(BenchResult("analysis", f"lint 1000 rules with polynomial guards ({unknown} SSC107 inconclusive)", poly_s, "s",
                           baseline=lin_s, baseline_name="the same file without them", goal="<= 5 s"))
    return out


def naive(ir, stride: int = 1) -> float:
    """The baseline, in seconds: every query on a fresh solver, no prefilters, every earlier rule in
    the prefix. With `stride` k only every k-th rule's queries are run and their time is multiplied by
    k (each rule's queries are independent fresh solvers, so the total is their sum): the full naive
    pass over 1000 rules takes minutes."""
    import z3

    from numerla_dsl.analysis.empty_predicate import empty_pred
    from numerla_dsl.analysis.smt import SymbolicCompiler

    c = SymbolicCompiler(ir)
    base = [*c.domain, *c.control_domain, *(c.pred(a.pred) for a in ir.assumes)]
    guards = [c.pred(r.when) for r in ir.rules]
    negs = [c.pred(r.when, False) for r in ir.rules]

    def sat(*extra: str) -> bool:
        s = z3.Solver(ctx=c.ctx)
        s.from_string(c.script([*base, *extra]))
        return s.check() == z3.sat

    start = time.perf_counter()
    sat()  # SSC108
    sat(*negs)  # SSC101 / SSC106
    once = time.perf_counter() - start
    start = time.perf_counter()
    for i in range(0, len(ir.rules), stride):
        r = ir.rules[i]
        if not sat(guards[i]):  # SSC103
            continue
        prefix = negs[:i]
        if not sat(guards[i], *prefix):  # SSC102
            continue
        sat(guards[i], *prefix, c.pred(empty_pred(ir, r.allow)))  # SSC104
        for q in ir.requires:  # SSC105
            sat(guards[i], *prefix, c.pred(q.pred), c.allows(r.allow), c.pred(q.constraint, False))
    return once + (time.perf_counter() - start) * stride


def _time(fn, repeat: int) -> float:
    return timings(fn, repeat)[0]


def run(quick: bool) -> list[BenchResult]:
    from numerla_dsl.analysis import run_all
    from numerla_dsl.frontend import check
    from numerla_dsl.lint import LintOptions

    options = LintOptions(timeout=60.0)
    results: list[BenchResult] = []
    sizes, times = [], []
    for n in SIZES:
        ir, diags = check(generate(n), f"generated_{n}.ssc")
        if ir is None:
            raise RuntimeError(f"the generated {n}-rule file does not pass the front end: {diags[:3]}")
        repeat = 1 if quick else 5  # best of 5: single runs on these machines vary by +-20%
        run_all(ir, options)  # warm-up: imports, first z3 context
        runs = timings(lambda: run_all(ir, options), repeat)
        value = runs[0]
        base = naive(ir, stride=1 if n < 1000 else (20 if quick else 10))
        goal = {100: "<= 0.2 s", 1000: "<= 1 s"}.get(n)
        results.append(
            BenchResult("analysis", f"run_all {n} rules", value, "s", baseline=base,
                        baseline_name="naive: fresh solver per query", goal=goal)
        )
        if len(runs) > 1:
            results.append(
                BenchResult("analysis", f"  run_all {n} rules, median of {len(runs)}", runs[len(runs) // 2], "s",
                            baseline=base, baseline_name="naive: fresh solver per query")
            )
        from numerla_dsl.compiled import Ruleset

        compile_s = _time(lambda: Ruleset.from_ir(ir, lazy=True), 1)
        results.append(
            BenchResult("analysis", f"  of which Ruleset.from_ir {n} rules (replays, lazy)", compile_s, "s",
                        baseline=value, baseline_name="run_all")
        )
        sizes.append(n)
        times.append(value)
    # Growth: least-squares slope of log(time) against log(rules).
    xs = [math.log(n) for n in sizes]
    ys = [math.log(t) for t in times]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    results.append(BenchResult("analysis", "growth exponent (time ~ rules^k), fit 10-1000", slope, "k"))
    last = math.log(times[-1] / times[-2]) / math.log(sizes[-1] / sizes[-2])
    results.append(BenchResult("analysis", "growth exponent, 100 -> 1000 rules", last, "k"))
    results += _lint_v2(quick)
    return results


__all__ = ["generate", "naive", "poly_generate", "run"]
