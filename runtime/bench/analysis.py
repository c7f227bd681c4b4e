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
import random
import time

from runtime.bench import BenchResult

SIZES = (10, 100, 1000)
REAL_VARS = ("d_car", "v_car", "d_ped", "v_ped")
RANGES = {"d_car": (0, 120), "v_car": (0, 20), "d_ped": (-1, 20), "v_ped": (-1, 3)}
LIGHTS = ("unseen", "red", "yellow", "green")
THROTTLE = ("1.0", "0.5", "0.25", "0.0", "-0.25", "-0.5", "-1.0")


def _num(rng: random.Random, lo: float, hi: float) -> str:
    return f"{rng.uniform(lo, hi):.2f}"


def generate(n_rules: int, seed: int = 0) -> str:
    """A rule file of `n_rules` rules over the 5-variable crosswalk mode space.

    Like a large hand-written or synthesised (SSCA) table: each rule is a small cell (2-3 variables in
    intervals of 2-12 % of their range, sometimes a light condition or a two-variable comparison),
    with a few deliberate problems: 4 % shadowed (an earlier cell narrowed), 2 % vacuous, 1 % with a
    set that is empty in part of the cell (a bound moving with the mode).
    """
    rng = random.Random(seed)
    lines = [
        f"ruleset generated_{n_rules}",
        "",
        "mode {",
        *(f"  {v} : real [{RANGES[v][0]}, {RANGES[v][1]}]" for v in REAL_VARS),
        f"  light : {{{', '.join(LIGHTS)}}}",
        "}",
        "",
        f"action throttle : {{{', '.join(THROTTLE)}}}",
        "param target_speed : real [0, 15]",
        "",
        "assume light == unseen => d_ped == -1 and v_ped == -1",
        "",
    ]
    guards: list[str] = []
    for i in range(n_rules):
        kind = rng.random()
        if kind < 0.04 and guards:
            when = f"{rng.choice(guards)} and light != yellow"  # shadowed by that earlier rule
        elif kind < 0.06:
            when = rng.choice(["v_car > 25", "light == unseen and v_ped > 0", "d_car < 3 and d_car > 4"])
        else:
            conj = []
            for v in rng.sample(REAL_VARS, rng.randint(2, 3)):
                lo, hi = RANGES[v]
                w = rng.uniform(0.02, 0.12) * (hi - lo)
                a = rng.uniform(lo, hi - w)
                conj.append(f"{a:.2f} <= {v} < {a + w:.2f}")
            if rng.random() < 0.3:
                conj.append(f"light in {{{', '.join(rng.sample(LIGHTS, rng.randint(1, 2)))}}}")
            if rng.random() < 0.1:
                conj.append(f"d_car - {rng.randint(2, 6)} * v_car > {_num(rng, -60, 60)}")
            when = " and ".join(conj)
            guards.append(when)
        allow_kind = rng.random()
        if allow_kind < 0.01:
            allow = "target_speed <= d_ped"  # empty where the pedestrian is unseen (d_ped = -1)
        elif allow_kind < 0.3:
            allow = "*"
        elif allow_kind < 0.6:
            allow = f"throttle <= {rng.choice(THROTTLE)}"
        elif allow_kind < 0.8:
            allow = f"throttle in {{{', '.join(rng.sample(THROTTLE, 3))}}}, target_speed <= {rng.randint(3, 15)}"
        else:
            allow = f"target_speed <= v_car + {rng.randint(0, 5)}, throttle != 1.0"
        lines += [f"rule r{i}:", f"  when {when}", f"  allow {allow}", ""]
    lines += [
        "otherwise allow throttle <= 0",
        "",
        "fallback throttle = -1.0, target_speed = 0",
        "",
        "require no_push_on_green: light == green and d_car < 10 => throttle <= 0.5",
        "require slow_when_slow: v_car < 1 => target_speed <= 20",
        "",
    ]
    return "\n".join(lines)


def poly_generate(n_rules: int, seed: int = 0) -> str:
    """`generate` with polynomial guards (v2): a third of the cells also test a stopping distance
    (`d_car - 0.05 * v_car^2`), a product (`v_car * v_ped`) or a distance `abs(d_ped - c)`."""
    rng = random.Random(seed + 1)
    out = []
    for line in generate(n_rules, seed).split("\n"):
        if line.startswith("  when ") and rng.random() < 1 / 3:
            extra = rng.choice([f"d_car - 0.05 * v_car^2 > {_num(rng, -20, 100)}", f"v_car * v_ped < {_num(rng, -5, 60)}",
                                f"abs(d_ped - {_num(rng, 0, 20)}) < {_num(rng, 1, 10)}"])
            line = f"{line} and {extra}"
        out.append(line)
    return "\n".join(out)


def _lint_v2(quick: bool) -> list[BenchResult]:
    """(v2) Lint of the rewritten crosswalk against the version-1 file, and a 1000-rule file with
    polynomial guards (its SSC107 count says where Z3 ran out of time: reported, never a pass)."""
    from pathlib import Path

    from numerla_dsl.lint import LintOptions, lint_text

    root = Path(__file__).resolve().parents[2]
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


def _times(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return sorted(out)


def _time(fn, repeat: int) -> float:
    return _times(fn, repeat)[0]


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
        runs = _times(lambda: run_all(ir, options), repeat)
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
