"""Issue 19's reproducers for the monitor: immutable decisions, float-exact interval ends, open ends
in replay and prepare, and the smaller defects (bool inputs, BaseException from features,
prepare(None), mask on an interval control, an unparseable interval proposal)."""

from __future__ import annotations

import math
import pickle
import warnings
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import numerla_dsl
from numerla_dsl.compiled import Ruleset
from numerla_dsl.interpreter import Interpreter
from runtime import Monitor
from runtime.embedding.replay import replay

MIXED = """ruleset mixed
mode {
  x : real [0, 10]
  c : {a, b}
}
action u : {0, 1, 2}
param p : real [0, 15]
fallback u = 0, p = 0
rule r1: when x > 5 and c == a allow u == 1, p <= x
rule r2: when x > 5 allow u in {1, 2}, p >= 1
otherwise allow u == 2, p <= 3
"""


def _all_decisions(m: Monitor) -> list:
    """A decision of every kind the monitor hands out: rule, otherwise, fallbacks, prepare's."""
    ds = [m.decide({"x": 7.0, "c": "a"}), m.decide({"x": 7.0, "c": "b"}), m.decide({"x": 1.0, "c": "a"}),
          m.decide({"x": math.nan, "c": "a"}), m.decide({"x": 7.0}), m.decide("not a mode"),
          m.assess({"x": 8.0, "c": "b"}).decision]
    ds += m.prepare([{"x": 7.0, "c": "a"}, [(0.5, {"x": 7.0, "c": "a"}), (0.5, {"x": 7.0, "c": "b"})]] * 9)
    return ds


def _mutate_everything(d) -> None:
    for field in ("rule", "index", "source", "reason", "reason_code", "out_of_space", "masks", "intervals", "interval_open"):
        with pytest.raises(AttributeError):
            setattr(d, field, None)
    for name in list(d.masks):
        with pytest.raises(TypeError):
            d.masks[name] = np.ones(3, bool)
        with pytest.raises(ValueError):
            d.masks[name][:] = True
    for name in list(d.intervals):
        with pytest.raises(TypeError):
            d.intervals[name] = (0.0, 1e9)
        with pytest.raises(TypeError):
            d.interval_open[name] = (False, False)
    for mapping in (d.masks, d.intervals, d.interval_open):
        for op in (mapping.clear, mapping.popitem, lambda: mapping.update({}), lambda: mapping.setdefault("z", 0),
                   lambda: mapping.pop("u", None)):
            with pytest.raises(TypeError):
                op()


def _view(d) -> tuple:
    return (d.rule, d.source, d.reason_code, {k: v.tolist() for k, v in d.masks.items()}, dict(d.intervals), dict(d.interval_open))


def test_no_caller_can_change_what_the_monitor_allows() -> None:
    m = Monitor(numerla_dsl.parse(MIXED))
    before = [_view(d) for d in _all_decisions(Monitor(numerla_dsl.parse(MIXED)))]
    for d in _all_decisions(m):
        _mutate_everything(d)
    assert [_view(d) for d in _all_decisions(m)] == before


def test_the_issues_reproducer_and_the_fallback() -> None:
    m = Monitor(numerla_dsl.parse(MIXED))
    d = m.decide({"x": 7.0, "c": "a"})
    with pytest.raises(TypeError):
        d.masks["u"] = np.array([True, True, True])
    assert m.decide({"x": 8.0, "c": "b"}).masks["u"].tolist() == [False, True, True]
    fb = m.decide({"x": math.nan, "c": "a"})
    with pytest.raises(TypeError):
        fb.masks["u"] = np.array([True, True, True])
    assert m.decide({"x": math.nan, "c": "b"}).masks["u"].tolist() == [True, False, False]


def test_a_decision_still_pickles_and_copies() -> None:
    d = Monitor(numerla_dsl.parse(MIXED)).decide({"x": 7.0, "c": "a"})
    back = pickle.loads(pickle.dumps(d))
    assert _view(back) == _view(d)
    mine = dict(d.masks)
    mine["u"] = np.ones(3, bool)  # a copy is the caller's to change
    assert d.masks["u"].tolist() == [False, True, False]


# ---------------------------------------------------------------- float-exact ends

EXACT = """ruleset t
mode {
  y : real [0, 1]
  x : real [0, 10]
}
action p : real [0, 15]
fallback p = 0
rule r1: when y > 0 allow p > 15 - y
rule r2: when x > 5 allow p > x, p < x + 1e-20
otherwise allow p <= x / 10
"""


def test_an_open_end_that_rounds_onto_the_range_end_keeps_the_float_inside() -> None:
    rs = numerla_dsl.parse(EXACT)
    d = rs.decide({"y": 1e-17, "x": 0.0})  # (15 - 1e-17, 15] holds 15.0
    assert (d.source, d.intervals["p"], d.interval_open["p"]) == ("rule", (15.0, 15.0), (False, False))


def test_a_closed_end_is_rounded_inwards() -> None:
    rs = numerla_dsl.parse(EXACT)
    d = rs.decide({"y": 0.0, "x": 1.0})
    hi = d.intervals["p"][1]
    assert Fraction(hi) <= Fraction(1, 10) < Fraction(math.nextafter(hi, math.inf))
    applied, _ = Monitor(rs, action="p").filter({"y": 0.0, "x": 1.0}, 1.0)
    assert Fraction(applied) <= Fraction(1, 10)  # the `require p <= x / 10` lint proved holds


def test_an_interval_with_no_float_is_empty_at_runtime() -> None:
    rs = numerla_dsl.parse(EXACT)
    d = rs.decide({"y": 0.0, "x": 6.0})
    assert (d.source, d.reason_code) == ("fallback", "empty_set")
    batch = rs.decide_batch(np.array([[0.0, 6.0], [1e-17, 0.0], [0.0, 1.0]] * 8))
    assert list(batch.reason_code[:3]) == ["empty_set", "", ""]
    assert batch.intervals["p"][1].tolist() == [15.0, 15.0] and batch.intervals["p"][2, 1] == 0.09999999999999999


def _exact_ok(lo: float, hi: float, opens: tuple[bool, bool], exact) -> bool:
    """The float ends admit exactly the floats of the exact interval (first / last float inside,
    the one beyond outside)."""
    elo, elo_open, ehi, ehi_open = exact
    inside = lambda f: (elo < Fraction(f) if elo_open else elo <= Fraction(f)) and (Fraction(f) < ehi if ehi_open else Fraction(f) <= ehi)  # noqa: E731
    first = math.nextafter(lo, math.inf) if opens[0] else lo
    last = math.nextafter(hi, -math.inf) if opens[1] else hi
    return inside(first) and inside(last) and not inside(math.nextafter(first, -math.inf)) and not inside(math.nextafter(last, math.inf))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.data())
def test_runtime_intervals_equal_exact_arithmetic(data) -> None:
    """Differential: random rule files and boundary modes; single-mode and batch ends against the
    exact rational interval (the interpreter's), and no float in it means "empty_set"."""
    from tests.strategies import modes, rulesets

    gen = data.draw(rulesets(max_rules=5))
    interval = [c.name for c in gen.ir.controls if c.kind == "interval"]
    if not interval:
        return
    rs, interp = Ruleset.from_ir(gen.ir), Interpreter(gen.ir)
    ms = [data.draw(modes(gen, out_of_space=False)) for _ in range(20)]
    batch = rs.decide_batch(np.array([[float(m[v.name]) if not isinstance(m[v.name], str) else v.members.index(m[v.name]) for v in gen.ir.mode] for m in ms]))
    for i, mode in enumerate(ms):
        d = rs.decide(mode)
        assert batch.reason_code[i] == (d.reason_code or ""), mode
        for name in interval:
            exact = interp.exact_interval(mode, name)
            if d.source == "fallback":
                continue
            lo, hi = d.intervals[name]
            assert _exact_ok(lo, hi, d.interval_open[name], exact), (mode, name, d.intervals[name], exact)
            assert tuple(batch.intervals[name][i]) == (lo, hi) and tuple(batch.interval_open[name][i]) == d.interval_open[name]
        if d.reason_code == "empty_set":
            ref = interp.decide(mode)
            assert ref.reason_code == "empty_set", mode


# ---------------------------------------------------------------- open ends: replay and prepare

OPEN = """ruleset o
mode { x : real [0, 10] }
param p : real [0, 15]
fallback p = 0
rule r1: when x < 5 allow p < 2
rule r2: when x >= 5 allow p >= 2
"""


def test_replay_sees_an_open_end(tmp_path) -> None:
    log = tmp_path / "audit.jsonl"
    m = Monitor(numerla_dsl.parse(OPEN.replace("allow p >= 2", "allow p >= 1")), audit=log)
    m.decide({"x": 7.0})
    m.close()
    report = replay(log, numerla_dsl.parse(OPEN.replace("allow p >= 2", "allow p > 1")))
    assert [d.what for d in report.disagreements] == ["allowed set of p"]


@pytest.mark.parametrize("weights", [(0.6, 0.4), (0.4, 0.6)])
def test_prepare_never_allows_what_a_likely_mode_forbids(weights) -> None:
    m = Monitor(numerla_dsl.parse(OPEN))
    (d,) = m.prepare([[(weights[0], {"x": 1.0}), (weights[1], {"x": 7.0})]])
    assert (d.source, d.reason_code) == ("fallback", "empty_set")
    assert not (d.source == "rule" and d.intervals["p"][0] >= d.intervals["p"][1])


def test_prepare_keeps_the_open_ends_of_an_intersection() -> None:
    m = Monitor(numerla_dsl.parse(OPEN.replace("allow p >= 2", "allow p > 1")))
    (d,) = m.prepare([[(0.6, {"x": 1.0}), (0.4, {"x": 7.0})]])
    assert d.source == "rule" and d.intervals["p"] == (1.0, 2.0) and d.interval_open["p"] == (True, True)


# ---------------------------------------------------------------- smaller defects


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_a_bool_is_neither_a_real_nor_a_member_index(value) -> None:
    m = Monitor(numerla_dsl.parse(MIXED))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert m.decide({"x": value, "c": "a"}).reason_code == "error"
        assert m.decide({"x": 7.0, "c": value}).reason_code == "error"
        assert m.decide([7.0, value]).reason_code == "error"
        assert all(d.reason_code == "error" for d in m.prepare([{"x": 7.0, "c": value}] * 20))


@pytest.mark.parametrize("exc", [GeneratorExit, SystemExit, BaseException])
def test_a_feature_functions_base_exception_is_a_fallback(exc) -> None:
    def features(_):
        raise exc("sensor gone")

    m = Monitor(numerla_dsl.parse(MIXED), features=features)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert m.decide(object()).reason_code == "features"
        assert m.assess_from(features, 1, 2).decision.reason_code == "features"


def test_prepare_of_none_does_not_raise() -> None:
    assert Monitor(numerla_dsl.parse(MIXED)).prepare(None) == []  # type: ignore[arg-type]


def test_mask_of_an_interval_control_warns_and_does_not_raise() -> None:
    m = Monitor(numerla_dsl.parse(MIXED))
    with pytest.warns(RuntimeWarning, match="interval control"):
        assert m.mask({"x": 7.0, "c": "a"}, "p").size == 0


def test_an_unparseable_interval_proposal_gets_the_fallback_clipped_into_the_set() -> None:
    m = Monitor(numerla_dsl.parse(MIXED), action="p")
    applied, rec = m.filter({"x": 7.0, "c": "b"}, "fast")  # r2: p >= 1, the fallback is 0
    assert applied == 1.0 and rec.source == "rule" and rec.reason_code is None


def test_a_novel_candidates_mode_is_read_only() -> None:
    m = Monitor(numerla_dsl.parse(MIXED))
    m.decide({"x": math.inf, "c": "a"})
    (cand,) = m.novel_candidates
    with pytest.raises(TypeError):
        cand.mode["x"] = 1.0
    assert m.novel_candidates[0].mode["x"] == math.inf


def test_env_units_round_the_allowed_interval_inwards() -> None:
    # env = 0.1 * rule value (0.1 the float, 5.5e-18 above 1/10): the env image of p <= 3 is
    # [0, 0.30000000000000001665...], no float; `scale * hi` in floats is 0.30000000000000004,
    # above it, so an env value the monitor called allowed mapped back to p > 3
    from fractions import Fraction

    from numerla_dsl.frontend import parse
    from runtime.embedding.monitor import Monitor

    rs = parse('ruleset u "u"\nmode {\n  x : real [0, 10]\n}\nparam p : real [0, 10]\n'
               "rule r: when x > 1 allow p <= 3\notherwise allow *\nfallback p = 0\n")
    m = Monitor(rs, action="p", units={"p": (0.1, 0.0)})
    mode = {"x": 5.0}
    lo, hi, _, _ = m.interval(mode)
    assert 0.1 * 3.0 == 0.30000000000000004 and hi == 0.3 and lo == 0.0
    assert Fraction(hi) / Fraction(0.1) <= 3  # exactly inside
    for proposal in (0.30000000000000004, 0.9, float("nan"), 0.3, 0.2):
        applied, rec = m.filter(mode, proposal)
        assert lo <= applied <= hi, (proposal, applied)
        assert Fraction(applied) / Fraction(0.1) <= 3
        assert rec.intervened == (proposal not in (0.3, 0.2))
    neg = Monitor(rs, action="p", units={"p": (-0.1, 1.0)})  # a negative scale swaps the ends
    elo, ehi, _, _ = neg.interval(mode)
    assert ehi == 1.0 and Fraction(elo) >= 1 - Fraction(0.1) * 3
