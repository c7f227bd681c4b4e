"""Witnesses from the solver (`Session.find`): with the prefix grown lazily (`_find_lazy`, the
pass) the exact model is tried before the interior margins, with the whole prefix (`find`, the
reference pass `reduce_prefix=False`) the margin 1e-9 comes first. The same witnesses are tried,
so the verdicts and whether each witness replays must agree, and every witness must replay
(`replay_oracle`, which uses no analysis code). The point searches are switched off here, so
every SSC104 / SSC105 witness is the solver's."""

from __future__ import annotations

import pytest

from numerla_dsl.analysis import empty_set, ordered_pass, requirements, session
from numerla_dsl.analysis.reporting import NOT_REPLAYED
from numerla_dsl.compiled import Ruleset
from numerla_dsl.frontend import check
from numerla_dsl.random_rules import generate
from runtime.applications.bench.lint_shapes import SHAPES
from tests.numerla_dsl.analysis.replay_oracle import replay_problem

FILES = {"random_120": SHAPES["random"](120), "generated_40": generate(40, seed=2),
         "generated_120": generate(120, seed=3)}


@pytest.fixture
def solver_witnesses(monkeypatch):
    monkeypatch.setattr(ordered_pass.Pass, "find_point", lambda self, *a, **k: None)
    monkeypatch.setattr(requirements, "find_in_pieces", lambda *a, **k: None)
    monkeypatch.setattr(empty_set, "find_in_pieces", lambda *a, **k: None)
    monkeypatch.setattr(session, "LAZY_MIN", 0)


@pytest.mark.parametrize("name", sorted(FILES))
def test_lazy_and_whole_finds_agree_and_every_witness_replays(solver_witnesses, name: str) -> None:
    ir, diags = check(FILES[name], name)
    assert ir is not None, [d.message for d in diags]
    rs = Ruleset.from_ir(ir)
    runs = []
    for reduce_prefix in (True, False):
        found = ordered_pass.run(ir, 60.0, reduce_prefix=reduce_prefix)
        assert not any(d.code == "SSC107" for d in found)
        witnessed = [d for d in found if d.code in ("SSC104", "SSC105")]
        for d in witnessed:
            assert replay_problem(ir, d, rs) is None, (d.message, replay_problem(ir, d, rs))
        runs.append(sorted((d.code, d.rule or "", d.line, NOT_REPLAYED in d.notes) for d in witnessed))
    lazy, whole = runs
    assert lazy == whole
    assert name != "random_120" or any(code == "SSC105" for code, *_ in lazy)  # (the solver was asked)
