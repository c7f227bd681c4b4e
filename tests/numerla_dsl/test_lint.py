"""The lint pipeline decides from the options which analyses can report, without loading every check."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from numerla_dsl.codes import ANALYSES
from numerla_dsl.lint import LintOptions, analyses_wanted

ROOT = Path(__file__).resolve().parents[2]


def test_the_analyses_run_only_when_one_of_their_codes_can_be_reported() -> None:
    assert analyses_wanted(LintOptions())
    assert not analyses_wanted(LintOptions(select=("SSC0",)))  # the front end alone
    assert analyses_wanted(LintOptions(select=("SSC103",))) and analyses_wanted(LintOptions(select=("S",)))
    assert not analyses_wanted(LintOptions(select=("SSC109",)))  # verify's, never lint's
    every = tuple(c.code for c in ANALYSES)
    assert not analyses_wanted(LintOptions(ignore=every))
    assert analyses_wanted(LintOptions(ignore=every[1:]))


def test_a_plain_lint_does_not_load_the_registry_of_every_check() -> None:
    code = """
import json, sys
sys.argv = ["numerla", "lint", "rules/crosswalk.ssc"]
from runtime.applications.cli import main
try:
    main()
except SystemExit:
    pass
print(json.dumps(sorted(m for m in sys.modules if m.startswith("numerla_dsl."))), file=sys.stderr)
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    loaded = set(json.loads(proc.stderr.strip().splitlines()[-1]))
    assert "numerla_dsl.analysis.ordered_pass" in loaded  # it did analyse
    assert not {"numerla_dsl.codes", "numerla_dsl.verify.pipeline", "numerla_dsl.target.c"} & loaded
