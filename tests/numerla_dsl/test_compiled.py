"""The compiled SSC function against the reference interpreter, and its Python-facing contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl import ir as I
from numerla_dsl.compiled import REASON_CODES, BatchDecision, Ruleset
from numerla_dsl.frontend import parse
from numerla_dsl.interpreter import Interpreter
from tests.strategies import as_vector, assert_same_decision, modes, rulesets

SETTINGS = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _check_batch(rs: Ruleset, vectors: list[list[float]], singles: list) -> None:
    bd = rs.decide_batch(np.array(vectors, dtype=float).reshape(len(vectors), len(rs.mode_names)))
    assert isinstance(bd, BatchDecision) and len(bd) == len(vectors)
    for i, d in enumerate(singles):
        where = f"batch row {i}: {vectors[i]}"
        expect_index = d.index if d.source == "rule" else (-1 if d.source == "otherwise" else -2)
        assert bd.rule_index[i] == expect_index, where
        assert REASON_CODES[bd.reason_index[i]] == (d.reason_code or ""), where
        assert bd.out_of_space[i] == d.out_of_space, where
        assert bd.source[i] == d.source, where
        for k, m in d.masks.items():
            assert np.array_equal(bd.masks[k][i], m), where
        for k, (lo, hi) in d.intervals.items():
            assert (bd.intervals[k][i, 0], bd.intervals[k][i, 1]) == (lo, hi), where
            assert (bool(bd.interval_open[k][i, 0]), bool(bd.interval_open[k][i, 1])) == d.interval_open[k], where


@SETTINGS
@given(st.data())
def test_compiled_single_and_batch_agree_with_the_interpreter(data: st.DataObject) -> None:
    gen = data.draw(rulesets())
    rs, oracle = Ruleset.from_ir(gen.ir), Interpreter(gen.ir)
    drawn = data.draw(st.lists(modes(gen), min_size=5, max_size=30))
    vectors, singles = [], []
    for m in drawn:
        compiled, expected = rs.decide(m), oracle.decide(m)
        assert_same_decision(compiled, expected, f"mode {m}")
        v = as_vector(gen.ir, m)
        if v is not None:
            assert_same_decision(rs.decide(v), expected, f"vector {v}")
            assert_same_decision(rs.decide(np.array(v)), expected, f"array {v}")
            vectors.append(v)
            singles.append(compiled)
    if vectors:
        _check_batch(rs, vectors, singles)


@SETTINGS
@given(st.data())
def test_json_round_trip_gives_the_same_function(data: st.DataObject) -> None:
    gen = data.draw(rulesets())
    rs = Ruleset.from_ir(gen.ir)
    back = Ruleset.from_json(rs.to_json())
    assert back.ir == rs.ir
    for m in data.draw(st.lists(modes(gen), min_size=1, max_size=10)):
        assert_same_decision(back.decide(m), rs.decide(m), f"mode {m}")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_source_text_parses_to_a_ruleset_that_decides_the_same(data: st.DataObject) -> None:
    gen = data.draw(rulesets())
    parsed = parse(gen.text, "generated.ssc")
    direct = Ruleset.from_ir(gen.ir)
    assert parsed.mode_names == direct.mode_names
    for m in data.draw(st.lists(modes(gen), min_size=1, max_size=15)):
        assert_same_decision(parsed.decide(m), direct.decide(m), f"mode {m}\n{gen.text}")
