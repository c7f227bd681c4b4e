"""`numerla bench --only lint-cli`: the `numerla lint` process end to end, as a user runs it (issue 20).

For every shape of `runtime.applications.bench.lint_shapes` at 100, 1000 and 10,000 rules (`--quick`: 100 and
1000), the file is written to a temporary folder and linted by a fresh `numerla lint FILE --format
json` process with `--timeout` at its default: the figure is the wall time, startup included, and
its name carries the verdict (`clean`, or the codes found with their counts). Baselines measured in
the same run: `python -c pass` (the interpreter's start), and the same file with the analyses off
(`--select SSC0`: read, parse, type-check and lower only), next to each figure. The process's CPU
time is reported too: on a shared machine the wall time also counts other processes' turns (and
`--timeout` is wall-clock, so a loaded machine can turn a verdict into SSC107). The growth exponent
per shape is the least-squares slope of log(wall time) against log(rules) over the sizes, and the
slope over the last decade alone (1000 -> 10,000: at 100 rules start-up dominates and flatters the
fit); a size cut by the time-out makes it a lower bound, reported as such. At 1000 rules the front
end alone (`frontend.check`, in process, CPU) is timed against the lexer alone.

Also the front end on one 130,000-term sum in a child process (issue 19: linear chains), with its
peak memory.

Goals (issue 20; each figure says whether it meets its goal): every 1000-rule shape <= 1.5 s with a
conclusive verdict (no SSC107), 10,000 rules <= 15 s (conclusive too: a time-out is no verdict),
growth exponent <= 1.2, the front end of 1000 rules <= 0.2 s.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from runtime.applications.bench import BenchResult, timings
from runtime.applications.bench.lint_shapes import SHAPES
from runtime.applications.bench.startup import ROOT, numerla_command

GROUP = "lint-cli"
SIZES = (100, 1000, 10000)
QUICK_SIZES = (100, 1000)
# Issue 20's goals. "Conclusive" (no SSC107) is asked of 10,000 rules too: a time-out is no verdict.
GOALS = {1000: "<= 1.5 s, conclusive", 10000: "<= 15 s, conclusive"}
GOAL_SECONDS = {1000: 1.5, 10000: 15.0}
GROWTH_GOAL = 1.2
FRONT_END_RULES = 1000
FRONT_END_GOAL = 0.2  # seconds of CPU: 1000 rules parsed and checked


def lint_run(path: Path, extra: list[str] = ()) -> tuple[float, float, str]:
    """Wall time and CPU time (user + system: on a shared machine the wall time also counts the
    other processes' turns) of one `numerla lint PATH --format json` process, and its verdict."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([*numerla_command(), "lint", str(path), "--format", "json", *extra], cwd=ROOT, env=env,
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, verdict(done.stdout, done.returncode)


def verdict(stdout: str, returncode: int) -> str:
    """`clean`, or the codes with their counts (`SSC102x12 SSC107x1`), from lint's JSON output."""
    try:
        doc = json.loads(stdout)
    except json.JSONDecodeError:
        return f"exit {returncode}, no JSON"
    codes = Counter(d["code"] for f in doc["files"] for d in f["diagnostics"])
    if not codes:
        return "clean"
    return " ".join(f"{c}x{k}" for c, k in sorted(codes.items()))


def growth(sizes: list[int], times: list[float]) -> float:
    """Least-squares slope of log(time) against log(size)."""
    xs = [math.log(n) for n in sizes]
    ys = [math.log(t) for t in times]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


LONG_SUM_TERMS = 130_000

_LONG_SUM = """
import json, resource, time
from numerla_dsl.frontend import check
text = ("ruleset long\\nmode {{ x : real [0, 1] }}\\naction a : {{0, 1}}\\nrule r: when " + "+".join(["x"] * {n})
        + " < 1 allow *\\notherwise allow a == 0\\nfallback a = 0\\n")
start = time.perf_counter()
ir, _ = check(text, "long.ssc")
print(json.dumps([time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, ir is not None]))
"""


def long_sum(n: int = LONG_SUM_TERMS) -> tuple[float, float, bool]:
    """The front end on one rule whose guard is an n-term sum (issue 19): seconds and peak MB of a
    child process (`resource`), and whether it lowered."""
    done = subprocess.run([sys.executable, "-c", _LONG_SUM.format(n=n)], cwd=ROOT, capture_output=True, text=True,
                          check=False, env={**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", str(ROOT))})
    seconds, mb, ok = json.loads(done.stdout)
    return seconds, mb, ok


def _rules(text: str) -> int:
    from numerla_dsl.frontend import check

    ir, _ = check(text)
    return len(ir.rules) if ir is not None else 0


def conclusive(found: str) -> bool:
    """A verdict the user can act on: lint ran to its end (no SSC107 time-out, no crash)."""
    return "SSC107" not in found and not found.startswith("exit")


def front_end_cpu(text: str, repeat: int = 3) -> tuple[float, float]:
    """Best-of-`repeat` CPU seconds of `frontend.check` (read text -> parse -> check -> lower) in
    this process, and of the lexer alone (`descent.tokens`, the baseline: the least any front end
    must do)."""
    from numerla_dsl.descent import tokens
    from numerla_dsl.frontend import check

    return (timings(lambda: check(text), repeat, time.process_time)[0],
            timings(lambda: tokens(text), repeat, time.process_time)[0])


def _growth_results(shape: str, counts: list[int], times: list[float], cut: bool) -> list[BenchResult]:
    """The growth exponent over every size, and over the last decade alone (at 100 rules the
    process's start-up dominates, which flatters the fit over all sizes). A size cut short by the
    time-out makes both a lower bound, so they cannot meet the goal."""
    note = ", a run cut by the time-out: lower bound" if cut else ""
    goal = f"<= {GROWTH_GOAL}"
    out = []
    k = growth(counts, times)
    out.append(BenchResult(GROUP, f"{shape}: growth exponent (wall ~ rules^k), {counts[0]}-{counts[-1]}{note}", k,
                           "k", goal=goal, met=not cut and k <= GROWTH_GOAL))
    if len(counts) > 2:
        k2 = growth(counts[-2:], times[-2:])
        out.append(BenchResult(GROUP, f"{shape}: growth exponent, {counts[-2]}-{counts[-1]}{note}", k2, "k",
                               goal=goal, met=not cut and k2 <= GROWTH_GOAL))
    return out


def run(quick: bool) -> list[BenchResult]:
    sizes = QUICK_SIZES if quick else SIZES
    shapes = os.environ.get("NUMERLA_BENCH_SHAPES")  # a comma-separated subset, for profiling runs
    chosen = {k: v for k, v in SHAPES.items() if not shapes or k in shapes.split(",")}
    out: list[BenchResult] = []
    with tempfile.TemporaryDirectory(prefix="numerla-lint-cli-") as tmp:
        crosswalk = ROOT / "rules" / "crosswalk.ssc"
        lint_run(crosswalk)  # writes the bytecode once, outside the figures
        samples = []
        for _ in range(5):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", "pass"], check=False)
            samples.append(time.perf_counter() - start)
        python = sorted(samples)[len(samples) // 2]
        out.append(BenchResult(GROUP, "python -c pass (median of 5)", python, "s"))
        for shape, make in chosen.items():
            counts, times, cut = [], [], False
            for n in sizes:
                text = make(n)
                path = Path(tmp) / f"{shape}_{n}.ssc"
                path.write_text(text, encoding="utf-8")
                rules = _rules(text)
                off, off_cpu, off_verdict = lint_run(path, ["--select", "SSC0"])
                wall, cpu, found = lint_run(path)
                out.append(BenchResult(GROUP, f"{shape}, {rules} rules, analyses off: {off_verdict}", off, "s",
                                       baseline=python, baseline_name="python -c pass"))
                goal = GOALS.get(n)
                met = None if goal is None else wall <= GOAL_SECONDS[n] and conclusive(found)
                out.append(BenchResult(GROUP, f"{shape}, {rules} rules: {found}", wall, "s", baseline=off,
                                       baseline_name="analyses off", goal=goal, met=met))
                out.append(BenchResult(GROUP, f"  {shape}, {rules} rules, CPU time", cpu, "s", baseline=off_cpu,
                                       baseline_name="analyses off, CPU"))
                if n == FRONT_END_RULES:
                    fe, lex = front_end_cpu(text)
                    out.append(BenchResult(GROUP, f"  {shape}, {rules} rules, front end in process (CPU, best of 3)", fe,
                                           "s", baseline=lex, baseline_name="the lexer alone",
                                           goal=f"<= {FRONT_END_GOAL} s", met=fe <= FRONT_END_GOAL))
                counts.append(rules)
                times.append(wall)
                cut = cut or not conclusive(found)
            out.extend(_growth_results(shape, counts, times, cut))
    if not shapes:
        seconds, mb, ok = long_sum()
        ok_text = "" if ok else " (did not lower!)"
        out.append(BenchResult(GROUP, f"front end, one {LONG_SUM_TERMS}-term sum{ok_text}", seconds, "s",
                               baseline=python, baseline_name="python -c pass", goal="<= 5 s", met=ok and seconds <= 5))
        out.append(BenchResult(GROUP, f"front end, one {LONG_SUM_TERMS}-term sum, peak memory", mb, "MB",
                               goal="<= 500 MB", met=mb <= 500))
    return out


__all__ = ["conclusive", "front_end_cpu", "growth", "lint_run", "run", "verdict"]
