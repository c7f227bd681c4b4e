"""CI: the base install (no extras) is enough for a rule author and for the runtime Monitor.

Run with the python of a fresh venv that has only `pip install .`, from outside the source tree
(so that the installed package is the one imported). For every rule file under RULES_DIR:
`numerla lint`, `numerla fmt --check`, `numerla compile` and `numerla explain` (at a mode made
from the compiled file: each real variable at its midpoint, each enumeration at its first
member) must succeed; then `from runtime import Monitor` must decide, and neither torch nor
gymnasium may be importable (else the venv is not a base install and the check proves nothing).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

RULES_DIR = Path(sys.argv[1])
NUMERLA = [str(Path(sys.executable).with_name("numerla"))]


def run(*args: str) -> str:
    proc = subprocess.run([*NUMERLA, *args], capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"FAIL: numerla {' '.join(args)} exited {proc.returncode}\n{proc.stdout}{proc.stderr}")
    return proc.stdout


def midpoint_mode(doc: dict) -> dict[str, float | str]:
    mode: dict[str, float | str] = {}
    for v in doc["mode"]:
        if v["kind"] == "real":
            mode[v["name"]] = float((Fraction(v["lo"]) + Fraction(v["hi"])) / 2)
        else:
            mode[v["name"]] = v["members"][0]
    return mode


def main() -> None:
    for extra_module in ("torch", "gymnasium", "highway_env", "matplotlib", "scipy"):
        if importlib.util.find_spec(extra_module) is not None:
            sys.exit(f"FAIL: {extra_module} is importable: this is not a base install")
    files = sorted(RULES_DIR.glob("*.ssc"))
    if not files:
        sys.exit(f"FAIL: no rule files in {RULES_DIR}")
    run("lint", *map(str, files))
    run("fmt", "--check", *map(str, files))
    for f in files:
        doc = json.loads(run("compile", str(f)))
        mode = midpoint_mode(doc)
        run("explain", str(f), *[a for k, v in mode.items() for a in ("--mode", f"{k}={v}")])
        from runtime import Monitor

        decision = Monitor.from_file(f).decide(mode)
        allowed = sum(int(m.sum()) for m in decision.masks.values()) + len(decision.intervals)
        if decision.source is None or allowed == 0:
            sys.exit(f"FAIL: the Monitor decided nothing for {f} at {mode}: {decision}")
        print(f"base install ok: {f.name}: lint, fmt --check, compile, explain; Monitor: {decision.source} {decision.rule or ''}")


if __name__ == "__main__":
    main()
