"""The safety model's front end: parsing, SSC020-SSC024 with positions, formatting keeps it."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest

from numerla_dsl import dynamics_ir as D
from numerla_dsl.formatter import format_text, meaning
from numerla_dsl.frontend import check, check_with_safety

HERE = Path(__file__).parent
HEAD = """ruleset t
mode {
  x : real [0, 10]
  light : {unseen, red, green}
}
action a : {1, 0, -1}
rule r: when x < 5 allow *
fallback a = 0
"""


def codes(text: str) -> list[tuple[str, int, int]]:
    _, diags = check(text, "t.ssc")
    return [(d.code, d.line, d.column) for d in diags]


def test_a_complete_model_lowers_with_dt_hold_inputs_and_updates() -> None:
    text = HEAD + """dynamics {
  dt = 0.05
  hold = 2
  w : real [0, 1.4]
  c : {red, green}
  nx = x + dt * a
  x' = if nx < 0 then 0 else nx
  light' = if x > 5 then unseen else c
}
init x == 0 and light == unseen
hazard x > 9
invariant small: x <= 9
"""
    ruleset, model, diags = check_with_safety(text)
    assert diags == [] and ruleset is not None and model is not None
    dyn = model.dynamics
    assert dyn is not None and dyn.dt == Fraction(1, 20) and dyn.hold == 2
    assert [i.name for i in dyn.inputs] == ["w", "c"]
    assert [u.var for u in dyn.updates] == ["x", "light"]
    assert [p.name for p in model.invariants] == ["small"]
    assert model.hazard[0].text == "x > 9"


@pytest.mark.parametrize(
    "body, expected",
    [
        ("dynamics { x' = x }", ("SSC020", 9, 1)),  # no dt
        ("dynamics { dt = x }", ("SSC020", 9, 17)),  # dt not a number
        ("dynamics { dt = 0 }", ("SSC020", 9, 17)),
        ("dynamics { dt = 1 hold = 1.5 }", ("SSC020", 9, 26)),
        ("dynamics { dt = 1 a' = 1 }", ("SSC021", 9, 19)),  # updates an action
        ("dynamics { dt = 1 x' = y }", ("SSC021", 9, 24)),  # undefined
        ("dynamics { dt = 1 x' = red }", ("SSC022", 9, 24)),
        ("dynamics { dt = 1 light' = 1 }", ("SSC022", 9, 28)),
        ("dynamics { dt = 1 x' in {red} }", ("SSC022", 9, 25)),
        ("dynamics { dt = 1 light' in {blue} }", ("SSC022", 9, 30)),
        ("dynamics { dt = 1 x' = x x' = 0 }", ("SSC023", 9, 26)),
        ("dynamics { dt = 1 x : real [0, 1] }", ("SSC023", 9, 19)),
        ("dynamics { dt = 1 x' = 1 / x }", ("SSC024", 9, 28)),
        ("dynamics { dt = 1 x' = x / 0 }", ("SSC024", 9, 28)),
        ("hazard x > 1 and a > 0", ("SSC021", 9, 18)),  # an action in a set of modes
        ("init light < red", ("SSC022", 9, 6)),
        ("dynamics { dt = 1 }\ndynamics { dt = 1 }", ("SSC020", 10, 1)),
    ],
)
def test_errors_have_their_code_and_position(body: str, expected: tuple[str, int, int]) -> None:
    found = codes(HEAD + body + "\n")
    assert found and found[0] == expected, found


def test_a_broken_dynamics_item_is_one_syntax_error_and_the_rest_still_checks() -> None:
    found = codes(HEAD + "dynamics { dt = 1 x' = = 2 }\nhazard x > 1 and a > 0\n")
    assert [c for c, _, _ in found] == ["SSC001", "SSC021"]  # one per real error, no cascade


@pytest.mark.parametrize("name", ["crosswalk_v1.ssc", "braking_safe.ssc", "braking_unsafe.ssc"])
def test_fmt_keeps_the_safety_model_and_is_idempotent(name: str) -> None:
    text = (HERE / name).read_text()
    out = format_text(text)
    assert meaning(out) == meaning(text)
    assert format_text(out) == out
    _, model, _ = check_with_safety(out)
    assert model is not None and model.dynamics is not None


def test_choice_inputs_map_to_the_target_enumeration_by_name() -> None:
    text = HEAD + "dynamics { dt = 1 c : {green, red} light' = c }\n"
    _, model, diags = check_with_safety(text)
    assert diags == []
    term = model.dynamics.updates[0].term  # index 0 (green) -> 2, else red -> 1
    from numerla_dsl.verify.evaluate import evaluate_term

    assert [evaluate_term(term, {"c": k}) for k in (0, 1)] == [2, 1]
    assert isinstance(term, D.Ite)
