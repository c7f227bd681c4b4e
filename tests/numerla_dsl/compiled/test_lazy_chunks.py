"""`Ruleset(lazy=True)` builds `_core` in chunks of `LAZY_CHUNK` rules, each when a decision first
reaches it (`codegen._lazy_chunk`): it must decide exactly as the eager function, whatever order
the chunks are reached in, build only the chunks a decision reaches, and plan the rules as the
eager build does (`lowered()` complete and equal)."""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Iterator
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl import deadline
from numerla_dsl.compiled import Ruleset, codegen
from numerla_dsl.frontend import check
from numerla_dsl.interpreter import Interpreter
from tests.strategies import as_vector, assert_same_decision, modes, rulesets

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@contextmanager
def chunk_size(n: int) -> Iterator[None]:
    with mock.patch.object(codegen, "LAZY_CHUNK", n):
        yield


@SETTINGS
@given(st.data())
def test_the_chunked_function_decides_as_the_eager_one_and_the_interpreter(data: st.DataObject) -> None:
    # small chunks, so that a random file of a dozen rules has many, reached in the drawn order
    v2 = data.draw(st.booleans(), "v2")
    gen = data.draw(rulesets(max_rules=12, v2=v2))
    size = data.draw(st.integers(1, 4), "LAZY_CHUNK")
    eager, oracle = Ruleset.from_ir(gen.ir), Interpreter(gen.ir)
    with chunk_size(size):
        lazy = Ruleset.from_ir(gen.ir, lazy=True)
        for m in data.draw(st.lists(modes(gen), min_size=1, max_size=25)):
            expected = eager.decide(m)
            assert_same_decision(expected, oracle.decide(m), f"eager, mode {m}\n{gen.text}")
            assert_same_decision(lazy.decide(m), expected, f"lazy, mode {m}\n{gen.text}")
            v = as_vector(gen.ir, m)
            if v is not None:
                assert_same_decision(lazy.decide(v), expected, f"lazy, vector {v}\n{gen.text}")
        # what a decision reached is built, nothing more: a decision by rule k needs chunk k // size
        built = lazy._chunks_built
        assert lazy._source.count("def _core") == built
        assert len(lazy._guards) == min(len(gen.ir.rules), built * size)
        # the batch path and the code generators see every rule, planned as the eager build plans them
        low, ref = lazy.lowered(), eager.lowered()
        if not gen.ir.forbids:  # (lazily the forbids' atoms are registered with the first chunk)
            assert low.rows == ref.rows and low.guards == ref.guards
        assert len(low.plans) == len(gen.ir.rules) and (low.otherwise is None) == (ref.otherwise is None)


def _slabs(n: int, forbid: bool = False) -> str:
    """Rule k holds exactly on [k, k+1): each mode names the one rule (and chunk) that decides it."""
    rules = "".join(f"rule r{k}: when x >= {k} and x < {k + 1} allow p >= {k % 3}, p <= x\n" for k in range(n))
    return (f'ruleset s "s"\nmode {{\n  x : real [0, {n + 5}]\n  e : {{a, b}}\n}}\nparam p : real [0, {n + 5}]\n'
            + ("forbid f: p > 3 when e == b\n" if forbid else "") + rules + "otherwise allow p <= 1\nfallback p = 0\n")


@pytest.mark.parametrize("forbid", [False, True])
@pytest.mark.parametrize("size", [1, 3, 64])
def test_each_chunk_holds_its_rules_and_only_reached_chunks_are_built(size: int, forbid: bool) -> None:
    # a chunk skipped, or a rule left out of (or put twice into) a chunk, decides some slab wrongly;
    # a chunk built before a decision reaches it shows in `_chunks_built`
    n = 3 * size + 2
    ir, diags = check(_slabs(n, forbid), "s.ssc")
    assert ir is not None, diags
    oracle = Interpreter(ir)
    order = list(range(n))
    np.random.default_rng(size).shuffle(order)
    with chunk_size(size):
        rs = Ruleset.from_ir(ir, lazy=True)
        assert rs._chunks_built == 0 and rs._guards == []  # nothing compiled before the first decision
        reached = 0
        for k in order:
            for e in ("a", "b"):
                mode = {"x": k + 0.5, "e": e}
                d = rs.decide(mode)
                assert d.index == k
                assert_same_decision(d, oracle.decide(mode), f"x={k + 0.5}")
            reached = max(reached, k // size + 1)
            assert rs._chunks_built == reached, (k, rs._chunks_built)
        for mode in ({"x": n + 1.0, "e": "a"}, {"x": n + 1.0, "e": "b"}, [n + 2.0, 1]):  # otherwise, at the end
            assert_same_decision(rs.decide(mode), oracle.decide(mode))
        assert rs._chunks_built == -(-n // size)


def test_a_decision_past_the_deadline_stops_at_an_unbuilt_chunk_and_the_function_recovers() -> None:
    # lint --timeout bounds the lazy build as it bounded the eager one: the decision that needs a
    # new chunk raises DeadlineExceeded (`ordered_pass.run` reports SSC107); nothing half-built
    # stays behind, and the chunks already built still decide without a clock check
    ir, _ = check(_slabs(10), "s.ssc")
    eager = Ruleset.from_ir(ir)
    with chunk_size(2):
        rs = Ruleset.from_ir(ir, lazy=True)
        rs.decide({"x": 1.5, "e": "a"})
        with deadline.bounded(time.monotonic() - 1.0):
            assert rs.decide({"x": 0.5, "e": "a"}).index == 0  # chunk 0 is built
            with pytest.raises(deadline.DeadlineExceeded, match="compiling the rules"):
                rs.decide({"x": 7.5, "e": "a"})
        assert rs._chunks_built == 1
        for x in (7.5, 9.5, 11.0, 2.5):
            mode = {"x": x, "e": "b"}
            assert_same_decision(rs.decide(mode), eager.decide(mode))


def test_a_lazy_function_batches_and_lowers_every_rule() -> None:
    ir, _ = check(_slabs(9, forbid=True), "s.ssc")
    eager = Ruleset.from_ir(ir)
    with chunk_size(2):
        rs = Ruleset.from_ir(ir, lazy=True)
        X = np.array([[k + 0.5, k % 2] for k in range(12)], dtype=float)
        got, ref = rs.decide_batch(X), eager.decide_batch(X)
        assert np.array_equal(got.rule_index, ref.rule_index)
        assert np.array_equal(got.masks["p"] if "p" in got.masks else got.intervals["p"],
                              ref.masks["p"] if "p" in ref.masks else ref.intervals["p"])
        assert len(rs.lowered().guards) == 9


def _first_holding(ir, mode: dict) -> int | None:
    """The first rule whose guard holds at an in-space mode, exactly (the interpreter's `holds`)."""
    from fractions import Fraction

    from numerla_dsl.interpreter import holds

    point = {k: (v if isinstance(v, str) else Fraction(v)) for k, v in mode.items()}
    return next((k for k, r in enumerate(ir.rules) if holds(r.when, point)), None)


@SETTINGS
@given(st.data())
def test_decide_within_gives_the_decision_or_none_where_no_rule_up_to_last_decides(data: st.DataObject) -> None:
    # what the witness replays ask ("does rule i decide here?"): the eager decision, or None, and
    # None only where the first rule holding is after `last` (or none holds); no chunk that starts
    # after `last` is built for it
    gen = data.draw(rulesets(max_rules=12, v2=data.draw(st.booleans(), "v2")))
    size = data.draw(st.integers(1, 4), "LAZY_CHUNK")
    n = len(gen.ir.rules)
    eager = Ruleset.from_ir(gen.ir)
    with chunk_size(size):
        lazy = Ruleset.from_ir(gen.ir, lazy=True)
        for m in data.draw(st.lists(modes(gen), min_size=1, max_size=25)):
            last = data.draw(st.none() | st.integers(0, max(0, n - 1)), "last")
            before = lazy._chunks_built
            got, expected = lazy.decide_within(m, last), eager.decide(m)
            if got is None:
                assert last is not None and lazy._chunks_built == max(before, last // size + 1)
                first = _first_holding(gen.ir, m)
                assert first is None or first > last, (first, last, m)
                assert not (expected.source == "rule" and expected.index <= last)
            else:
                assert_same_decision(got, expected, f"mode {m}, last {last}\n{gen.text}")
            assert_same_decision(eager.decide_within(m, last), expected)  # (eager: always the decision)


def test_decide_within_stops_at_the_chunk_of_the_last_rule_asked_about() -> None:
    ir, _ = check(_slabs(12), "s.ssc")
    with chunk_size(2):
        rs = Ruleset.from_ir(ir, lazy=True)
        assert rs.decide_within({"x": 3.5, "e": "a"}, 3).index == 3
        assert rs._chunks_built == 2
        assert rs.decide_within({"x": 9.5, "e": "a"}, 4) is None  # rule 9 decides: chunks 3-4 not built
        assert rs._chunks_built == 3
        assert rs.decide_within({"x": 100.0, "e": "a"}, 2).reason_code == "out_of_range"  # before any rule
        assert rs.decide({"x": 9.5, "e": "a"}).index == 9 and rs._chunks_built == 5
        assert rs.decide_within({"x": 9.5, "e": "a"}, 4).index == 9  # built: the decision itself
