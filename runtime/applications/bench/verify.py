"""`numerla bench --only verify`: machine-checked safety.

* `verify rules/crosswalk.ssc` (parse, check, prove; best of 3) next to `lint` of the same file
  (front end and the analyses SSC101-SSC108) measured in the same run, its baseline. When the shipped
  file carries no safety model yet, the crosswalk fixture with its model
  (`tests/numerla_dsl/verify/crosswalk_v1.ssc`) is measured and named in the result.
* SSC109 alone on a generated 100-rule file with linear dynamics (a car on a line, speed bands; see
  `numerla_dsl.random_rules.banded`), best of 3, next to lint of that file in the same run.
* A deep counterexample: the crosswalk mutant `coast_7_short` (`runtime.applications.mutation`) collides 15-60
  decisions into an episode. Falsification's time to a confirmed counterexample from `init`, next to
  bounded model checking from `init` to depth 5 (quick: 4) in the same run, which is still clean
  there (its cost roughly doubles per decision step).
"""

from __future__ import annotations

import time
from pathlib import Path

from numerla_dsl.random_rules import banded
from runtime.applications.bench import BenchResult

ROOT = Path(__file__).resolve().parents[3]


def _best(fn, repeat: int = 3) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def run(quick: bool) -> list[BenchResult]:
    from numerla_dsl.frontend import check_with_safety
    from numerla_dsl.lint import LintOptions, lint_text
    from numerla_dsl.verify import inductive
    from numerla_dsl.verify.encode import Unrolling
    from numerla_dsl.verify.pipeline import VerifyOptions, verify
    from numerla_dsl.verify.solver import DeadlineSolver

    shipped = ROOT / "rules" / "crosswalk.ssc"
    text = shipped.read_text()
    _, model, _ = check_with_safety(text, str(shipped))
    path = shipped
    if model is None or model.dynamics is None:
        path = ROOT / "tests" / "numerla_dsl" / "verify" / "crosswalk_v1.ssc"
        text = path.read_text()
    shown = str(path.relative_to(ROOT))
    repeat = 1 if quick else 3

    def prove():
        ruleset, model, _ = check_with_safety(text, shown)
        return verify(ruleset, model, shown, VerifyOptions(timeout=60))

    t_verify, result = _best(prove, repeat)
    t_lint, _ = _best(lambda: lint_text(text, shown, LintOptions(timeout=60)), repeat)
    out = [BenchResult("verify", f"verify {shown}: {result.verdict} ({result.method})", t_verify, "s", t_lint, None,
                       f"lint {shown}", "<= 10 s")]

    bands = banded(100)
    ruleset, model, _ = check_with_safety(bands, "bands.ssc")

    def ssc109():
        u = Unrolling(ruleset, model)
        return inductive.check(u, DeadlineSolver(u.ctx, time.monotonic() + 60), u.invariant)

    t_109, answer = _best(ssc109, repeat)
    t_lint100, _ = _best(lambda: lint_text(bands, "bands.ssc", LintOptions(timeout=60)), repeat)
    out.append(BenchResult("verify", f"SSC109 on 100 rules, linear dynamics ({'inductive' if answer.status == 'unsat' else answer.status})",
                           t_109, "s", t_lint100, None, "lint of the same file", "<= 2 s"))
    out.append(_deep_counterexample(quick))
    return out


def _deep_counterexample(quick: bool) -> BenchResult:
    from numerla_dsl.frontend import check_with_safety
    from numerla_dsl.verify import bmc, falsify
    from numerla_dsl.verify.encode import Unrolling
    from numerla_dsl.verify.solver import DeadlineSolver
    from runtime.applications.mutation import MUTANTS, apply

    mutant = next(m for m in MUTANTS if m.name == "coast_7_short")
    text = apply((ROOT / "tests" / "numerla_dsl" / "verify" / "crosswalk_v1.ssc").read_text(), mutant)
    ruleset, model, _ = check_with_safety(text, "coast_7_short.ssc")
    u = Unrolling(ruleset, model)
    start = time.perf_counter()
    found = falsify.search(u, time.monotonic() + 120, runs=5000, horizon=300, seed=0)
    t_falsify = time.perf_counter() - start
    depth = 4 if quick else 5
    u = Unrolling(ruleset, model)
    search = bmc.Bmc(u, DeadlineSolver(u.ctx, time.monotonic() + 300))
    start = time.perf_counter()
    for _ in range(depth + 1):
        status, _, _ = search.next_depth()
        if status != "unsat":
            break
    t_bmc = time.perf_counter() - start
    what = f"counterexample at depth {len(found.trace.steps) - 1}, run {found.run + 1}" if found.trace else f"none in {found.runs} runs"
    return BenchResult("verify", f"falsification, crosswalk mutant coast_7_short ({what})", t_falsify, "s", t_bmc, None,
                       f"bmc from init to depth {search.depth} (clean)", "")
