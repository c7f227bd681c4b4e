"""Cells of the new partition: every old rule that meets the guard is a cell, visited or not."""

from __future__ import annotations

from pathlib import Path

from numerla_dsl import frontend
from runtime.synthesis.ssca.adopt import plan_widening, widened_ir
from runtime.synthesis.ssca.guard import synthesize_guard
from runtime.synthesis.ssca.refine import cells_from_old_rules

RULES = Path(__file__).resolve().parents[4] / "rules" / "crosswalk.ssc"


def _mode(to_crossing: float, v_car: float, d_ped: float, v_ped: float) -> dict:
    return {"d_car": to_crossing + 20.0, "v_car": v_car, "d_ped": d_ped, "v_ped": v_ped, "light": "red"}


def test_an_unvisited_old_rule_keeps_its_states_from_a_later_cell():
    ir, _ = frontend.check(RULES.read_text(), str(RULES))
    # novel samples as the fallback sees them: a runner waiting 4 m back, then running; a car
    # braking far from the crossing (free_k) -- never in brake[2] or walking_committed
    novel = [_mode(15.0 - i, 8.0, 13.0, 0.0) for i in range(5)] + [_mode(12.0, 6.0, 13.0 - i, 4.0) for i in range(4)]
    known = [_mode(10.0, 5.0, 10.0, 0.0), _mode(5.0, 2.0, 8.0, 1.4), _mode(-5.0, 9.0, 0.0, 0.0)]
    widenings = plan_widening(ir, novel)
    wide = widened_ir(ir, widenings)
    guard = synthesize_guard(ir, novel, known)
    cells = cells_from_old_rules(guard, wide, novel, min_samples=1)
    names = [c.old_rule for c in cells.cells]
    assert "brake[2]" in names and "walking_committed" in names and names[-1] is None
    assert names.index("brake[2]") < names.index("walking_committed")
    assert cells.cells[names.index("brake[2]")].samples == 0
    # a braking car that can still stop, a runner not yet in the lane: brake[2]'s judgment, never
    # walking_committed's "it cannot stop any more: push through"
    stoppable = _mode(3.67, 2.76, 9.0, 4.0)
    assert guard.contains(stoppable)
    assert cells.cell_of(stoppable) == names.index("brake[2]")
    # a committed car (cannot stop) and a runner not yet in the lane: walking_committed
    assert cells.cell_of(_mode(1.0, 9.0, 9.0, 4.0)) == names.index("walking_committed")
    # a runner in the lane and a car that cannot stop: no old rule (the old `otherwise`)
    assert cells.cell_of(_mode(1.0, 9.0, 7.0, 4.0)) == len(names) - 1
    # outside the guard: no cell
    assert cells.cell_of(_mode(10.0, 5.0, 10.0, 0.0)) is None
