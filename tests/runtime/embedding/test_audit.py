"""The JSONL audit log and `numerla replay`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

import numerla_dsl
from runtime import Monitor
from runtime.embedding.audit import AuditLog
from runtime.embedding.replay import replay
from runtime.applications.cli import app

RULES = """
ruleset audited
mode {
  d : real [0, 100]
  light : {red, green}
}
action throttle : {1.0, 0.0, -1.0}
param speed : real [0, 10]

rule walk: when light == green and d < 30
  allow throttle == -1.0, speed <= 2
rule near: when d < 10
  allow throttle != 1.0
otherwise allow *
fallback throttle = -1.0, speed = 0
"""

MODES = [
    {"d": 50.0, "light": "red"},
    {"d": 20.0, "light": "green"},
    {"d": 5.0, "light": "red"},
    {"d": float("nan"), "light": "red"},
    {"d": 25.0, "light": "red"},
]


def write_rules(tmp_path: Path, text: str = RULES, name: str = "rules.ssc") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def record(tmp_path: Path) -> Path:
    log = tmp_path / "audit.jsonl"
    m = Monitor(numerla_dsl.parse(RULES), audit=log)
    for mode in MODES:
        m.filter(mode, 0)
    m.decide(MODES[1])
    m.close()
    return log


def test_events_are_flushed_as_they_happen(tmp_path: Path) -> None:
    log = tmp_path / "audit.jsonl"
    m = Monitor(numerla_dsl.parse(RULES), audit=log)
    for i, mode in enumerate(MODES, start=1):
        m.filter(mode, 0)
        lines = log.read_text().splitlines()  # read while the log is still open
        assert len(lines) == i
    event = json.loads(lines[1])
    assert event["event"] == "filter" and event["rule"] == "walk" and event["source"] == "rule"
    assert event["mode"] == {"d": 20.0, "light": "green"}
    assert event["proposed"] == {"throttle": 1.0} and event["applied"] == {"throttle": -1.0}
    assert event["intervened"] is True
    assert event["allowed"] == {"throttle": [-1.0], "speed": {"lo": 0.0, "hi": 2.0, "lo_open": False, "hi_open": False}}
    nan_event = json.loads(lines[3])
    assert nan_event["source"] == "fallback" and nan_event["reason_code"] == "nan"
    assert nan_event["mode"]["d"] is None and nan_event["nonfinite"] == {"mode.d": "nan"}  # strict JSON


def test_log_is_append_only(tmp_path: Path) -> None:
    log = record(tmp_path)
    before = log.read_text()
    with AuditLog(log) as again:
        m = Monitor(numerla_dsl.parse(RULES), audit=again)
        m.filter(MODES[0], 1)
    after = log.read_text()
    assert after.startswith(before) and len(after.splitlines()) == len(before.splitlines()) + 1


def test_replay_against_the_same_rules_agrees(tmp_path: Path) -> None:
    log = record(tmp_path)
    report = replay(log, numerla_dsl.parse(RULES))
    assert report.compared == 6 and report.disagreements == [] and report.errors == []
    assert report.exit_code == 0


def test_replay_finds_a_planted_disagreement(tmp_path: Path) -> None:
    log = record(tmp_path)
    changed = RULES.replace("d < 30", "d < 15")  # the pedestrian rule now starts later
    report = replay(log, numerla_dsl.parse(changed))
    assert report.exit_code == 1
    lines = sorted({d.line for d in report.disagreements})
    assert lines == [2, 6]  # the two logged events at d = 20 on green
    d = report.disagreements[0]
    assert (d.logged_rule, d.new_rule, d.new_source) == ("walk", None, "otherwise")
    assert d.what == "deciding rule" and d.applied == {"throttle": -1.0} and d.applied_still_allowed is True


def test_replay_finds_a_changed_allowed_set(tmp_path: Path) -> None:
    log = record(tmp_path)
    changed = RULES.replace("speed <= 2", "speed <= 3")
    report = replay(log, numerla_dsl.parse(changed))
    assert [d.what for d in report.disagreements] == ["allowed set of speed"] * 2


def test_replay_bad_lines_are_diagnosed_with_their_number(tmp_path: Path) -> None:
    log = record(tmp_path)
    with open(log, "a") as fh:
        fh.write("{not json\n\n[1, 2]\n")
        fh.write(json.dumps({"event": "filter", "mode": {"d": 1}, "source": "rule"}) + "\n")
    report = replay(log, numerla_dsl.parse(RULES))
    assert [e.line for e in report.errors] == [7, 9, 10]
    assert "not JSON" in report.errors[0].message and "allowed" in report.errors[2].message
    assert report.exit_code == 2


def test_cli_exit_codes(tmp_path: Path) -> None:
    runner = CliRunner()
    log = record(tmp_path)
    rules = write_rules(tmp_path)
    changed = write_rules(tmp_path, RULES.replace("d < 30", "d < 15"), "changed.ssc")

    result = runner.invoke(app, ["replay", str(log), str(rules)])
    assert result.exit_code == 0, result.output
    assert "0 disagreement(s)" in result.output

    result = runner.invoke(app, ["replay", str(log), str(changed)])
    assert result.exit_code == 1
    assert "2 disagreement(s)" in result.output and "walk" in result.output

    result = runner.invoke(app, ["replay", str(log), str(changed), "--format", "json"])
    assert result.exit_code == 1
    assert len(json.loads(result.stdout)["disagreements"]) == 2


@pytest.mark.parametrize(
    "case",
    ["missing_log", "missing_rules", "broken_rules", "bad_line", "binary_log", "bad_format"],
)
def test_cli_bad_input_exits_2_without_a_traceback(tmp_path: Path, case: str) -> None:
    runner = CliRunner()
    log = record(tmp_path)
    rules = write_rules(tmp_path)
    args = [str(log), str(rules)]
    if case == "missing_log":
        args[0] = str(tmp_path / "nope.jsonl")
    elif case == "missing_rules":
        args[1] = str(tmp_path / "nope.ssc")
    elif case == "broken_rules":
        args[1] = str(write_rules(tmp_path, "ruleset x\nmode {\n", "broken.ssc"))
    elif case == "bad_line":
        with open(log, "a") as fh:
            fh.write("garbage\n")
    elif case == "binary_log":
        log.write_bytes(b"\xff\xfe\x00garbage\n")
    else:
        args += ["--format", "xml"]
    result = runner.invoke(app, ["replay", *args])
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert "Traceback" not in result.output
    if case == "bad_line":
        assert ":7: error:" in result.output
    if case == "broken_rules":
        assert "broken.ssc:" in result.output and "SSC001" in result.output


def _strict_json(line: str) -> dict:
    def refuse(token: str) -> None:
        raise ValueError(f"not strict JSON: {token}")

    return json.loads(line, parse_constant=refuse)


def test_the_log_is_strict_json_with_null_and_a_reason_for_nan(tmp_path: Path) -> None:
    log = record(tmp_path)
    events = [_strict_json(line) for line in log.read_text().splitlines()]
    nan_event = events[3]
    assert nan_event["mode"]["d"] is None and nan_event["nonfinite"] == {"mode.d": "nan"}
    assert nan_event["reason_code"] == "nan"
    report = replay(log, numerla_dsl.parse(RULES))  # the NaN is put back: the same fallback
    assert report.exit_code == 0 and report.compared == len(MODES) + 1


def test_replay_refuses_a_log_of_another_ruleset_unless_forced(tmp_path: Path) -> None:
    log = record(tmp_path)
    other = RULES.replace("ruleset audited", "ruleset other")
    from runtime.embedding.replay import ReplayMismatch

    with pytest.raises(ReplayMismatch, match="written by ruleset 'audited', not 'other'"):
        replay(log, numerla_dsl.parse(other))
    renamed = RULES.replace("  d : real", "  dist : real").replace(" d < ", " dist < ")
    with pytest.raises(ReplayMismatch, match="not in the rule file: d"):
        replay(log, numerla_dsl.parse(renamed))
    assert replay(log, numerla_dsl.parse(other), force=True).compared == len(MODES) + 1
    path = write_rules(tmp_path, other, "other.ssc")
    r = CliRunner().invoke(app, ["replay", str(log), str(path)])
    assert r.exit_code == 2 and "written by ruleset 'audited'" in r.output and "--force" in r.output
    r = CliRunner().invoke(app, ["replay", str(log), str(path), "--force"])
    assert r.exit_code in (0, 1) and "decision(s) compared" in r.output


def test_a_clamped_value_is_logged_with_its_note(tmp_path: Path) -> None:
    log = tmp_path / "audit.jsonl"
    m = Monitor(numerla_dsl.parse(RULES), audit=log, clamp=("d",))
    m.filter({"d": 250.0, "light": "red"}, 0)
    m.close()
    (event,) = [_strict_json(line) for line in log.read_text().splitlines()]
    assert event["clamped"] == ["clamped d 250 -> 100"] and event["mode"]["d"] == 100.0  # as decided


def test_a_crashed_writers_partial_line_costs_only_that_line(tmp_path: Path) -> None:
    log = record(tmp_path)
    good = len(log.read_text().splitlines())
    with open(log, "a", encoding="utf-8") as fh:
        fh.write('{"v": 1, "event": "filt')  # the writer was SIGKILLed mid-line
    m = Monitor(numerla_dsl.parse(RULES), audit=log)
    m.filter(MODES[0], 0)
    m.close()
    report = replay(log, numerla_dsl.parse(RULES))
    assert [e.line for e in report.errors] == [good + 1]  # the partial line, and only it
    assert report.compared == good + 1  # every whole event, the new run's first one included


def test_replay_json_is_strict_with_null_and_a_reason(tmp_path: Path) -> None:
    log = record(tmp_path)
    # another fallback: the NaN step (a fallback either way) now disagrees, and its mode is printed
    changed = write_rules(tmp_path, RULES.replace("fallback throttle = -1.0", "fallback throttle = 0.0"), "changed.ssc")
    result = runner_invoke(["replay", str(log), str(changed), "--format", "json"])
    doc = _strict_json(result.stdout)
    assert result.exit_code == 1
    (row,) = [i for i, d in enumerate(doc["disagreements"]) if d["mode"]["d"] is None]
    assert doc["nonfinite"][f"disagreements.{row}.mode.d"] == "nan"


def runner_invoke(args: list[str]):
    return CliRunner().invoke(app, args)
