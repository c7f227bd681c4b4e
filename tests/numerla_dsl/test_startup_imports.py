"""`numerla lint` starts light (issue 20): the front end alone imports neither the solver, numpy nor
Lark (Lark only for a file with a syntax error), so `--select SSC0` on a small file costs the
interpreter, typer and pydantic, not the analyses' stack."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, sys
from runtime.applications.cli import main
sys.argv = ["numerla", "lint", sys.argv[1], "--select", "SSC0"]
try:
    main()
except SystemExit:
    pass
print(json.dumps(sorted(m for m in ("z3", "numpy", "lark", "numerla_dsl.codes", "numerla_dsl.lower_dynamics") if m in sys.modules)))
"""


def _heavy_modules(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "t.ssc"
    path.write_text(text, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", PROBE, str(path)], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300, check=False)
    return json.loads(done.stdout.strip().splitlines()[-1])


GOOD = "ruleset t\nmode { x : real [0, 1] }\naction a : {0, 1}\nrule r: when x < 0.5 allow a == 1\notherwise allow *\nfallback a = 0\n"


def test_the_front_end_alone_imports_no_solver_numpy_or_lark(tmp_path: Path) -> None:
    assert _heavy_modules(tmp_path, GOOD) == []


def test_a_syntax_error_takes_larks_path(tmp_path: Path) -> None:
    assert _heavy_modules(tmp_path, GOOD.replace("x < 0.5", "x < ")) == ["lark"]
