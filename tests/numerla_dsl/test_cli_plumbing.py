"""ruff's plumbing in `numerla lint` / `numerla fmt`: stdin, --fix / --diff, config files, codes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from runtime.applications.cli import app
from tests.numerla_dsl.test_fixes import GAP_AND_VACUOUS

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "rules" / "example.ssc"
runner = CliRunner()


def invoke(*args: str, input: str | None = None):
    return runner.invoke(app, list(args), input=input, catch_exceptions=False)


def test_lint_reads_stdin_and_names_it() -> None:
    r = invoke("lint", "-", "--stdin-filename", "mine.ssc", input=GAP_AND_VACUOUS)
    assert r.exit_code == 1
    assert "mine.ssc:12:1: SSC103" in r.output and "SSC101" in r.output


def test_fmt_reads_stdin_writes_stdout() -> None:
    messy = EXAMPLE.read_text().replace("param target_speed", "param   target_speed")
    r = invoke("fmt", "-", input=messy)
    assert r.exit_code == 0 and r.stdout == EXAMPLE.read_text()
    assert invoke("fmt", "-", "--check", input=messy).exit_code == 1
    assert invoke("fmt", "-", "--check", input=EXAMPLE.read_text()).exit_code == 0
    d = invoke("fmt", "-", "--diff", input=messy)
    assert d.exit_code == 1 and "-param   target_speed" in d.stdout and "+param target_speed" in d.stdout


def test_fmt_diff_writes_nothing(tmp_path: Path) -> None:
    f = tmp_path / "x.ssc"
    f.write_text(EXAMPLE.read_text().replace("param target_speed", "param   target_speed"))
    before = f.read_text()
    r = invoke("fmt", "--diff", str(f))
    assert r.exit_code == 1 and f"--- a/{f}" in r.stdout
    assert f.read_text() == before


def test_lint_diff_shows_fixes_and_fix_writes_them_atomically(tmp_path: Path) -> None:
    f = tmp_path / "g.ssc"
    f.write_text(GAP_AND_VACUOUS)
    d = invoke("lint", "--diff", str(f))
    assert d.exit_code == 1
    assert "-rule never:" in d.stdout and "+otherwise allow a == -1" in d.stdout
    assert f.read_text() == GAP_AND_VACUOUS
    r = invoke("lint", "--fix", str(f))
    assert r.exit_code == 0, r.output
    assert "fixed: delete the vacuous rule `never`" in r.output
    assert "rule never" not in f.read_text() and "otherwise allow a == -1" in f.read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["g.ssc"]  # no temporary file left
    assert invoke("lint", "--diff", str(f)).exit_code == 0  # nothing left to fix


def test_lint_fix_on_stdin_prints_the_fixed_text() -> None:
    r = runner.invoke(app, ["lint", "--fix", "-"], input=GAP_AND_VACUOUS, catch_exceptions=False)
    assert "otherwise allow a == -1" in r.stdout and "rule never" not in r.stdout
    assert r.exit_code == 0


def test_select_ignore_options_and_bad_codes() -> None:
    r = invoke("lint", "-", "--select", "SSC103", input=GAP_AND_VACUOUS)
    assert r.exit_code == 0 and "SSC101" not in r.output and "SSC103" in r.output
    r = invoke("lint", "-", "--ignore", "SSC101,SSC103", input=GAP_AND_VACUOUS)
    assert r.exit_code == 0 and "All checks passed" in r.output
    assert invoke("lint", "-", "--select", "E501", input=GAP_AND_VACUOUS).exit_code == 2


@pytest.mark.parametrize("kind", ["pyproject", "numerla"])
def test_config_file_sets_defaults_and_the_command_line_wins(tmp_path: Path, kind: str) -> None:
    (tmp_path / "g.ssc").write_text(GAP_AND_VACUOUS)
    body = 'ignore = ["SSC101"]\nstrict = true\n'
    if kind == "pyproject":
        (tmp_path / "pyproject.toml").write_text("[project]\nname = 'x'\n\n[tool.numerla]\n" + body)
    else:
        (tmp_path / "numerla.toml").write_text(body)
    sub = tmp_path / "deeper"
    sub.mkdir()
    cwd = os.getcwd()
    os.chdir(sub)  # the file is found from the current folder upwards
    try:
        r = invoke("lint", str(tmp_path / "g.ssc"))
        assert "SSC101" not in r.output and r.exit_code == 1  # strict: the SSC103 warning fails
        assert invoke("lint", "--no-strict", str(tmp_path / "g.ssc")).exit_code == 0
    finally:
        os.chdir(cwd)


def test_a_bad_config_is_a_usage_error_naming_file_and_key(tmp_path: Path) -> None:
    cfg = tmp_path / "numerla.toml"
    cfg.write_text("line-width = 'wide'\n")
    r = invoke("fmt", "--config", str(cfg), str(EXAMPLE))
    assert r.exit_code == 2 and "`line-width` must be an integer" in r.output and str(cfg) in r.output
    cfg.write_text("[broken\n")
    assert invoke("lint", "--config", str(cfg), str(EXAMPLE)).exit_code == 2
