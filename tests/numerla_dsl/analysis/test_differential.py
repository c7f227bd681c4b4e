"""Differential tests: the analyses' verdicts against dense random sampling of the mode space.

For random rule files (`tests.strategies.rulesets`: 2-6 real and enumerated variables), thousands of
modes (uniform, plus every guard threshold and the floats either side of it, plus every enumeration
member) are decided by the compiled function, the assumptions evaluated exactly by the reference
interpreter. Then:
* a gap or an empty set that sampling finds must be reported (SSC101 / SSC104 for that decider);
* a rule reported shadowed or vacuous (SSC102 / SSC103) never decides on any sample, an `otherwise`
  reported unreachable (SSC106) never decides, and SSC108 means no sample satisfies the assumptions;
* a requirement reported violated (SSC105) is shown violated by its own counterexample;
* these small files never leave the solver undecided (no SSC107).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl import ir as I
from numerla_dsl.analysis import run_all
from numerla_dsl.compiled import Ruleset
from numerla_dsl.lint import LintOptions
from tests.numerla_dsl.analysis.replay_oracle import replay_problem
from tests.numerla_dsl.analysis.verdict_oracle import check_verdicts
from tests.strategies import rulesets

N_UNIFORM = 3000


def sample_modes(gen, seed: int) -> np.ndarray:
    ir = gen.ir
    rng = np.random.default_rng(seed)
    cols = []
    for v in ir.mode:
        if isinstance(v, I.RealVar):
            lo, hi = float(v.lo), float(v.hi)
            special = [lo, hi]
            for t in gen.thresholds.get(v.name, []):
                f = float(t)
                special += [f, math.nextafter(f, math.inf), math.nextafter(f, -math.inf)]
            special = [x for x in special if v.lo <= x <= v.hi]
            col = rng.uniform(lo, hi, N_UNIFORM)
            col[: len(special) * 40] = np.resize(special, min(N_UNIFORM, len(special) * 40))
            cols.append(rng.permutation(col))
        else:
            cols.append(rng.integers(0, len(v.members), N_UNIFORM).astype(float))
    return np.column_stack(cols)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(gen=rulesets(max_rules=6), seed=st.integers(0, 2**16))
def test_verdicts_agree_with_dense_sampling(gen, seed: int) -> None:
    _agree_with_sampling(gen, seed)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(gen=rulesets(max_rules=5, v2=True), seed=st.integers(0, 2**16))
def test_v2_verdicts_agree_with_dense_sampling(gen, seed: int) -> None:
    """Polynomials, min/max/abs and named predicates: nonlinear real arithmetic in Z3, interval
    arithmetic in the prefilters, error-bounded floats in the sampling."""
    _agree_with_sampling(gen, seed, v2=True)


def _agree_with_sampling(gen, seed: int, v2: bool = False) -> None:
    ir = gen.ir
    found = run_all(ir, LintOptions(timeout=20.0))
    codes = [d.code for d in found]
    if not v2:
        assert "SSC107" not in codes, [d.message for d in found]
    check_verdicts(gen, sample_modes(gen, seed), found, v2=v2)
    if "SSC108" in codes:
        return
    # The parsed text gives the same verdicts as the IR built directly.
    from numerla_dsl.frontend import check

    parsed, diags = check(gen.text, "gen.ssc")
    if parsed is not None:
        again = run_all(parsed, LintOptions(timeout=20.0))
        if "SSC107" not in codes:
            assert sorted((d.code, d.rule or "") for d in again) == sorted((d.code, d.rule or "") for d in found)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(gen=rulesets(max_rules=20, depth=3))
def test_larger_random_files_analyse_without_errors_and_replay(gen) -> None:
    ir = gen.ir
    found = run_all(ir, LintOptions(timeout=20.0))
    assert all(d.code.startswith("SSC10") or d.code in ("SSC110", "SSC140", "SSC141") for d in found)  # analysis codes only
    assert "SSC107" not in {d.code for d in found}
    rs = Ruleset.from_ir(ir)
    for d in found:
        if d.code in ("SSC101", "SSC104", "SSC105"):
            assert replay_problem(ir, d, rs) is None, (d.message, replay_problem(ir, d, rs))
