"""`numerla conform`: the declared crosswalk dynamics against the real env, and a wrong model caught."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from runtime.applications.cli import app
from runtime.applications.conform import conform

FIXTURE = Path(__file__).resolve().parents[2] / "numerla_dsl" / "verify" / "crosswalk_v1.ssc"
runner = CliRunner()


def test_the_crosswalk_model_explains_every_observed_transition() -> None:
    report = conform(str(FIXTURE), "numerla/Crosswalk-v0", 600, seeds=range(3))
    assert report.transitions == 600 and report.episodes >= 6
    assert set(report.per_policy) == {"random", "full-throttle"}
    assert report.violations == []


def test_a_model_with_the_wrong_brake_is_caught_at_the_step_that_broke_it(tmp_path: Path) -> None:
    wrong = tmp_path / "wrong.ssc"
    text = FIXTURE.read_text()
    assert "else 8 * throttle" in text
    wrong.write_text(text.replace("else 8 * throttle", "else 6 * throttle"))
    report = conform(str(wrong), "numerla/Crosswalk-v0", 300, seeds=[0], policies=["random"])
    assert report.violations
    v = report.violations[0]
    assert "v_car" in v.unexplained and v.action["throttle"] < 0
    assert v.policy == "random" and v.seed == 0 and v.step >= 0


def test_cli_json_and_exit_codes(tmp_path: Path) -> None:
    out = tmp_path / "conform.json"
    r = runner.invoke(app, ["conform", str(FIXTURE), "--steps", "150", "--seeds", "4", "--format", "json", "-o", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert doc["transitions"] == 150 and doc["violations"] == []
    assert runner.invoke(app, ["conform", str(FIXTURE), "--policy", "sideways"]).exit_code == 2
    bare = tmp_path / "bare.ssc"
    bare.write_text("ruleset b\nmode { x : real [0, 1] }\naction a : {0}\nfallback a = 0\n")
    assert runner.invoke(app, ["conform", str(bare), "--steps", "5"]).exit_code == 2
