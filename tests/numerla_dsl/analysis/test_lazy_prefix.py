"""The lazily grown prefix (`Session.grow`, issue 20) against the whole prefix.

SSC102 and every `Session.find` query (SSC104, SSC105) add an earlier rule's `not when_j` only once
a model of the query so far is a mode where rule j holds. The verdicts must be those of the
reference pass (`reduce_prefix=False`), which asks every query with its whole prefix:
* on random files of nested rules and on the bench's random and crosswalk shapes (where a rule
  meets dozens of earlier ones), with the prefix grown lazily however short it is (`LAZY_MIN` 0)
  and after a single round (`LAZY_ROUNDS` 1, the rest added at once);
* `grow` answers a region as the whole region does, and a model it gives is a mode of the whole.
"""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import HealthCheck, given, settings

from numerla_dsl.analysis import no_mode, ordered_pass, session
from numerla_dsl.frontend import check
from numerla_dsl.interpreter import holds
from runtime.applications.bench.lint_shapes import SHAPES
from tests.strategies import nested_files

SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _ir(text: str):
    ir, diags = check(text, "lazy.ssc")
    assert ir is not None, [d.message for d in diags]
    return ir


def _verdicts(diags) -> list[tuple[str, str | None]]:
    return sorted((d.code, d.rule) for d in diags)


@pytest.fixture
def always_lazy(monkeypatch):
    monkeypatch.setattr(session, "LAZY_MIN", 0)


def _agree(ir) -> None:
    lazy = ordered_pass.run(ir, 60.0)
    whole = ordered_pass.run(ir, 60.0, reduce_prefix=False)
    assert not any(d.code == "SSC107" for d in lazy + whole)
    assert _verdicts(lazy) == _verdicts(whole)


@SETTINGS
@given(text=nested_files())
def test_lazy_prefixes_give_the_verdicts_of_whole_ones(text: str) -> None:
    saved = session.LAZY_MIN
    session.LAZY_MIN = 0
    try:
        _agree(_ir(text))
    finally:
        session.LAZY_MIN = saved


@pytest.mark.parametrize("shape,n", [("random", 150), ("random", 300), ("crosswalk", 120), ("enums", 120)])
def test_lazy_prefixes_on_the_dense_bench_shapes(always_lazy, shape: str, n: int) -> None:
    _agree(_ir(SHAPES[shape](n)))


def test_one_round_then_the_rest_at_once(always_lazy, monkeypatch) -> None:
    monkeypatch.setattr(session, "LAZY_ROUNDS", 1)
    _agree(_ir(SHAPES["random"](200)))


def test_grow_answers_as_the_whole_region(always_lazy) -> None:
    """For every rule of a dense file: the status of `grow` is that of the whole region, and a
    model it returns is a mode where the rule holds and no earlier overlapping rule does."""
    ir = _ir(SHAPES["random"](150))
    p = ordered_pass.new_pass(ir, None, 60.0)
    assert no_mode.check(p)[1]  # the assumptions asserted at the base level, as in the pass
    p.build_boxes(p.space)
    p.status = ["live"] * len(ir.rules)
    checked = 0
    for i in range(len(ir.rules)):
        region = p.region(i)
        where = dict(check="SSC102", what="test", rule=None, span=None)
        with p.session.scope(region.base(Fraction(0))):
            out, added = p.session.grow(region, Fraction(0), [], **where)
        whole = p.session.query(region(Fraction(0)), **where)
        assert out.status == whole.status, i
        assert set(added) <= set(region.prefix)
        if out.status == "sat":
            point = p.model_point(out.model)
            assert point is not None and holds(ir.rules[i].when, point)
            assert not any(holds(ir.rules[j].when, point) for j in region.prefix), i
            checked += len(region.prefix) > len(added)
        p.go_live(i)
    assert checked > 10  # the prefix was grown lazily, not added whole, for many rules
