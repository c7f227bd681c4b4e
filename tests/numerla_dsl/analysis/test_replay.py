"""Every counterexample the analyses report replays through the compiled function and shows its
problem (checked by `replay_oracle`, which does not use the analysis code)."""

from __future__ import annotations

from pathlib import Path

import pytest

from numerla_dsl.analysis import run_all
from numerla_dsl.compiled import Ruleset
from numerla_dsl.frontend import check
from numerla_dsl.lint import LintOptions
from numerla_dsl.random_rules import generate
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
        elif d.code == "SSC110":
            _first_match_trap_replays(ir, d, rs)
        else:
            assert d.counterexample is None


def _first_match_trap_replays(ir, d, rs: Ruleset) -> None:
    """At the SSC110 witness the earlier rule decides and allows the action; the later rule holds
    there and its own set shares no action with the decision (the reference interpreter checks)."""
    import numpy as np

    from numerla_dsl.interpreter import Interpreter

    if any("no float mode near this witness" in n for n in d.notes):
        return  # an exact witness on a boundary, said so in the diagnostic
    it = Interpreter(ir)
    mode = d.counterexample.mode
    values = it.read(mode)
    later = next(k for k, r in enumerate(ir.rules) if r.name == d.rule)
    decided = rs.decide(mode)
    assert decided.index is not None and decided.index < later, d.message
    assert it.holds(ir.rules[later].when, values)
    assert all(rs.allows(decided, k, v) for k, v in d.counterexample.action.items())
    own = it.allowed(ir.rules[later].allow, values, later, "later")
    shared = [bool((decided.masks[k] & own.masks[k]).any()) for k in decided.masks]
    assert not all(shared) or not decided.masks, d.message


def test_the_suite_has_counterexamples_of_every_kind() -> None:
    codes = set()
    for name, text in SOURCES.items():
        ir, _ = check(text, name)
        codes |= {d.code for d in run_all(ir, LintOptions(timeout=30.0))}
    assert WITH_WITNESS <= codes
