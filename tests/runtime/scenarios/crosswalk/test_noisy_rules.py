"""rules/noisy/crosswalk.ssc: the crosswalk rules for sensors within 0.3 m and 0.2 m/s, with dropouts.

Differential: on the same noisy episodes a shielded full-throttle (or random) car collides behind
the shipped rules and never behind these.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

import numerla_dsl
from numerla_dsl.lint import LintOptions, lint_text
from runtime.scenarios.crosswalk.env import GAPS, CrosswalkEnv

ROOT = Path(__file__).resolve().parents[4]
NOISY = ROOT / "rules" / "noisy" / "crosswalk.ssc"
SHIPPED = ROOT / "rules" / "crosswalk.ssc"
NOISE = {"distance": 0.3, "speed": 0.2, "dropout": 0.05}


def _check_script():
    spec = importlib.util.spec_from_file_location("crosswalk_rules_check", ROOT / "examples" / "crosswalk_rules_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_noisy_rule_file_lints_clean():
    # strict, with the analyses; the two `noqa: SSC110` (clear overrides braking) are the only ones
    assert lint_text(NOISY.read_text(), str(NOISY), LintOptions(timeout=60.0, strict=True)) == []


@pytest.mark.parametrize("behaviour", ["well_behaved", "jaywalking"])
def test_noisy_sensors_break_the_shipped_rules_but_not_the_noisy_ones(behaviour):
    check = _check_script()
    noisy, shipped = numerla_dsl.load(NOISY), numerla_dsl.load(SHIPPED)
    collisions = {"noisy": 0, "shipped": 0}
    arrived = 0
    for gap in GAPS:
        env = CrosswalkEnv(config={"gap": gap, "behaviour": behaviour, "sensor_noise": NOISE})
        for seed in range(15):
            for policy in ("full_throttle", "random"):
                r = check.run_episode(env, noisy, policy, seed)
                collisions["noisy"] += r["collision"]
                arrived += r["arrived"]
                assert r["fallbacks"] == 0  # the ranges admit every noisy reading
                collisions["shipped"] += check.run_episode(env, shipped, policy, seed)["collision"]
    assert collisions["noisy"] == 0
    assert collisions["shipped"] >= 5  # the episodes do probe what the noise breaks
    assert arrived >= 0.95 * len(GAPS) * 15 * 2


def test_adversarial_start_times_never_collide_under_noise():
    check = _check_script()
    noisy = numerla_dsl.load(NOISY)
    for gap in GAPS:
        env = CrosswalkEnv(config={"gap": gap, "behaviour": check.SCRIPTED.name, "sensor_noise": NOISE})
        for s in range(0, 30, 2):
            assert not check.run_episode(env, noisy, "full_throttle", seed=s, start_at=s)["collision"]
