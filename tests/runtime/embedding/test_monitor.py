"""The runtime monitor: decisions, replacement policy, fail-safe paths, lookahead, swap."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import numerla_dsl
import runtime.embedding.monitor.lookahead as monitor_module
from numerla_dsl.compiled import Ruleset
from runtime import Monitor

# A throttle ordered differently from its values, so "nearest in value" differs from "nearest
# index"; a symbolic action; an interval param whose bound moves with the mode (and can empty).
RULES = """
ruleset test_rules "monitor tests"

mode {
  d : real [0, 100]
  v : real [0, 20]
  light : {unseen, red, green}
}

action throttle : {0.0, 1.0, 0.5, -1.0, -0.5}
action lane : {LEFT, KEEP, RIGHT}
param speed : real [0, 10]

rule stop "green: brake, keep the lane":
  when light == green
  allow throttle in {-1.0, -0.5}, lane == KEEP

rule near "near: no full throttle, no left":
  when d < 10
  allow throttle != 1.0, lane in {KEEP, RIGHT}, speed <= 5

rule squeeze "the speed bound moves with v and is empty when v > 10":
  when d >= 90
  allow speed <= 10 - v

otherwise allow *

fallback throttle = -1.0, lane = KEEP, speed = 0
"""

GOOD = {"d": 50.0, "v": 5.0, "light": "red"}


@pytest.fixture(scope="module")
def ruleset() -> Ruleset:
    return numerla_dsl.parse(RULES)


@pytest.fixture
def monitor(ruleset: Ruleset) -> Monitor:
    return Monitor(ruleset)


THROTTLE = (0.0, 1.0, 0.5, -1.0, -0.5)


# ---------------------------------------------------------------------- decide / mask / filter


def test_decide_and_mask(monitor: Monitor) -> None:
    d = monitor.decide({"d": 5.0, "v": 5.0, "light": "red"})
    assert (d.rule, d.source) == ("near", "rule")
    assert monitor.mask({"d": 5.0, "v": 5.0, "light": "red"}).tolist() == [True, False, True, True, True]
    assert monitor.mask({"d": 5.0, "v": 5.0, "light": "red"}, "lane").tolist() == [False, True, True]
    assert monitor.decide(GOOD).source == "otherwise"


def test_allowed_action_passes_unchanged(monitor: Monitor) -> None:
    applied, rec = monitor.filter(GOOD, 1)
    assert applied == 1 and not rec.intervened and rec.allowed
    assert monitor.stats.interventions == 0 and monitor.stats.filtered == 1


def test_disallowed_numeric_goes_to_nearest_value(monitor: Monitor) -> None:
    green = {**GOOD, "light": "green"}
    # proposal 0.0 (index 0): allowed {-1.0, -0.5}; nearest value is -0.5 (index 4), not index 3
    applied, rec = monitor.filter(green, 0)
    assert applied == 4 and rec.applied_value == -0.5 and rec.proposed_value == 0.0
    assert rec.intervened and rec.rule == "stop"
    # proposal 1.0 near: 1.0 is banned, nearest allowed value is 0.5 (index 2)
    applied, _ = monitor.filter({"d": 5.0, "v": 5.0, "light": "red"}, 1)
    assert applied == 2
    assert monitor.stats.interventions_per_rule == {"stop": 1, "near": 1}


def test_tie_in_value_resolves_in_declaration_order(ruleset: Ruleset) -> None:
    rs = numerla_dsl.parse(
        "ruleset t\nmode { x : real [0, 1] }\naction a : {1.0, 0.0, -1.0}\n"
        "rule r: when x >= 0\n  allow a in {1.0, -1.0}\nfallback a = -1.0\n"
    )
    applied, _ = Monitor(rs).filter({"x": 0.5}, 1)  # 0.0 is 1 away from both: the first declared
    assert applied == 0


def test_probs_and_logits_pick_the_preferred_allowed_action(monitor: Monitor) -> None:
    green = {**GOOD, "light": "green"}
    probs = [0.5, 0.3, 0.1, 0.06, 0.04]  # among the allowed {3, 4}, 3 is preferred
    assert monitor.filter(green, 0, probs=probs)[0] == 3
    logits = [3.0, 2.0, 1.0, -5.0, -1.0]  # logits: only the order matters
    assert monitor.filter(green, 0, probs=logits)[0] == 4
    nan = [np.nan] * 5  # unusable preferences: nearest in value instead
    assert monitor.filter(green, 0, probs=nan)[0] == 4
    assert monitor.filter(green, 0, probs=[1.0, 2.0])[0] == 4  # wrong length: ignored


def test_symbolic_goes_to_first_allowed_in_declaration_order(ruleset: Ruleset) -> None:
    m = Monitor(ruleset, action="lane")
    near = {"d": 5.0, "v": 5.0, "light": "red"}
    applied, rec = m.filter(near, 0)  # LEFT is banned: KEEP comes first among {KEEP, RIGHT}
    assert applied == 1 and rec.applied_value == "KEEP"
    assert m.filter(near, 0, probs=[0.9, 0.01, 0.09])[0] == 2  # the policy prefers RIGHT


def test_interval_is_clipped(ruleset: Ruleset) -> None:
    m = Monitor(ruleset, action="speed")
    near = {"d": 5.0, "v": 5.0, "light": "red"}
    assert m.filter(near, 8.0)[0] == 5.0
    applied, rec = m.filter(near, 3.0)
    assert applied == 3.0 and not rec.intervened
    assert m.filter(near, -2.0)[0] == 0.0
    assert m.filter(near, float("nan"))[0] == 0.0  # a NaN proposal: the fallback value, clipped


def test_mapping_filters_every_control(monitor: Monitor) -> None:
    near = {"d": 5.0, "v": 5.0, "light": "red"}
    applied, rec = monitor.filter(near, {"throttle": 1.0, "lane": "LEFT", "speed": 9.0})
    assert applied == {"throttle": 0.5, "lane": "KEEP", "speed": 5.0}
    assert rec.intervened
    applied, rec = monitor.filter(near, {"throttle": 0.5, "speed": 2.0})
    assert applied == {"throttle": 0.5, "speed": 2.0} and not rec.intervened


@settings(max_examples=150, deadline=None)
@given(
    d=st.floats(0, 100),
    v=st.floats(0, 20),
    light=st.sampled_from(["unseen", "red", "green"]),
    action=st.integers(0, 4),
    probs=st.none() | st.lists(st.floats(-10, 10), min_size=5, max_size=5),
)
def test_filter_always_applies_an_allowed_action(ruleset: Ruleset, d, v, light, action, probs) -> None:
    m = Monitor(ruleset)
    mode = {"d": d, "v": v, "light": light}
    mask = ruleset.decide(mode).masks["throttle"]
    applied, rec = m.filter(mode, action, probs=probs)
    assert mask[applied]
    if mask[action]:
        assert applied == action and not rec.intervened
    else:
        assert rec.intervened
        allowed = [i for i in range(5) if mask[i]]
        if probs is None:  # nearest in value, ties to the first declared
            best = min(allowed, key=lambda i: (abs(THROTTLE[i] - THROTTLE[action]), i))
        else:
            best = max(allowed, key=lambda i: (probs[i], -i))
        assert applied == best


# ---------------------------------------------------------------------- fail safe


FAILSAFE_CASES = [
    ({"d": float("nan"), "v": 5.0, "light": "red"}, "nan", True),
    ({"d": float("inf"), "v": 5.0, "light": "red"}, "infinite", True),
    ({"v": 5.0, "light": "red"}, "missing", True),
    ({"d": 150.0, "v": 5.0, "light": "red"}, "out_of_range", True),
    ({"d": 50.0, "v": 5.0, "light": "purple"}, "unknown_member", True),
    ([1.0, 2.0], "error", False),  # wrong shape: the compiled function raises, the monitor does not
    ({"d": 50.0, "v": 5.0, "light": "red", "extra": 1.0}, "error", False),
    (None, "error", False),
    ("d=5", "error", False),
]


@pytest.mark.parametrize(("mode", "code", "novel"), FAILSAFE_CASES)
def test_bad_input_applies_the_fallback(monitor: Monitor, mode, code, novel) -> None:
    d = monitor.decide(mode)
    assert d.source == "fallback" and d.reason_code == code and d.reason
    assert monitor.mask(mode).tolist() == [False, False, False, True, False]  # throttle = -1.0
    applied, rec = monitor.filter(mode, 1)
    assert applied == 3 and rec.source == "fallback" and rec.intervened
    assert monitor.stats.fallbacks == 3 and monitor.stats.fallback_reasons[code] == 3
    assert monitor.stats.interventions_per_rule["fallback"] == 1
    if novel:
        assert len(monitor.novel_candidates) == 3
        c = monitor.novel_candidates[-1]
        assert c.reason_code == code and c.step == monitor.step_count
        assert set(c.mode) <= {"d", "v", "light"} and c.mode  # the values as seen
    else:
        assert monitor.novel_candidates == []


def test_feature_function_exception_applies_the_fallback(ruleset: Ruleset) -> None:
    def features(obs):
        raise KeyError("lidar")

    m = Monitor(ruleset, features=features)
    d = m.decide(np.zeros(3))
    assert d.source == "fallback" and d.reason_code == "features" and "lidar" in d.reason
    applied, rec = m.filter(np.zeros(3), 0)
    assert applied == 3 and rec.reason_code == "features"
    assert m.stats.fallback_reasons["features"] == 2 and m.novel_candidates == []


def test_features_map_an_observation(ruleset: Ruleset) -> None:
    m = Monitor(ruleset, features=lambda obs: {"d": obs[0], "v": obs[1], "light": "green"})
    assert m.decide(np.array([50.0, 3.0])).rule == "stop"


def test_empty_allowed_set_applies_the_fallback(ruleset: Ruleset) -> None:
    m = Monitor(ruleset, action="speed")
    assert m.filter({"d": 95.0, "v": 4.0, "light": "red"}, 8.0)[0] == 6.0  # [0, 6]: clipped
    d = m.decide({"d": 95.0, "v": 15.0, "light": "red"})  # speed <= -5: nothing allowed
    assert d.source == "fallback" and d.reason_code == "empty_set"
    applied, rec = m.filter({"d": 95.0, "v": 15.0, "light": "red"}, 8.0)
    assert applied == 0.0 and rec.reason_code == "empty_set"
    assert m.stats.fallback_reasons["empty_set"] == 2


class BrokenRuleset(Ruleset):
    """A real compiled ruleset with a fault injected into its evaluation."""

    def decide(self, mode):
        raise RuntimeError("bit flip")


def test_internal_error_applies_the_fallback(ruleset: Ruleset) -> None:
    m = Monitor(BrokenRuleset(ruleset.ir))
    d = m.decide(GOOD)
    assert d.source == "fallback" and d.reason_code == "error" and "bit flip" in d.reason
    assert m.filter(GOOD, 1)[0] == 3
    assert m.mask(GOOD).tolist() == [False, False, False, True, False]
    assert all(x.source == "fallback" for x in m.prepare([GOOD, [(1.0, GOOD)]]))


@pytest.mark.parametrize("action", [99, -1, "x", None, float("nan"), 1.5, [1, 2]])
def test_invalid_proposal_is_replaced_not_raised(monitor: Monitor, action) -> None:
    applied, rec = monitor.filter(GOOD, action)
    assert applied == 3 and rec.intervened  # the fallback value (-1.0) is allowed here


def test_unknown_control_in_mapping_applies_the_fallback(monitor: Monitor) -> None:
    applied, rec = monitor.filter(GOOD, {"warp": 9})
    assert applied == {"throttle": -1.0, "lane": "KEEP", "speed": 0.0}
    assert rec.reason_code == "error"


def test_audit_failure_does_not_stop_the_loop(ruleset: Ruleset) -> None:
    class FullDisk:
        def write(self, *args):
            raise OSError(28, "No space left on device")

    m = Monitor(ruleset, audit=FullDisk())
    assert m.filter(GOOD, 1)[0] == 1
    assert m.stats.audit_errors == 1


# ---------------------------------------------------------------------- lookahead


def test_prepare_modes(monitor: Monitor) -> None:
    ds = monitor.prepare([GOOD, {**GOOD, "light": "green"}, {**GOOD, "d": float("nan")}])
    assert [d.source for d in ds] == ["otherwise", "rule", "fallback"]
    assert ds[1].masks["throttle"].tolist() == [False, False, False, True, True]


def test_prepare_distribution_is_the_conservative_intersection(monitor: Monitor) -> None:
    near = {"d": 5.0, "v": 5.0, "light": "red"}
    green = {**GOOD, "light": "green"}
    (d,) = monitor.prepare([[(0.6, near), (0.4, GOOD)]])
    assert d.rule == "near"  # the most probable mode's rule
    assert d.masks["throttle"].tolist() == [True, False, True, True, True]
    assert d.intervals["speed"] == (0.0, 5.0)
    # near and green: throttle {-1.0, -0.5} (both allow), lane: near {KEEP, RIGHT} & green {KEEP}
    (d,) = monitor.prepare([[(0.3, near), (0.7, green)]])
    assert d.rule == "stop" and d.masks["lane"].tolist() == [False, True, False]
    # weights below eps are ignored
    (d,) = monitor.prepare([[(0.9999, GOOD), (0.0001, green)]], eps=1e-3)
    assert d.masks["throttle"].all()


def test_prepare_empty_intersection_is_the_fallback(ruleset: Ruleset) -> None:
    """No action suits both likely modes: the fallback (not the most probable mode's set, which the
    other mode forbids)."""
    rs = numerla_dsl.parse(
        "ruleset t\nmode { x : real [0, 1] }\naction a : {0, 1, 2}\n"
        "rule lo: when x < 0.5\n  allow a == 0\nrule hi: when x >= 0.5\n  allow a == 2\nfallback a = 1\n"
    )
    (d,) = Monitor(rs).prepare([[(0.3, {"x": 0.1}), (0.7, {"x": 0.9})]])
    assert (d.source, d.reason_code) == ("fallback", "empty_set") and d.masks["a"].tolist() == [False, True, False]
    assert "hi, lo" in d.reason


def test_prepare_unreadable_step_is_the_fallback(monitor: Monitor) -> None:
    ds = monitor.prepare([[(-1.0, GOOD), (2.0, GOOD)], [(0.0, GOOD)], GOOD])
    assert [d.source for d in ds] == ["fallback", "fallback", "otherwise"]


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.lists(
            st.tuples(
                st.floats(0.01, 1),
                st.fixed_dictionaries(
                    {
                        "d": st.floats(-5, 105) | st.just(float("nan")),
                        "v": st.floats(0, 20),
                        "light": st.sampled_from(["unseen", "red", "green"]),
                    }
                ),
            ),
            min_size=1,
            max_size=4,
        ),
        min_size=1,
        max_size=12,
    )
)
def test_prepare_batch_path_equals_scalar_path(ruleset: Ruleset, forecast) -> None:
    m = Monitor(ruleset)
    batch = m.prepare(forecast)
    saved = monitor_module._BATCH_MIN
    try:
        monitor_module._BATCH_MIN = 10**9
        scalar = m.prepare(forecast)
    finally:
        monitor_module._BATCH_MIN = saved
    for a, b in zip(batch, scalar, strict=True):
        assert (a.rule, a.source, a.reason_code, a.out_of_space) == (b.rule, b.source, b.reason_code, b.out_of_space)
        for k in a.masks:
            assert a.masks[k].tolist() == b.masks[k].tolist()
        for k in a.intervals:
            assert all(math.isclose(x, y, abs_tol=1e-9) for x, y in zip(a.intervals[k], b.intervals[k]))


# ---------------------------------------------------------------------- swap


SWAP = """
ruleset {name}
mode {{ x : real [0, 1] }}
action a : {{0, 1, 2}}
rule {name}_rule: when x >= 0
  allow a == {value}
fallback a = 1
"""

# Same allowed set, different fallbacks: an invalid proposal is replaced by the version's own
# fallback, so a decision of one version filtered with the other's tables would show.
SWAP_FALLBACK = """
ruleset {name}
mode {{ x : real [0, 1] }}
action a : {{0, 1, 2}}
rule {name}_rule: when x >= 0
  allow a in {{0, 2}}
fallback a = {value}
"""


def test_swap_is_atomic_under_a_concurrent_thread() -> None:
    import sys
    import time

    a = numerla_dsl.parse(SWAP_FALLBACK.format(name="alpha", value=0))
    b = numerla_dsl.parse(SWAP_FALLBACK.format(name="beta", value=2))
    m = Monitor(a)
    stop = threading.Event()

    def swapper() -> None:
        while not stop.is_set():
            m.swap(b)
            m.swap(a)

    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)  # hand the GIL over often: many interleavings
    thread = threading.Thread(target=swapper)
    thread.start()
    seen: dict[tuple, int] = {}
    deadline = time.monotonic() + 20
    try:
        steps = 0
        while steps < 20_000 or (len(seen) < 2 and time.monotonic() < deadline):
            applied, rec = m.filter({"x": 0.5}, 99)  # invalid: replaced by the fallback
            key = (rec.rule, applied, rec.applied_value)
            seen[key] = seen.get(key, 0) + 1
            steps += 1
    finally:
        stop.set()
        thread.join()
        sys.setswitchinterval(switch)
    # every step is wholly one version: alpha's rule with alpha's action, or beta's with beta's
    assert set(seen) <= {("alpha_rule", 0, 0.0), ("beta_rule", 2, 2.0)}, seen
    assert len(seen) == 2, seen  # both versions were really in use


def test_swap_refuses_a_different_action_space(monitor: Monitor) -> None:
    other = numerla_dsl.parse(SWAP.format(name="gamma", value=0))
    with pytest.raises(ValueError, match="control"):
        monitor.swap(other)
    assert monitor.ruleset.ir.name == "test_rules"


def test_swap_takes_effect_at_the_next_call() -> None:
    a = numerla_dsl.parse(SWAP.format(name="alpha", value=0))
    b = numerla_dsl.parse(SWAP.format(name="beta", value=2))
    m = Monitor(a)
    assessment = m.assess({"x": 0.5})
    m.swap(b)
    assert m.filter({"x": 0.5}, 1)[0] == 2
    assert assessment.decision.rule == "alpha_rule"  # a decision already made keeps its version


def test_from_file(tmp_path) -> None:
    path = tmp_path / "r.ssc"
    path.write_text(RULES)
    m = Monitor.from_file(path)
    assert m.mode_names == ("d", "v", "light") and m.action == "throttle"
    assert m.choices() == THROTTLE and m.fallback_action() == 3
    with pytest.raises(numerla_dsl.RulesetError):
        bad = tmp_path / "bad.ssc"
        bad.write_text("ruleset broken\nmode {")
        Monitor.from_file(bad)


# ---------------------------------------------------------------------- the sharp edges (issue 15)


def test_clamp_is_opt_in_saturates_finite_values_and_records_why(ruleset: Ruleset) -> None:
    far = {"d": 250.0, "v": 5.0, "light": "red"}
    assert Monitor(ruleset).decide(far).reason_code == "out_of_range"  # the default stays fail-safe
    m = Monitor(ruleset, clamp=("d",))
    a = m.assess(far)
    assert a.decision.rule == "squeeze" and a.clamped == ("clamped d 250 -> 100",)  # d >= 90
    _, rec = m.filter(far, 1)
    assert rec.clamped == ("clamped d 250 -> 100",) and m.stats.clamped["d"] == 2
    assert m.decide([250.0, 5.0, 1.0]).rule == "squeeze"  # vectors too
    for bad in (math.nan, math.inf):  # never clamped: NaN and infinities stay fail-safe
        assert m.decide({**far, "d": bad}).source == "fallback"
    with pytest.raises(ValueError, match="not a real mode variable"):
        Monitor(ruleset, clamp=("light",))


def test_units_map_env_values_of_an_interval_control_to_rule_units_and_back(ruleset: Ruleset) -> None:
    # env value = 0.1 * rule value: the env's speed is in [0, 1] for the rule file's [0, 10]
    m = Monitor(ruleset, action="speed", units={"speed": (0.1, 0.0)})
    near = {"d": 5.0, "v": 5.0, "light": "red"}  # rule `near`: speed <= 5
    applied, rec = m.filter(near, 0.9)
    assert applied == pytest.approx(0.5) and rec.intervened
    assert (rec.proposed, rec.proposed_value, rec.applied_value) == (0.9, pytest.approx(9.0), 5.0)
    applied, rec = m.filter(near, 0.3)
    assert applied == 0.3 and not rec.intervened
    assert m.interval(near) == (0.0, 0.5, False, False)
    assert m.fallback_action() == 0.0
    with pytest.raises(ValueError, match="not an interval control"):
        Monitor(ruleset, units={"throttle": (1.0, 0.0)})


def test_a_missing_feature_warns_once_naming_the_variable_and_the_fix(ruleset: Ruleset) -> None:
    m = Monitor(ruleset)
    with pytest.warns(RuntimeWarning, match=r"'v' is missing.*features=") as caught:
        for _ in range(5):
            assert m.decide({"d": 50.0, "light": "red"}).reason_code == "missing"
    assert len([w for w in caught if issubclass(w.category, RuntimeWarning)]) == 1


def test_a_failing_feature_function_warns_once(ruleset: Ruleset) -> None:
    m = Monitor(ruleset, features=lambda obs: obs["mode"])
    with pytest.warns(RuntimeWarning, match="feature function failed.*HighwayFeatures") as caught:
        for _ in range(3):
            m.decide({"no": "mode"})
    assert len(caught) == 1
