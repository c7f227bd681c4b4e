"""Writing a reproduce run: results.json, CSVs, reward figures, and the rich tables on screen."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from numerla_dsl.atomic_write import atomic_write_bytes, atomic_write_text
from runtime.applications.experiment.paper import PAPER_COLLISION_RATES, paper_json
from runtime.applications.experiment.plan import METHODS
from runtime.applications.experiment.summary import CellSummary

METHOD_LABELS = {
    "rl": "RL", "rules_only": "rules only", "rl_rules": "RL + rules", "cola_paper": "COLA (paper CLO)",
    "cola": "COLA (tuned)", "numerla": "NUMERLA",
}  # fmt: skip
PAPER_ROW = {"rl": "rl", "cola_paper": "cola", "cola": "cola", "numerla": "numerla"}  # our method -> the paper's row
COLUMNS = (
    "method", "task", "episodes", "mean reward [95% CI]", "collision rate [95% CI]", "paper", "arrival",
    "mean time (s)", "CLO accepted",
)  # fmt: skip
RUN_KEYS = (
    "scenario", "task", "method", "episodes", "collisions", "collision_rate", "arrival_rate",
    "mean_reward", "std_reward", "mean_time",
)  # fmt: skip


def results_document(seed: int, elapsed_s: float, cells: list[CellSummary], meta: dict[str, Any]) -> dict[str, Any]:
    runs = []
    for c in cells:
        row = c.as_json()
        ordered = {k: row[k] for k in RUN_KEYS}
        ordered.update({k: v for k, v in row.items() if k not in ordered})
        runs.append(ordered)
    return {"seed": seed, "elapsed_s": elapsed_s, "runs": runs, "paper": paper_json(), "meta": meta}


def write_outputs(out: Path, doc: dict[str, Any], episodes: list[dict[str, Any]], cells: list[CellSummary]) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "results.json", out / "summary.csv", out / "episodes.csv", out / "results.md"]
    atomic_write_text(written[0], json.dumps(doc, indent=2))
    atomic_write_text(written[1], _csv([c.as_json() for c in cells]))
    atomic_write_text(written[2], _csv(episodes))
    atomic_write_text(written[3], markdown_tables(cells))
    for scenario in dict.fromkeys(c.scenario for c in cells):
        mine = [c for c in cells if c.scenario == scenario]
        for name, figure in (("reward", reward_figure), ("collision", collision_figure)):
            path = out / f"{name}_{scenario}.png"
            atomic_write_bytes(path, figure(scenario, mine))
            written.append(path)
    return written


def _csv(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0].keys()))
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (";".join(f"{x:.6g}" for x in v) if isinstance(v, (list, tuple)) else v) for k, v in r.items()})
    return buf.getvalue()


def _grouped_bars(scenario: str, cells: list[CellSummary], value, error, ylabel: str, paper: bool) -> bytes:
    """Bars per task and method; `value`/`error` read a cell; `paper` overlays the paper's rates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    tasks = sorted({c.task for c in cells})
    methods = [m for m in METHODS if any(c.method == m for c in cells)]
    width = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(7.6, 4.0), dpi=120)
    x = np.arange(len(tasks))
    for i, m in enumerate(methods):
        by_task = {c.task: c for c in cells if c.method == m}
        pos = x + (i - (len(methods) - 1) / 2) * width
        heights = [value(by_task[t]) if t in by_task else np.nan for t in tasks]
        errs = np.array([error(by_task[t]) if t in by_task else (0.0, 0.0) for t in tasks]).T
        bars = ax.bar(pos, heights, width, yerr=errs, capsize=4, label=METHOD_LABELS.get(m, m))
        if paper:
            ref = [_paper_rate(scenario, m, t) or np.nan for t in tasks]
            ax.scatter(pos, ref, marker="D", s=45, facecolors="white", edgecolors="black", linewidths=1.5,
                       zorder=3, label="the paper (CARLA)" if i == 0 else None)
    ax.set_xticks(x, [f"{t} m" for t in tasks])
    ax.set_xlabel("task (initial gap to the crossing)")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{scenario.replace('_', '-')} pedestrian")
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def reward_figure(scenario: str, cells: list[CellSummary]) -> bytes:
    """Bars of mean reward with std error bars per task and method, like the paper's figures."""
    return _grouped_bars(scenario, cells, lambda c: c.mean_reward, lambda c: (c.std_reward, c.std_reward),
                         "mean episode reward (± std)", paper=False)


def collision_figure(scenario: str, cells: list[CellSummary]) -> bytes:
    """Collision rates with their 95% Wilson intervals, the paper's rates overlaid as diamonds."""
    return _grouped_bars(
        scenario, cells, lambda c: c.collision_rate,
        lambda c: (c.collision_rate - c.collision_ci95[0], c.collision_ci95[1] - c.collision_rate),
        "collision rate (95% CI)", paper=True,
    )


def _paper_rate(scenario: str, method: str, task: int) -> float | None:
    return PAPER_COLLISION_RATES.get(scenario, {}).get(PAPER_ROW.get(method, ""), {}).get(task)


def _row(c: CellSummary) -> list[str]:
    """One cell as the table's strings (the Markdown and the on-screen tables are the same)."""
    paper = _paper_rate(c.scenario, c.method, c.task)
    lo, hi = c.collision_ci95
    rlo, rhi = c.reward_ci95
    return [
        METHOD_LABELS.get(c.method, c.method),
        f"{c.task} m",
        str(c.episodes),
        f"{c.mean_reward:.2f} [{rlo:.2f}, {rhi:.2f}]",
        f"{c.collision_rate:.4f} [{lo:.4f}, {hi:.4f}]",
        "" if paper is None else f"{paper:.4f}",
        f"{c.arrival_rate:.3f}",
        "-" if c.mean_time is None else f"{c.mean_time:.2f}",
        "-" if c.clo_accept_rate is None else f"{c.clo_accept_rate:.2f}",
    ]


def _title(scenario: str) -> str:
    from runtime.applications.experiment.plan import SCENARIOS

    return scenario if scenario in SCENARIOS else f"{scenario} (non-stationary)"


def markdown_tables(cells: list[CellSummary]) -> str:
    """The same tables as on screen, as Markdown (for a README or a report)."""
    lines: list[str] = []
    for scenario in dict.fromkeys(c.scenario for c in cells):
        lines += [f"**{_title(scenario)}**", "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        lines += ["| " + " | ".join(_row(c)) + " |" for c in cells if c.scenario == scenario]
        lines.append("")
    return "\n".join(lines)


def print_tables(console: Console, cells: list[CellSummary], env_label: str = "highway-env") -> None:
    for scenario in dict.fromkeys(c.scenario for c in cells):
        table = Table(title=f"{_title(scenario)}: ours on {env_label} vs the paper (CARLA)")
        for col in COLUMNS:
            table.add_column(col, justify="right" if col != "method" else "left")
        for c in (c for c in cells if c.scenario == scenario):
            table.add_row(*_row(c))
        console.print(table)
