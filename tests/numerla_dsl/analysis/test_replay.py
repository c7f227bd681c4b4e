"""Every counterexample the analyses report replays through the compiled function and shows its
problem (checked by `replay_oracle`, which does not use the analysis code)."""

from __future__ import annotations

from pathlib import Path

import pytest

from numerla_dsl.analysis import run_all
from numerla_dsl.compiled import Ruleset
from numerla_dsl.frontend import check
from numerla_dsl.lint import LintOptions
from runtime.bench.analysis import generate
from tests.numerla_dsl.analysis.replay_oracle import replay_problem

CASES = Path(__file__).parent / "cases"
SOURCES = {p.name: p.read_text() for p in sorted(CASES.glob("*.ssc"))}
SOURCES.update({f"generated_{n}": generate(n, seed=s) for n, s in ((10, 1), (40, 2), (120, 3))})
WITH_WITNESS = {"SSC101", "SSC104", "SSC105"}


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_every_counterexample_replays(name: str) -> None:
    ir, diags = check(SOURCES[name], name)
    assert ir is not None, diags
    found = run_all(ir, LintOptions(timeout=30.0))
    rs = Ruleset.from_ir(ir)
    for d in found:
        if d.code in WITH_WITNESS:
            assert d.counterexample is not None, d
            assert d.counterexample.exact, d  # the exact rationals travel with the floats
            assert replay_problem(ir, d, rs) is None, (d.message, replay_problem(ir, d, rs))
        else:
            assert d.counterexample is None


def test_the_suite_has_counterexamples_of_every_kind() -> None:
    codes = set()
    for name, text in SOURCES.items():
        ir, _ = check(text, name)
        codes |= {d.code for d in run_all(ir, LintOptions(timeout=30.0))}
    assert WITH_WITNESS <= codes
