"""Benchmark groups for `numerla bench`.

Each group is a module `runtime.applications.bench.<group>` (a `-` in the group's name is `_` in the module's) with `run(quick: bool) -> list[BenchResult]`. A
figure always comes with a baseline measured in the same run (these machines are noisy), and
`ratio = value / baseline`.
"""

from __future__ import annotations

import importlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from rich.console import Console
from rich.table import Table

GROUPS = ("dsl", "analysis", "env", "overhead", "cola", "sumo", "verify", "codegen", "startup", "lint-cli")


@dataclass
class BenchResult:
    group: str
    name: str
    value: float
    unit: str
    baseline: float | None = None  # the in-run reference figure, same unit
    ratio: float | None = None  # value / baseline
    baseline_name: str | None = None  # what the baseline measures
    goal: str | None = None  # the target, for the reader
    met: bool | None = None  # whether the figure meets `goal`, where the group judges it

    def __post_init__(self) -> None:
        if self.ratio is None and self.baseline:
            self.ratio = self.value / self.baseline


def timings(fn: Callable[[], object], repeat: int, clock: Callable[[], float] = time.perf_counter) -> list[float]:
    """The sorted times of `repeat` calls of `fn` by `clock` (the first is the best of them)."""
    out = []
    for _ in range(repeat):
        start = clock()
        fn()
        out.append(clock() - start)
    return sorted(out)


def _goal_cell(r: BenchResult) -> str:
    if not r.goal:
        return ""
    return r.goal if r.met is None else f"{r.goal}: {'met' if r.met else 'MISSED'}"


def run_groups(only: list[str] | None, json_path: Path | None, quick: bool) -> int:
    # Wide enough for the table when stdout is a pipe (rich then assumes 80 columns).
    console = Console(width=None if Console().is_terminal else 200)
    wanted = list(only) if only else list(GROUPS)
    unknown = [g for g in wanted if g not in GROUPS]
    if unknown:
        console.print(f"[red]unknown bench group(s): {', '.join(unknown)}; known: {', '.join(GROUPS)}")
        return 2
    results: list[BenchResult] = []
    for group in wanted:
        try:
            name = f"runtime.applications.bench.{group.replace('-', '_')}"
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                console.print(f"[yellow]bench group {group!r} is not built yet; skipped")
                continue
            raise
        with console.status(f"bench {group} ..."):
            results.extend(module.run(quick))
    table = Table(title="numerla bench")
    for col in ("group", "name", "value", "unit", "baseline", "ratio", "goal"):
        table.add_column(col)
    for r in results:
        table.add_row(
            r.group,
            r.name,
            f"{r.value:.4g}",
            r.unit,
            "" if r.baseline is None else f"{r.baseline:.4g} ({r.baseline_name or 'baseline'})",
            "" if r.ratio is None else f"{r.ratio:.3g}",
            _goal_cell(r),
        )
    console.print(table)
    if json_path is not None:
        from numerla_dsl.atomic_write import atomic_write_text

        atomic_write_text(json_path, json.dumps([asdict(r) for r in results], indent=2))
    return 0
