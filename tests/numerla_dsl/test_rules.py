"""Every rule file shipped under rules/ lints clean (front end and analyses)."""

from __future__ import annotations

from pathlib import Path

import pytest

from numerla_dsl.lint import LintOptions, exit_code, lint_paths

RULES = Path(__file__).resolve().parents[2] / "rules"
FILES = sorted(RULES.rglob("*.ssc"))


def test_every_rule_file_the_docs_name_is_shipped_and_linted_here() -> None:
    import re

    root = RULES.parent
    named = {m for doc in [*root.glob("docs/*.md"), root / "README.md"]
             for m in re.findall(r"rules/[\w/.-]+?\.ssc", doc.read_text(encoding="utf-8"))}
    assert "rules/example.ssc" in named and "rules/crosswalk.ssc" in named
    assert sorted(n for n in named if root / n not in FILES) == []


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_rule_file_lints_clean(path: Path) -> None:
    (result,) = lint_paths([str(path)], LintOptions(timeout=30.0))
    errors = [f"{d.line}:{d.column} {d.code} {d.message}" for d in result.diagnostics if d.severity == "error"]
    assert errors == []
    assert exit_code([result]) == 0


def test_example_file_has_no_diagnostics_at_all() -> None:
    (result,) = lint_paths([str(RULES / "example.ssc")])
    assert result.diagnostics == []
