"""SSC110's solver path (`first_match_trap.check_rule`): where the exact model of a trap sits on a
decimal boundary that no float satisfies, the interior retries (margins) find a witness that
replays; in the pass they grow the prefix lazily from the rules the exact query needed, in the
reference pass (`reduce_prefix=False`) they ask the whole region. Both give the same verdicts,
and every witness replays (`test_replay._first_match_trap_replays`)."""

from __future__ import annotations

import pytest

from numerla_dsl.analysis import first_match_trap, ordered_pass, session
from numerla_dsl.compiled import Ruleset
from numerla_dsl.frontend import check
from tests.numerla_dsl.analysis.test_replay import _first_match_trap_replays

# `early` decides on [0.99, 1.5), `late` holds from 1.23 on (no float: float(1.23) < 123/100, so a
# model on that vertex does not replay) and shares no action with it; the rules above make the
# prefix of `early` longer
TEXT = """ruleset traps

mode {
  x : real [0, 10]
  y : real [0, 10]
}

action u : {0, 1, 2}

""" + "".join(f"rule above{k}:\n  when x < 0.5 and y >= {k} and y < {k + 1}\n  allow *\n\n" for k in range(8)) + """rule early:
  when x >= 0.99 and x < 1.5 and y > 0.33
  allow u == 0

rule late:
  when x >= 1.23 and y > 0.33
  allow u == 1

otherwise allow *

fallback u = 0
"""


@pytest.fixture
def solver_only(monkeypatch):
    """No sampled witnesses: every trap is the solver's, and its model the exact vertex."""
    monkeypatch.setattr(first_match_trap, "_sampled_traps", lambda p, j, candidates: {})
    monkeypatch.setattr(first_match_trap, "_sampled_witness", lambda p, i, j, m: None)
    monkeypatch.setattr(session, "LAZY_MIN", 0)


def _traps(reduce_prefix: bool) -> list:
    ir, diags = check(TEXT, "traps.ssc")
    assert ir is not None, [d.message for d in diags]
    found = ordered_pass.run(ir, 60.0, reduce_prefix=reduce_prefix)
    assert not any(d.code == "SSC107" for d in found)
    rs = Ruleset.from_ir(ir)
    traps = [d for d in found if d.code == "SSC110"]
    for d in traps:
        assert not any("no float mode near" in n for n in d.notes), d.message  # replayed
        _first_match_trap_replays(ir, d, rs)
    return traps


def test_an_interior_witness_of_a_trap_replays_lazily_and_whole(solver_only, monkeypatch) -> None:
    grown = []
    real_grow = session.Session.grow

    def grow(self, region, margin, added, *a, **kw):
        if kw.get("what", "").startswith("an interior witness"):
            grown.append((margin, list(added)))
        return real_grow(self, region, margin, added, *a, **kw)

    asked = []
    real_query = session.Session.query

    def query(self, formulas, **kw):
        if kw.get("what", "").startswith("an interior witness"):
            asked.append(len(formulas))
        return real_query(self, formulas, **kw)

    monkeypatch.setattr(session.Session, "grow", grow)
    monkeypatch.setattr(session.Session, "query", query)
    lazy = _traps(True)
    assert [d.rule for d in lazy] == ["late"]
    assert grown and all(m > 0 for m, _ in grown) and not asked  # the interior retries went through `grow`
    grown.clear()
    whole = _traps(False)
    assert [(d.code, d.rule, d.line) for d in whole] == [(d.code, d.rule, d.line) for d in lazy]
    assert not grown and asked  # (the reference pass asks the whole region)
