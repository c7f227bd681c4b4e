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
from numerla_dsl.explain import explain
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
    lazy = Ruleset.from_ir(gen.ir, lazy=True)  # moving bounds' code generated on first use
    drawn = data.draw(st.lists(modes(gen), min_size=5, max_size=30))
    vectors, singles = [], []
    for m in drawn:
        compiled, expected = rs.decide(m), oracle.decide(m)
        assert_same_decision(compiled, expected, f"mode {m}")
        assert_same_decision(lazy.decide(m), expected, f"lazy, mode {m}")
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
def test_v2_constructs_compiled_single_and_batch_agree_with_the_interpreter(data: st.DataObject) -> None:
    """Products, powers, min/max/abs in guards and moving bounds, named predicates: the float fast
    paths (with their error bounds) and the exact fallbacks decide like the exact interpreter,
    thresholds and zero sets included."""
    gen = data.draw(rulesets(v2=True))
    rs, oracle = Ruleset.from_ir(gen.ir), Interpreter(gen.ir)
    parsed = parse(gen.text, "generated.ssc")
    drawn = data.draw(st.lists(modes(gen), min_size=5, max_size=30))
    vectors, singles = [], []
    for m in drawn:
        compiled, expected = rs.decide(m), oracle.decide(m)
        assert_same_decision(compiled, expected, f"mode {m}\n{gen.text}")
        assert_same_decision(parsed.decide(m), expected, f"parsed, mode {m}\n{gen.text}")
        v = as_vector(gen.ir, m)
        if v is not None:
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


# ----------------------------------------------------------------------------------------------
# Exact thresholds
# ----------------------------------------------------------------------------------------------

from fractions import Fraction  # noqa: E402

from numerla_dsl.compiled import float_threshold  # noqa: E402

_OPS = {"<": float.__lt__, "<=": float.__le__, ">": float.__gt__, ">=": float.__ge__}


@settings(max_examples=300, deadline=None)
@given(
    st.fractions(max_denominator=10**6).filter(lambda q: abs(q) < 10**6),
    st.sampled_from(["<", "<=", ">", ">="]),
    st.integers(-3, 3),
)
def test_float_threshold_decides_like_the_exact_comparison(t: Fraction, op: str, ulps: int) -> None:
    x = float(t)
    for _ in range(abs(ulps)):
        x = math.nextafter(x, math.copysign(math.inf, ulps))
    exact = {"<": Fraction(x) < t, "<=": Fraction(x) <= t, ">": Fraction(x) > t, ">=": Fraction(x) >= t}[op]
    fop, f = float_threshold(t, op)
    assert _OPS[fop](x, f) == exact


# ----------------------------------------------------------------------------------------------
# The Python-facing contract
# ----------------------------------------------------------------------------------------------

SRC = """
ruleset t
mode {
  x : real [0, 10]
  y : real [-5, 5]
  light : {red, green}
}
action a : {1, 0.5, 0, -1}
param s : real [0, 15]

rule slow "near":
  when x < 2 and light == red
  allow a <= 0, s > y + 5
rule pair:
  when x + y >= 3
  allow a in {0.5, 0}
otherwise allow a != 1, s <= 10

fallback a = -1, s = 0
"""


@pytest.fixture(scope="module")
def rs() -> Ruleset:
    return parse(SRC, "t.ssc")


def test_a_moving_strict_bound_that_meets_the_static_end_opens_it(rs: Ruleset) -> None:
    d = rs.decide({"x": 1.0, "y": -5.0, "light": "red"})  # s > y + 5 = 0 = the declared lo
    assert d.rule == "slow" and d.intervals["s"] == (0.0, 15.0) and d.interval_open["s"] == (True, False)
    bd = rs.decide_batch(np.array([[1.0, -5.0, 0.0]]))
    assert bd.interval_open["s"][0].tolist() == [True, False]


def _python_calls(fn) -> int:  # noqa: ANN001
    """How many Python-level function calls `fn()` makes (C functions not counted)."""
    import sys

    calls = 0

    def count(frame, event, arg):  # noqa: ANN001, ANN202
        nonlocal calls
        calls += event == "call"

    sys.setprofile(count)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return calls


def test_batch_of_a_million_rows_is_vectorised_and_matches_single_decisions(rs: Ruleset) -> None:
    rng = np.random.default_rng(7)
    n = 1_000_000
    X = np.column_stack([rng.uniform(-1, 11, n), rng.uniform(-6, 6, n), rng.integers(0, 3, n)])
    X[::997, 0] = np.nan
    rs.decide_batch(X[:10])  # the batch tables are built on the first call
    # Vectorised: the Python work grows with the number of chunks (32768 modes each), never with
    # the number of modes: a million modes make at most 31x the calls of one chunk, not 30x more.
    one_chunk = _python_calls(lambda: rs.decide_batch(X[:32768]))
    million = _python_calls(lambda: rs.decide_batch(X))
    assert million <= 31 * one_chunk + 100 and million < n / 100
    bd = rs.decide_batch(X)
    assert len(bd) == n
    assert set(np.unique(bd.rule_index).tolist()) == {-2, -1, 0, 1}
    for i in rng.choice(len(X), 300, replace=False).tolist():
        assert_same_decision(bd.decision(i), Interpreter(rs.ir).decide(X[i]), f"row {i}")
        assert bd.rule_index[i] == (lambda d: d.index if d.source == "rule" else -1 if d.source == "otherwise" else -2)(rs.decide(X[i]))
    assert (bd.reason_code[::997] == "nan").all()


@pytest.mark.parametrize(
    "modes, needle",
    [
        (np.zeros((4, 2)), r"\(N, 3\) array"),
        (np.zeros(3), r"\(N, 3\) array"),
        (np.array([["a", "b", "c"]]), "numeric array"),
        (np.zeros((2, 3), dtype=complex), "numeric array"),
        ([[1.0, 2.0], [3.0]], r"\(N, 3\)"),
    ],
)
def test_batch_programmer_errors_raise_value_error(rs: Ruleset, modes: object, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        rs.decide_batch(modes)  # type: ignore[arg-type]


def test_single_mode_programmer_errors_raise_value_error(rs: Ruleset) -> None:
    with pytest.raises(ValueError, match="unknown mode variable 'z'"):
        rs.decide({"x": 1.0, "y": 0.0, "light": "red", "z": 1.0})
    with pytest.raises(ValueError, match="needs 3 values"):
        rs.decide([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match="'light' is an enumeration"):
        rs.decide({"x": 1.0, "y": 0.0, "light": [1]})
    with pytest.raises(ValueError, match="mapping or a sequence"):
        rs.decide(3.0)  # type: ignore[arg-type]


def test_an_empty_batch_is_fine(rs: Ruleset) -> None:
    bd = rs.decide_batch(np.zeros((0, 3)))
    assert len(bd) == 0 and bd.masks["a"].shape == (0, 4) and bd.intervals["s"].shape == (0, 2)


def test_mask_logits_single_and_batched(rs: Ruleset) -> None:
    logits = torch.arange(4, dtype=torch.float32)
    out = rs.mask_logits(logits, {"x": 1.0, "y": 0.0, "light": "red"})  # slow: a <= 0
    assert torch.isinf(out[:2]).all() and (out[:2] < 0).all() and torch.equal(out[2:], logits[2:])
    modes = np.array([[1.0, 0.0, 0.0], [9.0, 0.0, 1.0], [math.nan, 0.0, 0.0], [0.0, 0.0, 1.0]])
    batch = torch.zeros(4, 4)
    out = rs.mask_logits(batch, modes, action="a")
    allowed = torch.isfinite(out)
    assert allowed.tolist() == [
        [False, False, True, True],  # slow
        [False, True, True, False],  # pair
        [False, False, False, True],  # fallback: exactly the fallback value
        [False, True, True, True],  # otherwise
    ]
    assert torch.equal(rs.mask_logits(batch, rs.decide_batch(modes)), out)
    assert torch.equal(rs.mask_logits(batch, [dict(zip(rs.mode_names, m)) for m in modes.tolist()]), out)
    assert rs.mask_logits(batch.requires_grad_(), modes).requires_grad


def test_mask_logits_rejects_bad_shapes_and_names(rs: Ruleset) -> None:
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        rs.mask_logits(torch.zeros(3, 5), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="3 rows of logits but 2 modes"):
        rs.mask_logits(torch.zeros(3, 4), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="not a discrete control"):
        rs.mask_logits(torch.zeros(4), [1.0, 0.0, 0.0], action="s")
    with pytest.raises(ValueError, match="torch.Tensor"):
        rs.mask_logits(np.zeros(4), [1.0, 0.0, 0.0])  # type: ignore[arg-type]


def test_explain_names_the_deciding_rule_and_the_first_failed_conjunct(rs: Ruleset) -> None:
    ex = explain(rs, {"x": 5.0, "y": 0.0, "light": "red"})
    assert ex.decision.rule == "pair"
    assert [(f.rule, f.text) for f in ex.failed] == [("slow", "x < 2")]
    assert ex.failed[0].span is not None and ex.failed[0].span.line == 12
    ex = explain(rs, {"x": 1.0, "y": 0.0, "light": "green"})
    assert ex.decision.source == "otherwise"
    assert [(f.rule, f.text) for f in ex.failed] == [("slow", "light == red"), ("pair", "x + y >= 3")]
    as_json = ex.to_dict()
    assert as_json["decision"]["source"] == "otherwise" and as_json["failed"][1]["span"]["line"] == 15
    ex = explain(rs, {"x": 1.0, "y": 0.0, "light": "blue"})
    assert ex.decision.reason_code == "unknown_member" and ex.failed == []


def test_the_shipped_schema_is_current_and_validates_compiled_output(rs: Ruleset) -> None:
    import json

    import jsonschema

    from numerla_dsl.schema import SCHEMA_PATH, schema_text

    assert SCHEMA_PATH.read_text() == schema_text(), "run `python -m numerla_dsl.schema`"
    schema = json.loads(SCHEMA_PATH.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(json.loads(rs.to_json()), schema)
    bad = json.loads(rs.to_json())
    bad["rules"][0]["when"]["kind"] = "maybe"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)


def test_from_json_rejects_a_broken_file() -> None:
    with pytest.raises(ValueError):
        Ruleset.from_json('{"name": "x"}')
    with pytest.raises(ValueError, match="unknown mode variable"):
        ir = parse(SRC).ir
        rule = ir.rules[1].model_copy(update={"when": I.Cmp(expr=I.Linear(coeffs={"nope": 1}), op=">")})
        Ruleset.from_ir(ir.model_copy(update={"rules": [rule]}))


def test_explain_looks_inside_a_chained_comparison() -> None:
    rs = parse(SRC.replace("when x + y >= 3", "when 0 <= y < 1 and x > 5"), "t.ssc")
    ex = explain(rs, {"x": 9.0, "y": 2.0, "light": "green"})
    assert [(f.rule, f.text) for f in ex.failed] == [("slow", "x < 2"), ("pair", "y < 1")]


def test_the_fallback_of_an_empty_moving_set_names_the_rule_and_control(rs: Ruleset) -> None:
    # slow allows a <= 0 and s > y + 5; at y = 5 s > 10 is fine, so use a file where it empties
    tight = parse(SRC.replace("s > y + 5", "s > y + 10"), "t.ssc")
    d = tight.decide({"x": 1.0, "y": 5.0, "light": "red"})  # s > 15 = the declared hi: empty
    assert (d.source, d.reason_code, d.out_of_space) == ("fallback", "empty_set", False)
    assert "rule 'slow'" in d.reason and "'s'" in d.reason
    bd = tight.decide_batch(np.array([[1.0, 5.0, 0.0], [1.0, 4.0, 0.0]]))
    assert bd.reason_code.tolist() == ["empty_set", ""] and bd.rule_index.tolist() == [-2, 0]
    assert bd.intervals["s"][1].tolist() == [14.0, 15.0] and bd.interval_open["s"][1].tolist() == [True, False]


def test_float_values_match_the_decimal_choice_they_stand_for():
    from numerla_dsl.frontend import parse

    rs = parse(
        "ruleset r\nmode { x : real [0, 1] }\naction a : {0.1, 0.25, -0.3}\n"
        "rule low: when x < 0.5 allow a in {0.1, -0.3}\notherwise allow *\nfallback a = 0.1\n"
    )
    d = rs.decide({"x": 0.2})
    assert rs.choice_index("a", 0.1) == 0 and rs.choice_index("a", -0.3) == 2
    assert rs.allows(d, "a", 0.1) and rs.allows(d, "a", -0.3) and not rs.allows(d, "a", 0.25)
    assert not rs.allows(d, "a", 0.1000001)


@pytest.mark.parametrize("forbid", [False, True])
def test_a_long_rule_list_is_compiled_in_chunks_that_decide_as_one(forbid: bool) -> None:
    # `_core` is generated as a chain of functions of CORE_CHUNK lines (each compiled on its own,
    # so that lint's deadline is checked between them): rules in every chunk, the forbids' flags
    # passed along, and `otherwise` at the end of the chain decide as the interpreter does
    from numerla_dsl.compiled.codegen import CORE_CHUNK

    n = 2 * CORE_CHUNK + 37
    rules = "".join(f"rule r{k}: when x >= {k} and x < {k + 1} allow p >= {k % 7}, p <= x\n" for k in range(n))
    text = (f'ruleset long "long"\nmode {{\n  x : real [0, {n + 5}]\n  e : {{a, b}}\n}}\nparam p : real [0, {n + 5}]\n'
            + ("forbid f: p > 3 when e == b\n" if forbid else "") + rules
            + "otherwise allow p <= 1\nfallback p = 0\n")
    rs = parse(text)
    interp = Interpreter(rs.ir)
    assert rs._source.count("def _core") == math.ceil((n + 1 + forbid) / CORE_CHUNK)
    for x in [0.5, CORE_CHUNK - 0.5, CORE_CHUNK + 0.5, 2 * CORE_CHUNK + 3.25, n + 0.5, n + 4.0]:
        for e in ("a", "b"):
            mode = {"x": x, "e": e}
            assert_same_decision(rs.decide(mode), interp.decide(mode))


_SIDE_COEFFS = ["1", "-1", "3", "0.1", "1 / 3", "-2 / 7", "0.000001", "1000000", "0.3"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_batch_rounds_linear_moving_ends_as_the_single_mode_path(data: st.DataObject) -> None:
    # moving interval ends other than `+-x + c` are rounded in double-double, vectorised, where
    # that decides the rounding, else in the single-mode code: both must give the same floats and
    # open flags, on random modes and on modes where the exact end is a float (x = 0, x = 3 y, ...)
    a, b, c = (data.draw(st.sampled_from(_SIDE_COEFFS)) for _ in range(3))
    k = data.draw(st.sampled_from(["0", "0.1", "-2.5", "1 / 3", "7"]))
    op_lo, op_hi = data.draw(st.sampled_from([">", ">="])), data.draw(st.sampled_from(["<", "<="]))
    text = ('ruleset lin "linear ends"\nmode {\n  x : real [-50, 50]\n  y : real [-50, 50]\n}\n'
            "param p : real [-1000000000, 1000000000]\n"
            f"rule r: when x > -40 allow p {op_lo} ({a}) * x + ({b}) * y + {k}, p {op_hi} ({c}) * x + 60\n"
            "otherwise allow *\nfallback p = 0\n")
    rs = parse(text)
    floats = st.floats(-50, 50, allow_nan=False) | st.sampled_from([0.0, 3.0, -3.0, 0.1, 1 / 3, 30.0, 7.0, 21.0])
    rows = data.draw(st.lists(st.tuples(floats, floats), min_size=1, max_size=40))
    X = np.array(rows, dtype=float)
    batch = rs.decide_batch(X)
    for i, (x, y) in enumerate(rows):
        one = rs.decide({"x": x, "y": y})
        got = batch.decision(i)
        assert (got.source, got.reason_code) == (one.source, one.reason_code), (x, y)
        assert got.intervals == one.intervals and dict(got.interval_open) == dict(one.interval_open), (x, y, text)
