"""The `numerla lint / fmt / explain / compile` commands: formats, exit codes, bad input."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
from typer.testing import CliRunner

from runtime.applications.cli import app

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "rules" / "example.ssc"
CASES = Path(__file__).parent / "cases"
runner = CliRunner()


def lint(*args: str):
    return runner.invoke(app, ["lint", *args], catch_exceptions=False)


def test_lint_clean_file_exit_0() -> None:
    r = lint(str(EXAMPLE))
    assert r.exit_code == 0, r.output
    assert "All checks passed (1 file)." in r.output


def test_lint_errors_exit_1_text_has_caret() -> None:
    r = lint(str(CASES / "SSC002" / "typo_mode_var.ssc"))
    assert r.exit_code == 1
    lines = r.output.splitlines()
    assert lines[0].endswith("typo_mode_var.ssc:11:17: SSC002 undefined name `dd`")
    assert lines[1] == " 11 | rule near: when dd < 10 allow throttle <= 0"
    assert lines[2] == "    |                 ^^"
    assert "did you mean `d`?" in lines[3]


def test_lint_json_shape() -> None:
    r = lint("--format", "json", str(CASES / "SSC004" / "division.ssc"), str(EXAMPLE))
    assert r.exit_code == 1
    doc = json.loads(r.output)
    assert set(doc) == {"files", "summary"}
    assert doc["summary"] == {"files": 2, "errors": 3, "warnings": 0}
    first = doc["files"][0]
    assert set(first) == {"path", "diagnostics", "notes"}
    d = first["diagnostics"][0]
    assert set(d) == {"code", "severity", "message", "line", "column", "end_line", "end_column", "rule", "notes", "counterexample"}
    assert (d["code"], d["line"], d["column"], d["rule"], d["counterexample"]) == ("SSC004", 11, 14, "r", None)
    assert doc["files"][1]["diagnostics"] == []


def test_lint_sarif() -> None:
    r = lint("--format", "sarif", str(CASES / "SSC006" / "unknown_member.ssc"))
    doc = json.loads(r.output)
    assert doc["version"] == "2.1.0" and len(doc["runs"]) == 1
    run = doc["runs"][0]
    assert run["tool"]["driver"]["name"] == "numerla"
    assert [rule["id"] for rule in run["tool"]["driver"]["rules"]] == ["SSC006"]
    res = run["results"][0]
    assert res["ruleId"] == "SSC006" and res["level"] == "error" and res["ruleIndex"] == 0
    region = res["locations"][0]["physicalLocation"]["region"]
    assert region == {"startLine": 11, "startColumn": 23, "endLine": 11, "endColumn": 27}


def test_lint_github() -> None:
    r = lint("--format", "github", str(CASES / "SSC006" / "unknown_member.ssc"))
    first = r.output.splitlines()[0]
    assert first.startswith("::error file=")
    assert ",line=11,col=23,endLine=11,endColumn=27,title=SSC006::`gren` is not a member of `light`%0Adid you mean" in first


def test_lint_folder_and_explain_code(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.ssc").write_text(EXAMPLE.read_text())
    (tmp_path / "b.ssc").write_text(EXAMPLE.read_text())
    (tmp_path / "notes.txt").write_text("not a rule file")
    r = lint("--format", "json", str(tmp_path))
    assert r.exit_code == 0
    assert sorted(Path(f["path"]).name for f in json.loads(r.output)["files"]) == ["a.ssc", "b.ssc"]
    r = lint("--explain", "SSC004")
    assert r.exit_code == 0 and "SSC004" in r.output and "linear" in r.output
    assert lint("--explain", "SSC999").exit_code == 2


def test_lint_usage_errors_exit_2(tmp_path: Path) -> None:
    assert lint().exit_code == 2
    assert lint("--format", "xml", str(EXAMPLE)).exit_code == 2
    assert lint(str(tmp_path)).exit_code == 2  # a folder with no .ssc


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[Path, int]]:
    binary = tmp_path / "binary.ssc"
    binary.write_bytes(b"ruleset x\n\x00\x01\x02\xff")
    latin = tmp_path / "latin1.ssc"
    latin.write_bytes("ruleset x \"caf\xe9\"\n".encode("latin-1"))
    empty = tmp_path / "empty.ssc"
    empty.write_text("")
    big = tmp_path / "big.ssc"
    big.write_bytes(b"# padding\n" * 1_000_000)  # 10 MB
    deep = tmp_path / "deep.ssc"
    deep.write_text(EXAMPLE.read_text() + "assume " + "(" * 20000 + "d_car > 1" + ")" * 20000 + "\n")
    return {
        "missing": (tmp_path / "missing.ssc", 2),
        "binary": (binary, 2),
        "non-utf8": (latin, 2),
        "empty": (empty, 1),
        "10 MB": (big, 2),
        "deep parentheses": (deep, 1),
    }


@pytest.mark.parametrize("fmt", ["text", "json", "sarif", "github"])
def test_bad_input_gives_a_diagnostic_never_a_traceback(tmp_path: Path, fmt: str) -> None:
    for name, (path, code) in _bad_inputs(tmp_path).items():
        r = runner.invoke(app, ["lint", "--format", fmt, str(path)])
        assert r.exception is None or isinstance(r.exception, SystemExit), (name, r.exception)
        assert r.exit_code == code, (name, r.output)
        assert "Traceback" not in r.output
        if fmt == "json":
            d = json.loads(r.output)["files"][0]["diagnostics"][0]
            assert d["line"] >= 1 and d["column"] >= 1


def test_bad_input_positions(tmp_path: Path) -> None:
    inputs = _bad_inputs(tmp_path)
    r = lint("--format", "json", str(inputs["non-utf8"][0]))
    d = json.loads(r.output)["files"][0]["diagnostics"][0]
    assert (d["code"], d["line"], d["column"]) == ("SSC000", 1, 15) and "0xe9" in d["message"]
    r = lint("--format", "json", str(inputs["binary"][0]))
    d = json.loads(r.output)["files"][0]["diagnostics"][0]
    assert (d["code"], d["line"], d["column"]) == ("SSC000", 2, 1) and "NUL" in d["message"]
    r = lint("--format", "json", str(inputs["deep parentheses"][0]))
    d = json.loads(r.output)["files"][0]["diagnostics"][0]
    assert d["code"] == "SSC001" and "nested too deeply" in d["message"]


def test_fmt_check_and_write(tmp_path: Path) -> None:
    f = tmp_path / "x.ssc"
    unformatted = EXAMPLE.read_text().replace("param target_speed", "param   target_speed")
    f.write_text(unformatted)
    r = runner.invoke(app, ["fmt", "--check", str(f)])
    assert r.exit_code == 1 and "would reformat" in r.output
    assert f.read_text() == unformatted  # --check writes nothing
    r = runner.invoke(app, ["fmt", str(f)])
    assert r.exit_code == 0
    assert runner.invoke(app, ["fmt", "--check", str(f)]).exit_code == 0
    assert [p.name for p in tmp_path.iterdir()] == ["x.ssc"]  # no temp file left behind
    broken = tmp_path / "broken.ssc"
    broken.write_text("ruleset x\nrule r: when allow *\n")
    r = runner.invoke(app, ["fmt", str(broken)])
    assert r.exit_code == 2 and broken.read_text() == "ruleset x\nrule r: when allow *\n"


def test_explain_text_and_json() -> None:
    args = ["explain", str(EXAMPLE), "--mode", "d_car=45", "--mode", "v_car=6", "--mode", "d_ped=3",
            "--mode", "v_ped=1", "--mode", "light=red"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "rule far (line 19) does not apply: `to_crossing > 30` is false" in r.output
    assert "rule walk (line 23) does not apply: `light == green` is false" in r.output
    assert "decided by rule slow_near" in r.output
    assert "throttle in {0, -0.25, -0.5, -1}" in r.output
    doc = json.loads(runner.invoke(app, args + ["--format", "json"]).output)
    assert doc["rule"] == "slow_near" and doc["source"] == "rule"
    assert [f["rule"] for f in doc["failed"]] == ["far", "walk"]
    assert doc["allowed"]["throttle"] == [0.0, -0.25, -0.5, -1.0]
    assert doc["allowed"]["target_speed"]["hi"] == 15


def test_explain_out_of_space_and_usage_errors() -> None:
    r = runner.invoke(app, ["explain", str(EXAMPLE), "--mode", "d_car=500", "--mode", "v_car=6", "--mode", "d_ped=3",
                            "--mode", "v_ped=1", "--mode", "light=red"])
    assert r.exit_code == 0 and "the fallback applies" in r.output and "d_car" in r.output
    r = runner.invoke(app, ["explain", str(EXAMPLE), "--mode", "dcar=3"])
    assert r.exit_code == 2 and "did you mean `d_car`?" in r.output
    r = runner.invoke(app, ["explain", str(EXAMPLE), "--mode", "d_car=fast"])
    assert r.exit_code == 2


def test_compile_round_trips_through_the_json(tmp_path: Path) -> None:
    from numerla_dsl import load
    from numerla_dsl.compiled import Ruleset

    out = tmp_path / "out.json"
    r = runner.invoke(app, ["compile", str(EXAMPLE), "-o", str(out)])
    assert r.exit_code == 0
    again = Ruleset.from_json(out.read_text())
    original = load(EXAMPLE)
    assert again.ir == original.ir
    mode = {"d_car": 45.0, "v_car": 6.0, "d_ped": 3.0, "v_ped": 1.0, "light": "green"}
    assert again.decide(mode).rule == original.decide(mode).rule == "walk"
    assert runner.invoke(app, ["compile", str(CASES / "SSC004" / "division.ssc")]).exit_code == 1


def test_compile_carries_the_safety_model_and_the_schema_describes_it(tmp_path: Path) -> None:
    import json

    import jsonschema

    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.dynamics_ir import SafetyModel
    from numerla_dsl.frontend import check_with_safety
    from numerla_dsl.schema import SCHEMA_PATH

    shipped = EXAMPLE.parents[0] / "crosswalk.ssc"
    out = tmp_path / "out.json"
    assert runner.invoke(app, ["compile", str(shipped), "-o", str(out)]).exit_code == 0
    doc = json.loads(out.read_text())
    jsonschema.validate(doc, json.loads(SCHEMA_PATH.read_text()))
    ruleset, model, _ = check_with_safety(shipped.read_text(), str(shipped))
    assert SafetyModel.model_validate_json(json.dumps(doc["safety_model"])) == model
    assert Ruleset.from_json(out.read_text()).ir == ruleset
    doc["safety_model"]["dynamics"]["hold"] = "often"
    with pytest.raises(ValueError):
        Ruleset.from_json(json.dumps(doc))
    # a file without a model prints no `safety_model` key
    assert "safety_model" not in json.loads(runner.invoke(app, ["compile", str(EXAMPLE)]).output)


def test_parallel_lint_gives_the_serial_results() -> None:
    from numerla_dsl.lint import LintOptions, lint_paths

    files = [str(EXAMPLE), str(CASES / "SSC004" / "division.ssc"), str(CASES / "SSC006" / "unknown_member.ssc")]
    serial = lint_paths(files, LintOptions(jobs=1))
    parallel = lint_paths(files, LintOptions(jobs=2))
    assert [(r.path, r.diagnostics, r.notes) for r in parallel] == [(r.path, r.diagnostics, r.notes) for r in serial]


def test_analyses_skipped_note_and_strict(tmp_path: Path) -> None:
    r = lint(str(CASES / "SSC004" / "division.ssc"))
    assert "note: the analyses (SSC101-SSC108) were skipped because of the front-end errors above" in r.output
    shadowed = tmp_path / "shadowed.ssc"
    shadowed.write_text(EXAMPLE.read_text().replace(
        "otherwise allow", "rule again:\n  when to_crossing > 40\n  allow *\n\notherwise allow"))
    r = lint("--format", "json", str(shadowed))
    codes = [d["code"] for d in json.loads(r.output)["files"][0]["diagnostics"]]
    assert "SSC102" in codes and r.exit_code == 0  # a warning only
    assert lint("--strict", str(shadowed)).exit_code == 1


def test_counterexample_reproduce_line_replays_with_explain(tmp_path: Path) -> None:
    import shlex

    gap = tmp_path / "gap.ssc"
    gap.write_text(EXAMPLE.read_text().replace("otherwise allow throttle not in {1.0}", ""))
    r = lint(str(gap))
    assert r.exit_code == 1 and "SSC101" in r.output
    line = next(x for x in r.output.splitlines() if x.strip().startswith("reproduce: "))
    argv = shlex.split(line.split("reproduce: ", 1)[1])
    assert argv[:2] == ["numerla", "explain"]
    replay = runner.invoke(app, argv[1:])
    assert replay.exit_code == 0
    assert "the fallback applies: no rule matches" in replay.output


def test_an_internal_bug_is_exit_2_without_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    import numerla_dsl.render

    def broken(results, fmt):
        raise KeyError("boom")

    monkeypatch.setattr(numerla_dsl.render, "render", broken)
    r = runner.invoke(app, ["lint", str(EXAMPLE)])
    assert r.exit_code == 2 and "internal error: KeyError" in r.output
    assert "Traceback" not in r.output and not isinstance(r.exception, KeyError)


# ---------------------------------------------------------------- safe writes (issue 19)

def _unformatted() -> str:
    return EXAMPLE.read_text().replace("param target_speed", "param   target_speed")


def test_fmt_writes_a_symlinks_target_and_keeps_the_link(tmp_path: Path) -> None:
    real = tmp_path / "real.ssc"
    real.write_text(_unformatted())
    link = tmp_path / "link.ssc"
    link.symlink_to(real.name)
    r = runner.invoke(app, ["fmt", str(link)])
    assert r.exit_code == 0, r.output
    assert link.is_symlink() and "symlink" in r.output and str(real) in r.output
    assert runner.invoke(app, ["fmt", "--check", str(real)]).exit_code == 0


def test_fmt_keeps_hard_links(tmp_path: Path) -> None:
    a, b = tmp_path / "a.ssc", tmp_path / "b.ssc"
    a.write_text(_unformatted())
    os.link(a, b)
    assert runner.invoke(app, ["fmt", str(a)]).exit_code == 0
    assert a.stat().st_ino == b.stat().st_ino and b.read_text() == a.read_text() != _unformatted()


def test_fmt_leaves_a_read_only_file_and_goes_on_with_a_summary(tmp_path: Path) -> None:
    locked, other = tmp_path / "a_locked.ssc", tmp_path / "b_other.ssc"
    for f in (locked, other):
        f.write_text(_unformatted())
    os.chmod(locked, 0o444)
    r = runner.invoke(app, ["fmt", str(tmp_path)])
    assert r.exit_code == 2
    assert f"{locked}: not written" in r.output and "read-only" in r.output
    assert locked.read_text() == _unformatted() and stat.S_IMODE(locked.stat().st_mode) == 0o444
    assert f"reformatted {other}" in r.output and other.read_text() != _unformatted()
    assert "1 file reformatted, 0 left unchanged, 1 could not be written" in r.output
    assert "internal error" not in r.output


@pytest.mark.skipif(os.geteuid() == 0, reason="root may create files in a read-only folder")
def test_fmt_in_a_read_only_folder_is_a_diagnostic(tmp_path: Path) -> None:
    d = tmp_path / "ro"
    d.mkdir()
    (d / "a.ssc").write_text(_unformatted())
    os.chmod(d, 0o555)
    try:
        r = runner.invoke(app, ["fmt", str(d)])
    finally:
        os.chmod(d, 0o755)
    assert r.exit_code == 2 and "not written" in r.output and "could not be written" in r.output
    assert "internal error" not in r.output


def test_fmt_on_a_full_disk_goes_on_and_prints_the_summary(tmp_path: Path) -> None:
    """A real write failure: the file-size limit (RLIMIT_FSIZE, EFBIG) stands in for a full disk."""
    import resource
    import signal
    import subprocess
    import sys

    big, small = tmp_path / "a_big.ssc", tmp_path / "b_small.ssc"
    big.write_text(_unformatted() + "".join(f"# comment {i} {'x' * 60}\n" for i in range(200)))
    small.write_text("ruleset s\nmode { x : real [0, 1] }\naction a : {0, 1}\nfallback a = 0\nrule r: when x > 0.5   allow a == 1\n")
    limit = small.stat().st_size + 4096

    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    before = big.read_text()
    p = subprocess.run([sys.executable, "-m", "runtime.cli", "fmt", str(tmp_path)], capture_output=True, text=True,
                       preexec_fn=limited, cwd=ROOT, timeout=120)
    assert p.returncode == 2, p.stderr
    assert f"{big}: not written" in p.stderr and "Traceback" not in p.stderr and "internal error" not in p.stderr
    assert big.read_text() == before
    assert f"reformatted {small}" in p.stdout
    assert "1 file reformatted, 0 left unchanged, 1 could not be written" in p.stderr
    assert sorted(f.name for f in tmp_path.iterdir()) == ["a_big.ssc", "b_small.ssc"]


def test_compile_output_refuses_a_fifo_and_a_device(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    targets = [fifo]
    if os.geteuid() == 0:
        node = tmp_path / "null"
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a clone of /dev/null
        targets.append(node)
    for target in targets:
        r = runner.invoke(app, ["compile", str(EXAMPLE), "-o", str(target)])
        assert r.exit_code == 2 and "not a regular file" in r.output, r.output
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    if os.geteuid() == 0:
        assert stat.S_ISCHR(targets[1].stat().st_mode)
    r = runner.invoke(app, ["compile", str(EXAMPLE), "--target", "c", "-o", str(fifo)])
    assert r.exit_code == 2 and "Traceback" not in r.output


# ---------------------------------------------------------------- smaller defects (issue 19)

def _strict(text: str):
    def refuse(token: str) -> None:
        raise ValueError(f"not strict JSON: {token}")

    return json.loads(text, parse_constant=refuse)


SMALL = """ruleset small
mode {
  x : real [0, 10]
  c : {a, b}
}
action p : real [0, 15]
fallback p = 0
rule r1: when x > 1 allow p <= x
otherwise allow p <= 1
"""


def test_explain_json_is_strict_for_nan_and_inf(tmp_path: Path) -> None:
    f = tmp_path / "s.ssc"
    f.write_text(SMALL)
    for raw, kind in (("nan", "nan"), ("inf", "inf"), ("-inf", "-inf")):
        r = runner.invoke(app, ["explain", str(f), "--mode", f"x={raw}", "--mode", "c=a", "--format", "json"])
        assert r.exit_code == 0, r.output
        doc = _strict(r.stdout)
        assert doc["mode"]["x"] is None and doc["nonfinite"] == {"mode.x": kind}
        assert doc["source"] == "fallback"


def test_explain_a_unicode_digit_member_is_out_of_space_not_an_internal_error(tmp_path: Path) -> None:
    f = tmp_path / "s.ssc"
    f.write_text(SMALL)
    r = runner.invoke(app, ["explain", str(f), "--mode", "x=3", "--mode", "c=²"])
    assert r.exit_code == 0 and "internal error" not in r.output
    assert "not a member" in r.output


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "0"])
def test_lint_timeout_must_be_finite_and_positive(value: str) -> None:
    r = runner.invoke(app, ["lint", "--timeout", value, str(EXAMPLE)])
    assert r.exit_code == 2 and "--timeout must be a positive, finite number" in r.output
    assert "internal error" not in r.output


def test_sarif_uris_are_uris(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = tmp_path / "my rules#1"
    d.mkdir()
    (d / "bad 100%.ssc").write_text("ruleset x\nmode { y : real [0, 1] }\naction a : {0, 1}\nfallback a = 0\nrule r: when z > 0 allow a == 1\n")
    monkeypatch.chdir(tmp_path)
    rel = json.loads(runner.invoke(app, ["lint", "--format", "sarif", "my rules#1/bad 100%.ssc"]).stdout)
    absolute = json.loads(runner.invoke(app, ["lint", "--format", "sarif", str(d / "bad 100%.ssc")]).stdout)
    (uri,) = {loc["physicalLocation"]["artifactLocation"]["uri"] for r in rel["runs"][0]["results"] for loc in r["locations"]}
    assert uri == "my%20rules%231/bad%20100%25.ssc"
    (auri,) = {loc["physicalLocation"]["artifactLocation"]["uri"] for r in absolute["runs"][0]["results"] for loc in r["locations"]}
    from urllib.parse import unquote, urlparse

    parsed = urlparse(auri)
    assert parsed.scheme == "file" and unquote(parsed.path) == str(d / "bad 100%.ssc")


def test_lint_json_keeps_the_notes_of_an_unreplayable_gap(tmp_path: Path) -> None:
    f = tmp_path / "gap.ssc"
    f.write_text("""ruleset gap
mode { x : real [0, 1] }
action a : {0, 1}
fallback a = 0
rule low: when x <= 0.1 allow *
rule high: when x > 0.1000000000000000001 allow *
""")
    doc = _strict(runner.invoke(app, ["lint", "--format", "json", str(f)]).stdout)
    (gap,) = [d for d in doc["files"][0]["diagnostics"] if d["code"] == "SSC101"]
    assert gap["notes"] and "exact" in gap["notes"][0]
    assert "exact" in gap["counterexample"]  # the rational witness, since no float shows it


def test_a_requirement_over_no_control_says_so(tmp_path: Path) -> None:
    f = tmp_path / "r3.ssc"
    f.write_text(SMALL + "require r3: false\n")
    r = runner.invoke(app, ["lint", str(f)])
    assert r.exit_code == 1
    assert "allows ," not in r.output
    assert "`false` names no control and is false there, whatever the action" in r.output
