"""`numerla bench --only startup`: how fast the command line starts, next to `python -c pass`.

Each figure is the median wall time of fresh processes (a new interpreter each time, nothing kept
warm between runs but the OS file cache and the `__pycache__`), measured in the same run as the
baseline, `python -c pass` with the same interpreter. Goals (issue 14): `numerla --version` and
`numerla --help` <= 0.25 s; `numerla lint rules/crosswalk.ssc` (front end and every Z3 analysis)
<= 0.8 s.

The children run without PYTHONDONTWRITEBYTECODE: `pip install` writes the bytecode of an
installed package, so a user's start never recompiles the sources (one warm-up run writes it for
a source tree).

The command is the `numerla` console script installed beside the interpreter when there is one
(what a user types), else `python -m runtime.applications.cli`.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from runtime.applications.bench import BenchResult

GROUP = "startup"
ROOT = Path(__file__).resolve().parents[3]


def numerla_command() -> list[str]:
    script = Path(sys.executable).with_name("numerla")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "runtime.applications.cli"]


def wall_time(argv: list[str], repeat: int) -> float:
    """Median wall time, in seconds, of `repeat` fresh runs of `argv` (output discarded)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run(quick: bool) -> list[BenchResult]:
    repeat = 3 if quick else 9
    numerla = numerla_command()
    crosswalk = ROOT / "rules" / "crosswalk.ssc"
    if crosswalk.is_file():  # write the bytecode once, outside the figures
        wall_time(numerla + ["lint", str(crosswalk)], 1)
    baseline = wall_time([sys.executable, "-c", "pass"], repeat)
    cases = [
        ("numerla --version", ["--version"], "<= 0.25 s"),
        ("numerla --help", ["--help"], "<= 0.25 s"),
    ]
    if crosswalk.is_file():
        cases.append(("numerla lint rules/crosswalk.ssc", ["lint", str(crosswalk)], "<= 0.8 s"))
        cases.append(("numerla fmt --check rules/crosswalk.ssc", ["fmt", "--check", str(crosswalk)], None))
    return [
        BenchResult(GROUP, name, wall_time(numerla + args, repeat), "s", baseline, baseline_name="python -c pass", goal=goal)
        for name, args, goal in cases
    ]
