"""Bounded lint (issue 19, item 4): what lint reads, how long its chains take, and `--timeout`.

* A 130,000-term sum (260 KB) goes through the front end in linear time and memory: the chains of
  the parser are extended in place, not copied at each step (before: 30,000 terms took 97 s and
  3.6 GB, and 130,000 about 70 GB). Measured in a child process (peak RSS from `resource`); the
  bounds here are generous, the figures are in `numerla bench --only lint-cli` (goal: 5 s, 500 MB).
* Reads are bounded by the bytes read, not `st_size`: a device (`/dev/zero`, a `.ssc` symlink to
  it), a FIFO, the empty path and an oversized stdin are refused with SSC000, without blocking.
* `--timeout` bounds the whole analysis, boxes and sample included: 10,000 rules with a 1 s
  time-out end within 5 s of wall time and report SSC107 for what was cut short.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

import pytest

from numerla_dsl import ir as I
from numerla_dsl.frontend import MAX_FILE_BYTES, check, read_source

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "runtime.applications.cli"]

LONG_SUM = """
import json, sys, time
from numerla_dsl.frontend import check
terms = "+".join(["x"] * 130000)
text = "ruleset long\\nmode { x : real [0, 1] }\\naction a : {0, 1}\\nrule r: when " + terms + " < 1 allow *\\notherwise allow a == 0\\nfallback a = 0\\n"
start = time.perf_counter()
ir, diags = check(text, "long.ssc")
seconds = time.perf_counter() - start
# VmHWM, not ru_maxrss: Linux carries ru_maxrss over exec, so a child of a big pytest process
# would report its parent's peak (873 MB once, in a CI run whose own parse peaked near 130 MB)
hwm_kb = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(json.dumps({"seconds": seconds, "rss_mb": hwm_kb / 1024,
                  "bytes": len(text), "coeff": str(ir.rules[0].when.expr.coeffs["x"]) if ir else None,
                  "errors": [d.message for d in diags if d.severity == "error"]}))
"""


def _run(args: list[str], **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600, **kw)


def test_a_130000_term_sum_is_linear_in_time_and_memory() -> None:
    done = _run([sys.executable, "-c", LONG_SUM])
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["errors"] == [] and got["coeff"] == "130000"
    assert got["bytes"] < MAX_FILE_BYTES
    assert got["rss_mb"] < 500, got  # issue 19's bound (measured 130 MB on the fast path); a copy per step needed ~70 GB
    assert got["seconds"] < 300, got  # generous (a shared machine): the figure is in the bench


def test_long_chains_of_and_or_and_products_parse() -> None:
    n = 3000
    conj = " and ".join(f"x > {k / n}" for k in range(n))
    disj = " or ".join(f"x < {k / n}" for k in range(n))
    prod = " * ".join(["2"] * 60)
    text = (f"ruleset chains\nmode {{ x : real [0, 1] }}\naction a : {{0, 1}}\nrule p: when {conj} allow *\n"
            f"rule q: when {disj} allow *\nrule s: when {prod} * x < 1 allow *\notherwise allow a == 0\nfallback a = 0\n")
    ir, diags = check(text, "chains.ssc")
    assert ir is not None, [d.message for d in diags]
    assert len(ir.rules[0].when.args) == n and len(ir.rules[1].when.args) == n
    assert ir.rules[2].when.expr.coeffs["x"] == Fraction(2) ** 60


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_devices_and_fifos_are_refused_without_blocking(tmp_path: Path) -> None:
    link = tmp_path / "zero.ssc"
    link.symlink_to("/dev/zero")
    fifo = tmp_path / "pipe.ssc"
    os.mkfifo(fifo)
    for path, kind in (("/dev/zero", "a device"), (str(link), "a device"), (str(fifo), "a FIFO")):
        text, diags = read_source(path)  # returns at once (the FIFO is opened without blocking)
        assert text is None and diags[0].code == "SSC000" and kind in diags[0].message, (path, diags)
    done = _run([*CLI, "lint", "/dev/zero", str(fifo)])
    assert done.returncode == 2
    assert "/dev/zero:1:1: SSC000 is a device, not a rule file" in done.stdout
    assert "SSC000 is a FIFO (named pipe), not a rule file" in done.stdout


def test_the_empty_path_is_not_the_current_folder(tmp_path: Path) -> None:
    (tmp_path / "bad.ssc").write_text("ruleset\n")  # would be an SSC001 if the folder were linted
    done = subprocess.run([*CLI, "lint", ""], cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "SSC000 the empty path names no file" in done.stdout
    assert "SSC001" not in done.stdout


def test_oversized_files_and_stdin_are_refused(tmp_path: Path) -> None:
    big = tmp_path / "big.ssc"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    text, diags = read_source(big)
    assert text is None and "too large" in diags[0].message
    exact = tmp_path / "exact.ssc"
    exact.write_bytes(b"#" * MAX_FILE_BYTES)  # at the limit: read (then an SSC001: no ruleset)
    assert read_source(exact)[0] is not None
    done = _run([*CLI, "lint", "-"], input="#" * (MAX_FILE_BYTES + 10))
    assert done.returncode == 2 and "SSC000 input too large" in done.stdout


def _slabs_ir(n: int) -> I.RulesetIR:
    """n nested half-spaces over five variables, built from a two-rule file's IR (the front end of
    10,000 rules is not what this test measures)."""
    from numerla_dsl.random_rules import slabs

    ir, diags = check(slabs(2), "slabs.ssc")
    assert ir is not None, diags
    template = ir.rules[0]
    lin = template.when.expr
    rules = [template.model_copy(update={"name": f"r{i}", "when": I.Cmp(
        expr=I.Linear(coeffs=dict(lin.coeffs), const=-Fraction(90 * (i + 1), n + 1)), op="<")}) for i in range(n)]
    return ir.model_copy(update={"rules": rules})


def test_the_timeout_bounds_the_whole_analysis() -> None:
    from numerla_dsl.analysis import run_all
    from numerla_dsl.lint import LintOptions

    ir = _slabs_ir(10000)
    start = time.monotonic()
    found = run_all(ir, LintOptions(timeout=1.0))
    wall = time.monotonic() - start
    assert wall < 5.0, wall
    cut = [d for d in found if d.code == "SSC107"]
    assert cut, [d.code for d in found]
    assert any("rules" in n for d in cut for n in d.notes) or any("rules" in d.message for d in cut)


def test_the_timeout_bounds_the_front_end() -> None:
    # 10,000 rules take seconds in the front end alone (lexer, parser, lowering); `--timeout 1`
    # bounds them too, and what was cut short is SSC107 for the file, never a pass
    from runtime.applications.bench.lint_shapes import slabs

    from numerla_dsl.lint import LintOptions, exit_code, lint_text_result

    text = slabs(10000)
    start = time.monotonic()
    result = lint_text_result(text, "slabs.ssc", LintOptions(timeout=1.0))
    wall = time.monotonic() - start
    assert wall < 5.0, wall
    assert [d.code for d in result.diagnostics] == ["SSC107"], [d.message for d in result.diagnostics]
    assert "ran out in the front end" in result.diagnostics[0].message
    assert exit_code([result]) == 1
    zero = lint_text_result(text, "slabs.ssc", LintOptions(timeout=0.0))  # at once: the first check stops it
    assert [d.code for d in zero.diagnostics] == ["SSC107"]


def test_the_deadline_bounds_the_compiled_function_built_for_the_replays() -> None:
    # the front end and the solver have time, but the compiled function (built on the first
    # witness replay) is past the deadline: SSC107 from the rule that needed the replay on
    from numerla_dsl import deadline
    from numerla_dsl.analysis import ordered_pass
    from numerla_dsl.compiled import Ruleset

    text = ('ruleset t "t"\nmode {\n  x : real [0, 10]\n}\nparam p : real [0, 5]\n'
            "rule fine: when x > 8 allow p >= 1\nrule creep: when x < 6 allow p <= x - 4\n"
            "otherwise allow *\nfallback p = 0\n")
    ir, diags = check(text, "t.ssc")
    assert ir is not None, diags
    with deadline.bounded(time.monotonic() - 1.0):
        with pytest.raises(deadline.DeadlineExceeded):
            Ruleset.from_ir(ir)
        found = ordered_pass.run(ir, 20.0)
    assert [d.code for d in found] == ["SSC107"], [d.message for d in found]
    assert "rule `creep` on" in found[0].message and "compiling the rules" in found[0].message
    assert [d.code for d in ordered_pass.run(ir, 20.0)] == ["SSC104"]  # unbounded: the empty set, replayed
    Ruleset.from_ir(ir)  # and outside `bounded` nothing is cut
