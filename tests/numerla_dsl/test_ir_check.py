"""`Ruleset.from_json` refuses a malformed IR (numerla_dsl.ir_check), and accepts what the front end makes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings

from numerla_dsl import frontend
from numerla_dsl.compiled import Ruleset
from numerla_dsl.ir_check import problems
from tests.strategies import rulesets

ROOT = Path(__file__).resolve().parents[2]
SOURCE = """ruleset t
mode {
  x : real [0, 10]
  c : {a, b}
}
action u : {0, 1, 2}
action s : {slow, fast}
param p : real [0, 15]
fallback u = 0, s = slow, p = 0
rule r1: when x > 1 and c == a allow u in {1, 2}, s == fast, p <= x
rule r2: when x > 2 allow u == 2
otherwise allow *
"""


def _doc() -> dict:
    ir, diags = frontend.check(SOURCE, "t.ssc")
    assert ir is not None, diags
    return json.loads(ir.model_dump_json())


def _load(doc: dict) -> None:
    Ruleset.from_json(json.dumps(doc))


def test_a_front_end_ir_loads() -> None:
    _load(_doc())


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["mode"][0].update(lo="10", hi="0"), "inverted range"),
    (lambda d: d["controls"][2].update(lo="15", hi="0"), "inverted range"),
    (lambda d: d["rules"].append(d["rules"][0]), "duplicate rule 'r1'"),
    (lambda d: d["controls"][0].update(choices=["0", "1", "1"]), "duplicate choice of 'u'"),
    (lambda d: d["controls"][1].update(choices=["slow", "slow"]), "duplicate choice of 's'"),
    (lambda d: d["mode"][1].update(members=["a", "a"]), "duplicate member"),
    (lambda d: d["rules"][1]["allow"]["constraints"][0].update(values=["7"]), "7 is not a choice of 'u'"),
    (lambda d: d["rules"][0]["allow"]["constraints"][1].update(values=["medium"]), "not a choice of 's'"),
    (lambda d: d["fallback"]["values"].update(u="5"), "fallback value"),
    (lambda d: d["rules"][0]["when"]["args"][1].update(members=["z"]), "'z' is not a member of 'c'"),
])
def test_from_json_refuses_a_malformed_ir(edit, message) -> None:
    doc = _doc()
    edit(doc)
    with pytest.raises(ValueError, match=message):
        _load(doc)


def test_every_shipped_rule_file_is_well_formed() -> None:
    for path in sorted((ROOT / "rules").glob("*.ssc")):
        ir, diags = frontend.check(path.read_text(), str(path))
        assert ir is not None, diags
        assert problems(ir) == [], path


@settings(max_examples=60, deadline=None)
@given(rulesets(v2=True))
def test_random_front_end_irs_are_well_formed(gen) -> None:
    ir, diags = frontend.check(gen.text, "gen.ssc")
    if ir is not None:
        assert problems(ir) == []
