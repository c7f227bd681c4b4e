"""The reference interpreter keeps the contract's run-time meaning (rules 1-3), exactly."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from numerla_dsl import ir as I
from numerla_dsl.frontend import parse
from numerla_dsl.interpreter import Interpreter

SRC = """
ruleset t
mode {
  x : real [0, 10]
  y : real [-5, 5]
  light : {red, green}
}
action a : {1, 0.5, 0, -1}
param s : real [0, 15]
let z = x - 2 * y

rule tight:
  when y > 4 and light == green
  allow s < 2 * y - 9
rule tenth:
  when x > 0.1 and light == red
  allow a >= 0, s <= x + 1
rule both:
  when z >= 3 or y == -5
  allow a in {0, -1}, s > 14
otherwise allow a != 1

fallback a = -1, s = 0
"""


@pytest.fixture(scope="module")
def oracle() -> Interpreter:
    return Interpreter(parse(SRC).ir)


def test_the_first_rule_that_holds_decides(oracle: Interpreter) -> None:
    d = oracle.decide({"x": 5.0, "y": 0.0, "light": "red"})  # both rules hold: the first decides
    assert (d.rule, d.index, d.source) == ("tenth", 1, "rule")
    assert d.masks["a"].tolist() == [True, True, True, False]
    assert d.intervals["s"] == (0.0, 6.0) and d.interval_open["s"] == (False, False)


def test_otherwise_decides_when_no_rule_holds(oracle: Interpreter) -> None:
    d = oracle.decide({"x": 1.0, "y": 1.0, "light": "green"})
    assert (d.rule, d.index, d.source, d.reason_code) == (None, None, "otherwise", None)
    assert d.masks["a"].tolist() == [False, True, True, True]
    assert d.intervals["s"] == (0.0, 15.0)


def test_comparisons_are_exact_rationals_of_the_float_input(oracle: Interpreter) -> None:
    # float(0.1) is 0.1000000000000000055..., which is > 1/10: the rule holds at x = 0.1
    assert oracle.decide({"x": 0.1, "y": 0.0, "light": "red"}).rule == "tenth"
    assert oracle.decide({"x": math.nextafter(0.1, 0), "y": 0.0, "light": "red"}).source == "otherwise"
    # z >= 3 exactly on the boundary; one ulp below it does not hold
    assert oracle.decide({"x": 3.0, "y": 0.0, "light": "green"}).rule == "both"
    assert oracle.decide({"x": math.nextafter(3.0, 0), "y": 0.0, "light": "green"}).source == "otherwise"


def test_a_strict_moving_bound_gives_an_open_end(oracle: Interpreter) -> None:
    d = oracle.decide({"x": 0.5, "y": 4.75, "light": "green"})
    assert d.rule == "tight" and d.intervals["s"] == (0.0, 0.5) and d.interval_open["s"] == (False, True)


def test_a_strict_bound_gives_an_open_end(oracle: Interpreter) -> None:
    d = oracle.decide({"x": 9.0, "y": 0.0, "light": "green"})
    assert d.rule == "both" and d.intervals["s"] == (14.0, 15.0) and d.interval_open["s"] == (True, False)


def test_an_allowed_set_that_is_empty_in_this_mode_gives_the_fallback(oracle: Interpreter) -> None:
    d = oracle.decide({"x": 0.5, "y": 4.5, "light": "green"})  # s < 2 y - 9 = 0: nothing allowed
    assert (d.source, d.reason_code, d.rule, d.out_of_space) == ("fallback", "empty_set", None, False)
    assert "tight" in d.reason and "'s'" in d.reason
    assert d.masks["a"].tolist() == [False, False, False, True] and d.intervals["s"] == (0.0, 0.0)


@pytest.mark.parametrize(
    "mode, code, needle",
    [
        ({"y": 0.0, "light": "red"}, "missing", "'x'"),
        ({"x": math.nan, "y": 0.0, "light": "red"}, "nan", "'x'"),
        ({"x": 1.0, "y": -math.inf, "light": "red"}, "infinite", "-inf"),
        ({"x": 10.000000000000002, "y": 0.0, "light": "red"}, "out_of_range", "[0, 10]"),
        ({"x": 1.0, "y": 0.0, "light": "amber"}, "unknown_member", "'amber'"),
        ({"x": 1.0, "y": 0.0, "light": 2}, "unknown_member", "{red, green}"),
        ({"x": 1.0, "y": 0.0, "light": 0.5}, "unknown_member", "0.5"),
        ({"x": 11.0, "y": math.nan, "light": "amber"}, "out_of_range", "'x'"),  # the first bad field
    ],
)
def test_out_of_space_values_give_the_fallback_with_the_reason(oracle: Interpreter, mode: dict, code: str, needle: str) -> None:
    d = oracle.decide(mode)
    assert (d.source, d.reason_code, d.out_of_space, d.rule) == ("fallback", code, True, None)
    assert needle in d.reason


def test_no_rule_and_no_otherwise_gives_the_fallback() -> None:
    ir = parse(SRC.replace("otherwise allow a != 1\n", "")).ir
    d = Interpreter(ir).decide({"x": 1.0, "y": 1.0, "light": "green"})
    assert (d.source, d.reason_code, d.out_of_space) == ("fallback", "no_rule", False)


def test_vectors_and_member_indices(oracle: Interpreter) -> None:
    by_name = oracle.decide({"x": 5.0, "y": 0.0, "light": "red"})
    for mode in ([5.0, 0.0, 0.0], (5, 0, 0), np.array([5.0, 0.0, 0.0]), {"x": 5, "y": 0.0, "light": 0}):
        assert oracle.decide(mode).rule == by_name.rule


@pytest.mark.parametrize(
    "mode, needle",
    [
        ({"x": 1.0, "y": 0.0, "light": "red", "speed": 3.0}, "unknown mode variable 'speed'"),
        ({"X": 1.0, "y": 0.0, "light": "red"}, "unknown mode variable 'X'"),
        ([1.0, 2.0], "sequence of 3 values"),
        (np.zeros((2, 3)), "must be 1-D"),
        ({"x": "1.0", "y": 0.0, "light": "red"}, "'x' is real"),
        ("x=1", "mapping or a sequence"),
    ],
)
def test_programmer_errors_raise_value_error_naming_the_problem(oracle: Interpreter, mode: object, needle: str) -> None:
    with pytest.raises(ValueError, match=needle.replace("[", r"\[").replace("(", r"\(")):
        oracle.decide(mode)


def test_requirements_can_be_evaluated_with_an_action() -> None:
    ir = parse(SRC + "require slow: light == red => a <= 0.5\n").ir
    oracle = Interpreter(ir)
    values = oracle.read({"x": 5.0, "y": 0.0, "light": "red"})
    req = ir.requires[0]
    assert oracle.holds(req.pred, values) and oracle.holds(req.constraint, values, {"a": 0})
    assert not oracle.holds(req.constraint, values, {"a": 1})


def test_a_symbolic_value_is_never_inside_a_numeric_bound() -> None:
    # The one exact evaluator (the analyses' witness checks use it too): `a <= x + 1` with a = LEFT
    # is false, not an error; the old analysis copy raised on Fraction("LEFT") where the
    # interpreter said false.
    from numerla_dsl.interpreter import holds

    bound = I.CtlCmp(control="a", op="<=", bound=I.Linear(coeffs={"x": Fraction(1)}, const=Fraction(1)))
    point = {"x": Fraction(2), "light": "red"}
    assert holds(bound, point, {"a": Fraction(3)})
    assert not holds(bound, point, {"a": Fraction(7, 2)})
    assert not holds(bound, point, {"a": "LEFT"})
    assert holds(I.Not(arg=bound), point, {"a": "LEFT"})  # false, so its negation holds
    member = I.CtlIn(control="a", values=[Fraction(1), "LEFT"])
    assert holds(member, point, {"a": "LEFT"}) and holds(member, point, {"a": Fraction(1)})
    assert not holds(member, point, {"a": Fraction(2)})
    with pytest.raises(ValueError, match="no value for control 'a'"):
        holds(bound, point, {})
