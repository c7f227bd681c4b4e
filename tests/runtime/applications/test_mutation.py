"""Mutants of the crosswalk rules: `verify` never proves one that collides in the env, and every
colliding mutant's trace replays in the env to a collision or a near miss (a CI-sized subset; the
full 34-mutant x 300-episode run is `python -m runtime.applications.mutation`, results in docs/results/)."""

from __future__ import annotations

from pathlib import Path

import pytest

from runtime.applications.mutation import MUTANTS, NEAR_MISS, apply, run_mutant, table

FIXTURE = Path(__file__).resolve().parents[2] / "numerla_dsl" / "verify" / "crosswalk_v1.ssc"
CI_SUBSET = ("walker_first", "clear_slow_in_lane", "commit_half", "free_9_any", "passed_early", "coast_before_free")


def test_every_mutant_applies_and_changes_the_rules() -> None:
    text = FIXTURE.read_text()
    assert len(MUTANTS) >= 30 and len({m.name for m in MUTANTS}) == len(MUTANTS)
    assert {m.kind for m in MUTANTS} == {"constant", "reorder", "loosen"}
    assert len({apply(text, m) for m in MUTANTS}) == len(MUTANTS)


@pytest.fixture(scope="module")
def rows():
    text = FIXTURE.read_text()
    # 3000 falsification runs find every colliding mutant of this subset and keep the unknown ones short
    return [run_mutant(text, next(m for m in MUTANTS if m.name == name), episodes=36, falsify=3000) for name in CI_SUBSET]


def test_no_proved_mutant_collides(rows) -> None:
    assert table(rows)["proved"]["collides"] == 0
    assert any(r.verdict == "proved" for r in rows)  # the subset holds both kinds
    assert any(r.collisions for r in rows)


def test_every_colliding_mutant_is_unproved_with_a_trace_that_replays_to_a_near_miss(rows) -> None:
    for r in rows:
        if r.collisions:
            assert r.verdict in ("counterexample", "unknown"), r
            assert r.trace_kind is not None, r
            assert r.replay_collided or r.replay_min_gap < NEAR_MISS, r
