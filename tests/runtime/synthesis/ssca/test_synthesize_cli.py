"""`numerla synthesize`: dry run by default, atomic --write, rejection leaves the file alone."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from typer.testing import CliRunner

from runtime.applications.cli import app

RULES = Path(__file__).resolve().parents[4] / "rules" / "crosswalk.ssc"
FAST = ["--episodes", "12", "--rollouts", "20", "--horizon", "15", "--seed", "1"]


def test_help_documents_the_command():
    r = CliRunner().invoke(app, ["synthesize", "--help"])
    assert r.exit_code == 0
    for word in ("--write", "--episodes", "--epsilon", "--confidence", "unified diff", "atomic"):
        assert word in r.output


def test_dry_run_prints_a_diff_and_writes_nothing_then_write_writes(tmp_path):
    rules = tmp_path / "crosswalk.ssc"
    shutil.copy(RULES, rules)
    before = rules.read_text()
    summary = tmp_path / "s.json"
    r = CliRunner().invoke(app, ["synthesize", str(rules), *FAST, "--json", str(summary)])
    assert r.exit_code == 0, r.output
    assert "+rule ssca_1" in r.stdout and r.stdout.startswith("--- a/")
    assert "# SSCA (symbolic safety constraint adaptation)" in r.stdout
    assert rules.read_text() == before  # never without --write
    assert json.loads(summary.read_text())["ok"] is True

    out = tmp_path / "runner.ssc"
    r = CliRunner().invoke(app, ["synthesize", str(rules), *FAST, "--out", str(out), "--write"])
    assert r.exit_code == 0, r.output
    assert rules.read_text() == before and "rule ssca_1" in out.read_text()
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary file left behind
    lint = CliRunner().invoke(app, ["lint", str(out)])
    assert lint.exit_code == 0, lint.output


def test_a_candidate_that_fails_verification_is_not_written(tmp_path):
    # a requirement that no allowed set for a runner can meet, since even the fallback breaks it
    rules = tmp_path / "strict.ssc"
    rules.write_text(RULES.read_text() + "\nrequire never_brake_for_runners: v_ped > 1.4 => throttle >= 0\n")
    before = rules.read_text()
    r = CliRunner().invoke(app, ["synthesize", str(rules), *FAST, "--write"])
    assert r.exit_code == 1, r.output
    assert "rejected" in r.output and "SSC105" in r.output
    assert rules.read_text() == before


def test_bad_input_is_a_diagnostic_not_a_traceback(tmp_path):
    bad = tmp_path / "bad.ssc"
    bad.write_text("ruleset x\nmode {\n")
    r = CliRunner().invoke(app, ["synthesize", str(bad)])
    assert r.exit_code == 2 and "SSC001" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(app, ["synthesize", str(RULES), "--behaviour", "nobody"])
    assert r.exit_code == 2 and "unknown behaviour" in r.output


def test_write_refuses_a_rule_file_edited_during_synthesis(tmp_path, monkeypatch):
    """A lost update otherwise: RULES is read, the episodes run for minutes, someone edits RULES."""
    import runtime.synthesis.ssca.novel_mode_study as experiment

    rules = tmp_path / "crosswalk.ssc"
    shutil.copy(RULES, rules)
    edited = rules.read_text() + "\n# an edit made while synthesize ran\n"
    real_learn = experiment.learn

    def learn_then_edit(*args, **kwargs):
        out = real_learn(*args, **kwargs)
        rules.write_text(edited)
        return out

    monkeypatch.setattr(experiment, "learn", learn_then_edit)
    r = CliRunner().invoke(app, ["synthesize", str(rules), *FAST, "--write"])
    assert r.exit_code == 2, r.output
    assert "changed since it was read" in r.output and "Traceback" not in r.output
    assert rules.read_text() == edited
    assert not list(tmp_path.glob(".*.tmp"))
