"""`numerla reproduce`: run the plan on a backend with a progress bar, then write and show the results."""

from __future__ import annotations

import datetime as _dt
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from runtime.scenarios.envs import get_env
from runtime.applications.experiment.backends import Backend, run_chunks
from runtime.applications.experiment.outputs import print_tables, results_document, write_outputs
from runtime.applications.experiment.plan import Plan
from runtime.applications.experiment.summary import summarise

QUICK_EPISODES = 30
# Per cell: 6 methods x 12 cells (stationary and non-stationary) = 14,400 episodes. Sized by CPU time,
# not measured at full length: `reproduce --quick --tasks 25` took 74 s of CPU for 720 episodes
# (0.10 s each, the average over the six methods), so 14,400 take ~1,500 CPU-s, ~12.5 min on 2 cores.
DEFAULT_EPISODES = 200
CHUNK_SIZE = 25  # episodes per task: big enough to amortise env/agent set-up, small enough to balance


@dataclass
class RunResult:
    out: Path
    document: dict[str, Any]
    files: list[Path]


def default_out_dir(seed: int) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"seed{seed}-{stamp}"


def reproduce(plan: Plan, backend: Backend, out: Path, rules: str | None, console: Console | None = None) -> RunResult:
    # Wide enough for the result tables even when stdout is a pipe (rich then assumes 80 columns).
    console = console or Console(width=None if Console().is_terminal else 120)
    chunks = plan.chunks(CHUNK_SIZE)
    total = sum(len(c) for c in chunks)
    console.print(
        f"reproduce: {len(plan.cells())} cells x {plan.episodes} episodes = {total} episodes on {backend.label}, seed {plan.seed}"
    )
    episodes: list[dict[str, Any]] = []
    start = time.perf_counter()
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        bar = progress.add_task("episodes", total=total)
        for results in run_chunks(backend, chunks, rules):
            episodes.extend(results)
            progress.advance(bar, len(results))
    elapsed = time.perf_counter() - start
    episodes.sort(key=lambda e: (e["scenario"], e["task"], e["method"], e["index"]))
    cells = summarise(episodes)
    meta = {
        "env": plan.env,
        "episodes_per_cell": plan.episodes,
        "mode_chains": {c.name: {"initial": c.initial, "modes": list(c.modes), "matrix": [list(r) for r in c.matrix]} for c in plan.chains},
        "sensor_noise": None if plan.noise is None else dict(zip(("distance", "speed", "dropout"), plan.noise)),
        "policy": plan.policy,
        "overrides": dict(plan.overrides),  # AgentConfig fields set for every agent (a search's point)
        "data": plan.data,
        "backend": backend.label,
        "rules": rules,
        "collision_disagreements": sum(bool(e.get("collision_disagreement")) for e in episodes),
        "finished": _dt.datetime.now().isoformat(timespec="seconds"),
    }
    doc = results_document(plan.seed, elapsed, cells, meta)
    files = write_outputs(out, doc, episodes, cells)
    print_tables(console, cells, get_env(plan.env).label)
    console.print(f"{total} episodes in {elapsed:.1f} s; results in {out}/")
    return RunResult(out, doc, files)
