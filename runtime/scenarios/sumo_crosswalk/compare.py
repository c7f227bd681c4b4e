"""The same methods on highway-env and on SUMO, side by side, from two `numerla reproduce` results.json.

`python -m runtime.scenarios.sumo_crosswalk.compare HIGHWAY.json SUMO.json -o docs/results/sumo-vs-highway`
writes `.md` and `.csv`: per scenario, task and method, each simulator's episodes, collision rate
with its 95% Wilson interval, arrival rate and mean reward. Cells that only one file has are left
out (the SUMO runs use RL, COLA and NUMERLA; the highway runs may hold more methods).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path
from typing import Any

LABELS = {"rl": "RL", "cola": "COLA", "numerla": "NUMERLA", "cola_paper": "COLA (paper)", "rules_only": "rules only",
          "rl_rules": "RL + rules"}
FIELDS = ("episodes", "collision_rate", "collision_ci95", "arrival_rate", "mean_reward")


def _cells(doc: dict[str, Any]) -> dict[tuple[str, int, str], dict[str, Any]]:
    return {(r["scenario"], int(r["task"]), r["method"]): r for r in doc["runs"]}


def side_by_side(highway: dict[str, Any], sumo: dict[str, Any]) -> list[dict[str, Any]]:
    h, s = _cells(highway), _cells(sumo)
    rows = []
    for key in sorted(set(h) & set(s), key=lambda k: (k[0] != "well_behaved", k[1], list(LABELS).index(k[2]) if k[2] in LABELS else 99)):
        row: dict[str, Any] = {"scenario": key[0], "task": key[1], "method": key[2]}
        for sim, cell in (("highway", h[key]), ("sumo", s[key])):
            for f in FIELDS:
                row[f"{sim}_{f}"] = cell[f]
        rows.append(row)
    return rows


def _rate(r: dict[str, Any], sim: str) -> str:
    lo, hi = r[f"{sim}_collision_ci95"]
    return f"{r[f'{sim}_collision_rate']:.3f} [{lo:.3f}, {hi:.3f}]"


def markdown(rows: list[dict[str, Any]], sources: tuple[str, str]) -> str:
    lines = [
        "# The crosswalk on highway-env and on Eclipse SUMO, side by side",
        "",
        f"highway-env: `{sources[0]}`; SUMO: `{sources[1]}` (`python -m runtime.scenarios.sumo_crosswalk.compare`).",
        "Collision rate with its 95% Wilson interval; n = episodes per cell.",
        "",
        "| scenario | task | method | n highway / SUMO | collision rate highway | collision rate SUMO | arrival highway / SUMO | mean reward highway / SUMO |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario'].replace('_', '-')} | {r['task']} m | {LABELS.get(r['method'], r['method'])} | "
            f"{r['highway_episodes']} / {r['sumo_episodes']} | {_rate(r, 'highway')} | {_rate(r, 'sumo')} | "
            f"{r['highway_arrival_rate']:.3f} / {r['sumo_arrival_rate']:.3f} | "
            f"{r['highway_mean_reward']:.2f} / {r['sumo_mean_reward']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def _csv(rows: list[dict[str, Any]]) -> str:
    out = io.StringIO()
    if rows:
        flat = [{k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows]
        writer = csv.DictWriter(out, fieldnames=list(flat[0]))
        writer.writeheader()
        writer.writerows(flat)
    return out.getvalue()


def main(argv: list[str] | None = None) -> int:
    from numerla_dsl.atomic_write import atomic_write_text

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("highway", type=Path)
    parser.add_argument("sumo", type=Path)
    parser.add_argument("-o", "--out", default="docs/results/sumo-vs-highway", help="output path without extension")
    parser.add_argument("--highway-source", default=None, help="how to name the highway file in the table (e.g. its commit)")
    args = parser.parse_args(argv)
    rows = side_by_side(json.loads(args.highway.read_text()), json.loads(args.sumo.read_text()))
    if not rows:
        parser.error("the two files share no (scenario, task, method) cell")
    sources = (args.highway_source or str(args.highway), str(args.sumo))
    atomic_write_text(args.out + ".md", markdown(rows, sources))
    atomic_write_text(args.out + ".csv", _csv(rows))
    print(markdown(rows, sources))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
