"""The novel-mode experiment: the widen-only ablation runs on the same episodes as SSCA."""

from pathlib import Path

from runtime.synthesis.ssca.novel_mode_study import run
from runtime.synthesis.ssca.pipeline import SSCAConfig

RULES = Path(__file__).resolve().parents[4] / "rules" / "crosswalk.ssc"


def test_widen_only_takes_ssca_ranges_and_no_new_rule():
    out = run(RULES, episodes=4, seed=1, train_episodes=12, config=SSCAConfig(rollouts=20, horizon=15, seed=1))
    wide = out["widen_only"]
    assert wide["episodes"] == out["ssca"]["episodes"] == 4
    assert wide["widened"] == out["synthesis"]["widened"]  # the same ranges as the SSCA candidate
    assert wide["widened"]["v_ped"][1] > 1.4  # the runner (3+ m/s) is inside the widened space
    # widen-only has no judgment of its own: the runner meets the old rules, never an ssca_ rule
    assert out["_candidate_text"] is not None and "rule ssca_" in out["_candidate_text"]


def _widened() -> str:
    text = RULES.read_text()
    for old, new in (("d_ped : real [-1, 10]", "d_ped : real [-1, 13]"), ("v_ped : real [-1, 1.4]", "v_ped : real [-1, 4]")):
        assert old in text
        text = text.replace(old, new)
    return text


def test_widening_covers_the_runner_but_not_the_sprinter():
    """The sprinter reaches the lane before `commit` clears: the old judgments with wider ranges
    collide on it, and not on the runner (whose 1.175 s to the lane `commit` does cover)."""
    import numerla_dsl
    from runtime.embedding.monitor import Monitor
    from runtime.synthesis.ssca.novel_mode_study import drive

    wide = numerla_dsl.parse(_widened(), "wide.ssc")
    seeds = list(range(60))
    sprinter = drive(Monitor(wide), "sprinter", seeds)
    runner = drive(Monitor(wide), "runner", seeds)
    assert runner.collisions == 0 and runner.fallback_share == 0.0
    assert sprinter.collisions >= 3 and sprinter.fallback_share == 0.0  # inside the widened space
