"""The side-by-side table of a highway-env and a SUMO reproduce run."""

from __future__ import annotations

import json
from pathlib import Path

from runtime.scenarios.sumo_crosswalk.compare import main, side_by_side


def _doc(rows):
    return {"runs": [dict(scenario=s, task=t, method=m, episodes=n, collision_rate=c / n, collision_ci95=[0.0, 0.5],
                          arrival_rate=1 - c / n, mean_reward=r) for s, t, m, n, c, r in rows]}


def test_only_shared_cells_are_paired_in_order(tmp_path: Path) -> None:
    highway = _doc([("jaywalking", 15, "rl", 10, 3, 1.0), ("well_behaved", 15, "numerla", 10, 0, 4.0),
                    ("well_behaved", 15, "rl", 10, 5, 0.5), ("well_behaved", 15, "rules_only", 10, 0, 3.0)])
    sumo = _doc([("well_behaved", 15, "rl", 4, 0, 5.0), ("jaywalking", 15, "rl", 4, 1, 4.5),
                 ("well_behaved", 15, "numerla", 4, 0, 2.0)])
    rows = side_by_side(highway, sumo)
    assert [(r["scenario"], r["method"]) for r in rows] == [("well_behaved", "rl"), ("well_behaved", "numerla"), ("jaywalking", "rl")]
    assert rows[0]["highway_collision_rate"] == 0.5 and rows[0]["sumo_collision_rate"] == 0.0
    (tmp_path / "h.json").write_text(json.dumps(highway))
    (tmp_path / "s.json").write_text(json.dumps(sumo))
    assert main([str(tmp_path / "h.json"), str(tmp_path / "s.json"), "-o", str(tmp_path / "out")]) == 0
    md = (tmp_path / "out.md").read_text()
    assert "| well-behaved | 15 m | RL | 10 / 4 | 0.500 [0.000, 0.500] | 0.000 [0.000, 0.500] |" in md
    assert len((tmp_path / "out.csv").read_text().splitlines()) == 4
