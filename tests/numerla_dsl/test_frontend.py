"""`numerla_dsl.parse` / `load` / `frontend.check`: one exception type with every diagnostic."""

from __future__ import annotations

from pathlib import Path

import pytest

import numerla_dsl
from numerla_dsl.diagnostics import RulesetError
from numerla_dsl.frontend import check, decode_source, read_source

EXAMPLE = Path(__file__).resolve().parents[2] / "rules" / "example.ssc"


def test_load_and_parse_give_the_same_compiled_function() -> None:
    a = numerla_dsl.load(EXAMPLE)
    b = numerla_dsl.parse(EXAMPLE.read_text())
    assert a.ir.model_dump(exclude={"source_path"}) == b.ir.model_dump(exclude={"source_path"})
    assert a.ir.source_path == str(EXAMPLE)
    mode = {"d_car": 100.0, "v_car": 3.0, "d_ped": -1.0, "v_ped": -1.0, "light": "unseen"}
    assert a.decide(mode).rule == "far"


def test_parse_raises_with_every_diagnostic_sorted() -> None:
    text = EXAMPLE.read_text().replace("to_crossing > 30", "to_crossng > 30").replace("v_car >= 5", "v_car / d_car >= 5")
    with pytest.raises(RulesetError) as info:
        numerla_dsl.parse(text, "x.ssc")
    assert [d.code for d in info.value.diagnostics] == ["SSC002", "SSC004"]
    assert str(info.value).startswith("x.ssc:20:8: SSC002 undefined name `to_crossng` (and 1 more)")


def test_load_of_unreadable_files_raises(tmp_path: Path) -> None:
    with pytest.raises(RulesetError) as info:
        numerla_dsl.load(tmp_path / "nope.ssc")
    assert info.value.diagnostics[0].code == "SSC000"
    with pytest.raises(RulesetError):
        numerla_dsl.load(tmp_path)


def test_check_never_raises_on_odd_text() -> None:
    for text in ["", "\x00", "\ufeffruleset x", "ruleset x\r\nmode { a : real [0, 1] }\r\n", "é" * 1000, "(" * 10**5]:
        result, diags = check(text)
        assert result is None and diags


def test_decode_source_positions() -> None:
    text, diags = decode_source("ruleset x\nlet y = 1 # é\n".encode("utf-8"), "f")
    assert text is not None and not diags
    text, diags = decode_source(b"ruleset x\nlet \xc3y = 1\n", "f")
    assert text is None and (diags[0].line, diags[0].column) == (2, 5)
    _, diags = read_source(Path("/definitely/not/here.ssc"))
    assert diags[0].message == "no such file"
