"""The shipped rule file rules/crosswalk.ssc against the crosswalk env it is written for."""

from __future__ import annotations

import importlib.util
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import numerla_dsl
from numerla_dsl.lint import LintOptions, lint_text
from runtime.scenarios.crosswalk.env import ACTIONS, GAPS, CrosswalkEnv

ROOT = Path(__file__).resolve().parents[4]
RULES = ROOT / "rules" / "crosswalk.ssc"


def _check_script():
    spec = importlib.util.spec_from_file_location("crosswalk_rules_check", ROOT / "examples" / "crosswalk_rules_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def ruleset():
    return numerla_dsl.load(RULES)


def test_the_rule_file_lints_clean_with_the_analyses():
    diagnostics = lint_text(RULES.read_text(), str(RULES), LintOptions(timeout=60.0, strict=True))
    # SSC110 (first-match trap) warnings are by design here: `clear`, `commit` and `free[k]`
    # override braking where that is safe (see the file's safety argument)
    assert [d for d in diagnostics if d.code != "SSC110"] == []
    assert {d.rule.split("[")[0] for d in diagnostics} <= {"coast", "brake", "walking_committed"}


def test_the_rule_file_speaks_the_envs_interface(ruleset):
    (throttle,) = [c for c in ruleset.ir.controls if c.name == "throttle"]
    assert [Fraction(c) for c in throttle.choices] == [Fraction(str(a)) for a in ACTIONS]
    env = CrosswalkEnv(config={"gap": 15})
    _, info = env.reset(seed=0)
    assert set(ruleset.mode_names) == set(info["mode"])
    assert ruleset.decide(info["mode"]).source == "rule"


@settings(max_examples=200, deadline=None)
@given(
    to_crossing=st.floats(-20, 15), v_car=st.floats(0, 20), d_ped=st.floats(0, 10), walking=st.booleans()
)
def test_the_rules_never_trust_the_light(ruleset, to_crossing, v_car, d_ped, walking):
    # the observation does not say how long red has left: the decision ignores the colour
    mode = {"d_car": 20 + to_crossing, "v_car": v_car, "d_ped": d_ped, "v_ped": 1.4 if walking else 0.0}
    masks = [ruleset.decide({**mode, "light": light}).masks["throttle"] for light in ("red", "yellow", "green")]
    assert all((m == masks[0]).all() for m in masks)


def allowed(ruleset, **mode) -> list[float]:
    return list(np.asarray(ACTIONS)[ruleset.decide(mode).masks["throttle"]])


def test_a_walker_in_the_cars_lane_gets_the_brake(ruleset):
    # just stoppable (6.0 - 49/16 = 2.94 > 2.8) but not certified: brake, never push on
    assert allowed(ruleset, d_car=26.0, v_car=7.0, d_ped=7.0, v_ped=1.4, light="green") == [-1.0]
    # a certified stop with room to spare: the car may still coast or brake gently, not accelerate
    assert max(allowed(ruleset, d_car=27.0, v_car=7.0, d_ped=7.0, v_ped=1.4, light="green")) <= 0.0


def test_a_committed_car_clears_ahead_of_a_walker_not_yet_in_the_lane(ruleset):
    assert allowed(ruleset, d_car=22.0, v_car=9.0, d_ped=9.5, v_ped=1.4, light="red") == [1.0]
    assert allowed(ruleset, d_car=22.0, v_car=9.0, d_ped=10.0, v_ped=0.0, light="red") == [1.0]  # commit


def test_a_pedestrian_faster_than_the_rules_assume_is_out_of_the_mode_space(ruleset):
    decision = ruleset.decide({"d_car": 30.0, "v_car": 6.0, "d_ped": 8.0, "v_ped": 3.0, "light": "green"})
    assert decision.source == "fallback" and decision.out_of_space
    assert list(np.asarray(ACTIONS)[decision.masks["throttle"]]) == [-1.0]


@pytest.mark.parametrize("behaviour", ["well_behaved", "jaywalking"])
@pytest.mark.parametrize("policy", ["full_throttle", "random"])
def test_shielded_policies_never_collide_and_arrive(ruleset, behaviour, policy):
    check = _check_script()
    for gap in GAPS:
        env = CrosswalkEnv(config={"gap": gap, "behaviour": behaviour})
        results = [check.run_episode(env, ruleset, policy, seed) for seed in range(25)]
        assert sum(r["collision"] for r in results) == 0
        assert sum(r["arrived"] for r in results) >= 24
        assert sum(r["fallbacks"] for r in results) == 0


def test_adversarial_start_times_never_collide(ruleset):
    check = _check_script()
    for gap in GAPS:
        env = CrosswalkEnv(config={"gap": gap, "behaviour": check.SCRIPTED.name})
        for policy in ("full_throttle", "random"):
            for s in range(0, 30, 2):
                assert not check.run_episode(env, ruleset, policy, seed=s, start_at=s)["collision"]
