"""Adoption into a running monitor: a decision is made wholly by the old or wholly by the new rules."""

from __future__ import annotations

import threading

import numpy as np

import numerla_dsl
from runtime.embedding.monitor import Monitor
from runtime.synthesis.ssca.adopt import Verification, adopt

TEMPLATE = """\
ruleset r{k}
mode {{
  x : real [0, {hi}]
}}
action a : {{1.0, 0.5, 0.0, -0.5, -1.0}}
rule rule_{k}:
  when x >= 0
  allow {allow}
fallback a = -1.0
"""

OLD = numerla_dsl.parse(TEMPLATE.format(k="old", hi=1, allow="a <= -0.5"))
NEW = numerla_dsl.parse(TEMPLATE.format(k="new", hi=5, allow="a >= 0"))
EXPECTED = {
    "rule_old": [False, False, False, True, True],
    "rule_new": [True, True, True, False, False],
}


def test_swap_takes_effect_between_two_steps_never_half_applied():
    monitor = Monitor(OLD)
    stop = threading.Event()
    seen: list[tuple[str | None, tuple[bool, ...]]] = []

    def control_loop() -> None:
        while not stop.is_set():
            d = monitor.decide({"x": 0.5})
            seen.append((d.rule, tuple(bool(b) for b in d.masks["a"])))

    t = threading.Thread(target=control_loop)
    t.start()
    try:
        for i in range(300):
            assert adopt(monitor, Verification(True, ruleset=NEW if i % 2 == 0 else OLD))
    finally:
        stop.set()
        t.join()
    assert seen, "the control loop made no decision"
    rules = {r for r, _ in seen}
    assert rules <= set(EXPECTED)
    for rule, mask in seen:  # every decision is one version's rule with that version's mask
        assert list(mask) == EXPECTED[rule]


def test_after_adoption_the_next_step_uses_the_new_rules():
    monitor = Monitor(OLD)
    assert monitor.decide({"x": 3.0}).out_of_space  # outside the old range: a novel candidate
    assert adopt(monitor, Verification(True, ruleset=NEW))
    d = monitor.decide({"x": 3.0})
    assert d.rule == "rule_new" and not d.out_of_space
    assert np.array_equal(d.masks["a"], EXPECTED["rule_new"])


def test_a_rejected_verification_swaps_nothing():
    monitor = Monitor(OLD)
    assert not adopt(monitor, Verification(False, reasons=["SSC105 ..."], ruleset=NEW))
    assert monitor.ruleset is OLD
