"""SSCA end to end on the real crosswalk (highway-env) with the shipped rules and the runner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import numerla_dsl
from numerla_dsl import frontend
from numerla_dsl.lint import LintOptions, lint_text
from runtime.embedding.monitor import Monitor
from runtime.synthesis.ssca.adopt import adopt
from runtime.synthesis.ssca.allowed_set import Snapshot, estimate_set, synthesize_allowed_set
from runtime.scenarios.crosswalk.synthesis import rollout_spec
from runtime.synthesis.ssca.detection import NoveltyDetector
from runtime.synthesis.ssca.novel_mode_study import drive, learn
from runtime.synthesis.ssca.pipeline import SSCAConfig, new_rule_name

RULES = Path(__file__).resolve().parents[4] / "rules" / "crosswalk.ssc"
RUNNER_MODE = {"d_car": 30.0, "v_car": 6.0, "d_ped": 9.0, "v_ped": 4.0, "light": "red"}  # running
WAITING_RUNNER = {"d_car": 35.0, "v_car": 8.0, "d_ped": 13.0, "v_ped": 0.0, "light": "red"}  # 4 m back


@pytest.fixture(scope="module")
def learned():
    text = RULES.read_text()
    shipped = numerla_dsl.parse(text, str(RULES))
    monitor = Monitor(shipped)
    cfg = SSCAConfig(rollouts=30, horizon=20, seed=3)
    report, detector, phase = learn(monitor, text, str(RULES), "runner", 16, 3, window=3, config=cfg)
    return shipped, monitor, report, detector


def test_learning_phase_detects_the_runner_and_keeps_samples(learned):
    _, _, report, detector = learned
    assert detector.detections > 0
    # both criteria fire on a runner: out of the mode space, and the known-mode belief's surprise
    assert detector.flagged_out_of_space > 0 and detector.flagged_by_surprise > 0
    assert detector.samples and all(s.snapshot is not None for s in detector.samples)
    # only out-of-space steps: waiting 4 m back (d_ped 13) or running (4 m/s)
    assert all(s.mode["v_ped"] > 1.4 or s.mode["d_ped"] > 10 for s in detector.samples)
    assert {s.mode["d_ped"] for s in detector.samples} >= {13.0}
    # the runner is out of space from the first step the car senses it, 15 m before the crossing
    first = {}
    for s in detector.samples:
        first.setdefault(s.episode, s)
    assert first and all(s.mode["d_car"] - 20.0 > 13.0 for s in first.values())  # one step is < 1.3 m
    assert report.guard.to_source() == "(d_ped > 10 or v_ped > 1.4)"
    assert all(report.guard.contains(s.mode) for s in detector.samples)


def test_synthesised_ruleset_passes_lint(learned):
    # seeded: this learning phase finds a verified candidate (the rejection path has its own tests
    # in test_adopt.py); a rejection here would be a regression, so it fails with the reasons
    _, _, report, _ = learned
    assert report.candidate is not None, [a.verification.reasons for a in report.attempts]
    # a generated file the front end rejects is a bug, never a verification outcome (a family
    # member's cell was once named `ssca_1_free[2]`, so every SSCAP plan fell back)
    for attempt in report.attempts:
        assert not any(r.startswith("SSC0") for r in attempt.verification.reasons), attempt.verification.reasons
    errors = [d for d in lint_text(report.candidate.text, "runner.ssc", LintOptions()) if d.severity == "error"]
    assert errors == []
    for rule in report.candidate.rules:  # provenance on every new rule
        assert f"rule {rule.name} " in report.candidate.text and rule.provenance
    assert "SSCA widened v_ped from [-1, 1.4] to [-1, 4]" in report.candidate.text
    assert "SSCA widened d_ped from [-1, 10] to [-1, 13]" in report.candidate.text


def test_adopted_rules_take_the_runner_into_the_mode_space(learned):
    shipped, monitor, report, _ = learned
    assert monitor.decide(RUNNER_MODE).out_of_space and monitor.decide(WAITING_RUNNER).out_of_space
    assert adopt(monitor, report.verification)
    for mode in (RUNNER_MODE, WAITING_RUNNER):
        d = monitor.decide(mode)
        assert not d.out_of_space and d.rule is not None and d.rule.startswith("ssca_1")
    # the known modes decide as before
    walker = {"d_car": 30.0, "v_car": 6.0, "d_ped": 9.0, "v_ped": 1.4, "light": "red"}
    a, b = shipped.decide(walker), monitor.decide(walker)
    assert a.rule == b.rule and np.array_equal(a.masks["throttle"], b.masks["throttle"])


def test_sscap_set_meets_its_bound_or_is_a_single_action(learned):
    shipped, _, report, detector = learned
    for cell in report.cells:
        chosen = cell.allowed.chosen
        assert len(chosen.actions) >= 1  # never empty
        if cell.allowed.met:
            assert chosen.ucb <= cell.allowed.epsilon
        else:
            assert len(chosen.actions) == 1
    # an impossible budget is never met, and still gives one action
    snaps = [Snapshot(s.snapshot, s.mode) for s in detector.samples[:20]]
    spec = rollout_spec(shipped, lambda m: m["v_ped"] > 1.4)
    res = synthesize_allowed_set(snaps, 7, spec, epsilon=1e-9, rollouts=20, horizon=10, fallback=4)
    assert not res.met and len(res.chosen.actions) == 1


def test_rollouts_run_in_copies_and_leave_the_snapshot_untouched(learned):
    shipped, _, _, detector = learned
    s = detector.samples[0]
    before = (s.snapshot.vehicle.position.copy(), s.snapshot.decision_steps)
    spec = rollout_spec(shipped, lambda m: m["v_ped"] > 1.4)
    est = estimate_set([Snapshot(s.snapshot, s.mode)], [1], spec, rollouts=3, horizon=15, delta=0.05,
                       rng=np.random.default_rng(0))  # fmt: skip
    assert est.rollouts == 1
    assert np.array_equal(s.snapshot.vehicle.position, before[0]) and s.snapshot.decision_steps == before[1]


def test_known_modes_never_flag_novelty():
    shipped = numerla_dsl.load(RULES)
    det = NoveltyDetector(window=3)
    r = drive(Monitor(shipped), "jaywalking", list(range(10)), detector=det)
    assert det.detections == 0 and det.samples == [] and r.collision_rate == 0.0


def test_tightened_old_rules_only_ever_allow_less():
    """The optional second update (SSCAP on the old partitions that led into the novel mode)."""
    from runtime.scenarios.crosswalk.synthesis import ActionMap
    from runtime.synthesis.ssca.tighten import tighten

    from runtime.scenarios.crosswalk.behaviours import LIGHTS, Behaviour, register_behaviour

    # the mode tightening is for: a runner who waits *at* the kerb like a walker, so it only shows
    # once it runs (the far-back `runner` shows at first sight, and leaves nothing to tighten)
    register_behaviour(
        Behaviour("test_kerb_runner", "waits at the kerb, runs at 5 m/s", dict.fromkeys(LIGHTS, 0.03), walking_speed=5.0),
        replace=True,
    )
    shipped = numerla_dsl.load(RULES)
    det = NoveltyDetector(window=3, precursor_window=10)
    drive(Monitor(shipped), "test_kerb_runner", list(range(2_000_000, 2_000_012)), detector=det, keep_snapshots=True)
    assert det.precursors and all(not shipped.decide(p.mode).out_of_space for p in det.precursors)
    amap = ActionMap(shipped)
    found = tighten(
        shipped, det.precursors, amap.env_mask, lambda inside: rollout_spec(shipped, inside), 7,
        epsilon=0.05, delta=0.05, horizon=15, rollouts=10, seed=0, min_samples=3,
    )  # fmt: skip
    assert found  # the approach bands are visited before every runner shows
    for t in found:
        assert set(t.allowed.chosen.actions) < set(t.old_actions)
        assert t.allowed.chosen.actions  # never empty


def test_exploration_keeps_only_wanted_states_as_real_snapshots(learned):
    """States reached by following an old judgment: each kept one is what its own simulator copy shows."""
    from runtime.scenarios.crosswalk.synthesis import FASTEST_FIRST
    from runtime.synthesis.ssca.explore import reached_states

    shipped, _, report, detector = learned
    waiting = [Snapshot(s.snapshot, s.mode) for s in detector.samples if s.mode["v_ped"] == 0][:15]
    assert waiting
    before = [(w.env.vehicle.position.copy(), w.env.decision_steps) for w in waiting]
    spec = rollout_spec(shipped, lambda m: m["v_ped"] == 0)  # hold full throttle while it waits

    def running(mode):
        return mode["v_ped"] > 1.4

    found = reached_states(waiting, [FASTEST_FIRST[0]], spec, running, rollouts_per_state=2, horizon=30,
                           cap=5, rng=np.random.default_rng(0))  # fmt: skip
    assert 0 < len(found) <= 5
    for f in found:
        assert running(f.mode)
        env = f.env
        assert f.mode["v_ped"] == env.pedestrian.speed and f.mode["d_ped"] == env.pedestrian.remaining
    for w, (pos, steps) in zip(waiting, before):  # the starts are never stepped
        assert np.array_equal(w.env.vehicle.position, pos) and w.env.decision_steps == steps
    # the synthesis ran its sweeps and says whether they reached a fixed point
    assert report.sweeps >= 1 and isinstance(report.fixed_point, bool)
    assert any(c.old_rule == "walking_committed" for c in report.cells)


def test_provenance_never_says_within_the_bound_and_no_set_met_it(learned):
    """A merged run's pooled estimate may pass while one of its cells alone did not: say that."""
    _, _, report, _ = learned
    if report.candidate is None:
        return
    for rule in report.candidate.rules:
        text = "\n".join(rule.provenance)
        assert not ("<= epsilon" in text and "no set met the bound" in text), text


@settings(deadline=None, max_examples=50)
@given(st.lists(st.from_regex(r"[a-z][a-z0-9_]{0,6}(\[[0-9]{1,2}\])?", fullmatch=True), min_size=1, max_size=8))
def test_new_rule_names_are_names_and_unique(olds):
    taken: set[str] = set()
    names = [new_rule_name("ssca_1", old, taken) for old in olds]
    assert len(set(names)) == len(names)
    for name in names:  # each parses as a rule name
        ir, diags = frontend.check(f'ruleset r "d"\nmode {{ x : real [0, 1] }}\naction u : {{0, 1}}\n'
                                   f'rule {name} "d":\n  when x > 0.5\n  allow u == 0\n'
                                   f'otherwise allow u == 1\nfallback u = 1\n', "n.ssc")
        assert ir is not None and ir.rules[0].name == name, [d.message for d in diags]
