"""Golden tests: the rendered diagnostics of every bad file under cases/<CODE>/.

Each `cases/<CODE>/<name>.ssc` has its expected text rendering next to it in `<name>.expected`.
Regenerate after an intended message change with `NUMERLA_UPDATE_GOLDEN=1 pytest tests/numerla_dsl/test_golden.py`
and review the diff.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from numerla_dsl.codes import CODES
from numerla_dsl.lint import lint_text_result
from numerla_dsl.render import render_json, render_text

CASES = Path(__file__).parent / "cases"
FRONT_END_CODES = sorted(c for c in CODES if "SSC001" <= c <= "SSC009")  # the rule language's front end
FILES = sorted(CASES.glob("SSC00*/*.ssc"))
UPDATE = os.environ.get("NUMERLA_UPDATE_GOLDEN") == "1"


def _render(path: Path) -> tuple[str, list]:
    rel = path.relative_to(CASES).as_posix()
    result = lint_text_result(path.read_text(encoding="utf-8"), rel)
    return render_text([result]), result.diagnostics


def test_every_front_end_code_has_golden_cases() -> None:
    # the codes come from the registry, so a new front-end code without cases fails here
    assert sorted(p.name for p in CASES.glob("SSC00*") if p.is_dir()) == FRONT_END_CODES
    few = [code for code in FRONT_END_CODES if len(list((CASES / code).glob("*.ssc"))) < 2]
    assert few == [], f"fewer than two bad files for {few}"


@pytest.mark.parametrize("path", FILES, ids=[p.relative_to(CASES).as_posix() for p in FILES])
def test_golden(path: Path) -> None:
    text, diagnostics = _render(path)
    code = path.parent.name
    assert code in {d.code for d in diagnostics}, f"{path.name} does not raise {code}"
    for d in diagnostics:
        assert d.line >= 1 and d.column >= 1 and (d.end_line, d.end_column) > (d.line, d.column)
    expected = path.with_suffix(".expected")
    if UPDATE or not expected.exists():
        expected.write_text(text, encoding="utf-8")
        if not UPDATE:
            pytest.fail(f"wrote the missing golden file {expected.name}; review and commit it")
    assert text == expected.read_text(encoding="utf-8")


def test_every_front_end_error_is_an_error_with_exit_1() -> None:
    import json

    for path in FILES:
        result = lint_text_result(path.read_text(encoding="utf-8"), path.name)
        doc = json.loads(render_json([result]))
        assert doc["summary"]["errors"] >= 1
        assert all(d["severity"] == "error" for d in doc["files"][0]["diagnostics"])
