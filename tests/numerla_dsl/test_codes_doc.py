"""docs/language.md's table of codes is the registry (`numerla_dsl.codes.CODES`), so it cannot drift.

The table between the markers is generated from the registry: code, severity, title and the stage
that reports it. Regenerate after adding or retitling a code with
`NUMERLA_UPDATE_DOCS=1 pytest tests/numerla_dsl/test_codes_doc.py` and review the diff.
"""

from __future__ import annotations

import os
from pathlib import Path

from numerla_dsl.codes import CODES

DOC = Path(__file__).resolve().parents[2] / "docs" / "language.md"
BEGIN = "<!-- codes: generated from numerla_dsl/codes.py by tests/numerla_dsl/test_codes_doc.py -->"
END = "<!-- end of codes -->"

# Which stage reports a code, by number range; a code outside every range fails the test, so a new
# family of codes gets its stage written down here.
STAGES = [
    (0, 9, "front end (`lint`, every command)"),
    (20, 24, "safety model, front end (`verify`)"),
    (30, 30, "suppressions (`# noqa`)"),
    (40, 42, "code generation (`compile --target`)"),
    (101, 108, "analyses (`lint`)"),
    (109, 109, "safety proof (`verify`)"),
    (110, 110, "analyses (`lint`)"),
    (111, 117, "safety proof (`verify`)"),
    (140, 141, "analyses (`lint`, float exactness, no solver)"),
]


def _stage(code: str) -> str:
    n = int(code[3:])
    for lo, hi, stage in STAGES:
        if lo <= n <= hi:
            return stage
    raise AssertionError(f"{code} is in no stage of STAGES: add its range")


def table() -> str:
    rows = ["| code | severity | finds | reported by |", "|---|---|---|---|"]
    for code in sorted(CODES):
        c = CODES[code]
        title = c.title.replace("|", r"\|")
        rows.append(f"| {c.code} | {c.severity} | {title} | {_stage(c.code)} |")
    return "\n".join(rows)


def test_the_table_of_codes_in_the_docs_is_the_registry() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert BEGIN in text and END in text, f"{DOC}: the markers of the generated table are missing"
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    expected = f"{head}{BEGIN}\n{table()}\n{END}{tail}"
    if os.environ.get("NUMERLA_UPDATE_DOCS") == "1":
        DOC.write_text(expected, encoding="utf-8")
    assert text == expected, "docs/language.md's codes table is stale: NUMERLA_UPDATE_DOCS=1 pytest " + __file__


def test_every_code_has_a_doc_for_lint_explain() -> None:
    assert [c for c, entry in CODES.items() if len(entry.doc.strip()) < 80] == []


def _defining_modules() -> dict[str, str]:
    """code -> the module whose top level holds its `Code` (the registry only gathers them)."""
    import sys

    import numerla_dsl.codes  # noqa: F401 - imports every module that defines a code

    out: dict[str, str] = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("numerla_dsl.") and name != "numerla_dsl.codes":
            for value in vars(module).values():
                if any(value is c for c in CODES.values()):
                    assert out.setdefault(value.code, name) == name, f"{value.code} is defined twice"
    return out


# The front ends report their codes from many places; their docs sit beside those stages, in one
# module each, and some stage module reports each of them.
FRONT_END_DOCS = {
    "numerla_dsl.lower.language_codes": ("numerla_dsl/lexer.py", "numerla_dsl/lower"),
    "numerla_dsl.safety_codes": ("numerla_dsl/lower_dynamics.py",),
}


def test_each_code_is_documented_beside_the_check_that_reports_it() -> None:
    root = DOC.parents[1]
    where = _defining_modules()
    assert sorted(where) == sorted(CODES)  # none lives in the registry itself
    registry = (root / "numerla_dsl" / "codes.py").read_text(encoding="utf-8")
    assert "What it finds" not in registry
    for code, module in where.items():
        if module in FRONT_END_DOCS:
            stages = [p for s in FRONT_END_DOCS[module] for p in ((root / s).rglob("*.py") if (root / s).is_dir() else [root / s])]
            assert any(f'"{code}"' in p.read_text(encoding="utf-8") for p in stages), f"no front-end stage reports {code}"
            continue
        # the module that holds the Code reports with it: its name is used beyond its definition
        source = (root / (module.replace(".", "/") + ".py")).read_text(encoding="utf-8")
        (var,) = [n for n, v in vars(__import__(module, fromlist=["_"])).items() if v is CODES[code]]
        assert source.count(var) >= 2, f"{module} defines {code} as {var} but never reports it"


def test_the_registry_refuses_a_code_defined_twice() -> None:
    import pytest

    from numerla_dsl.codes import _registry
    from numerla_dsl.diagnostics import Code

    twin = Code("SSC103", "error", "another check with the vacuous rule's number", "x" * 80)
    with pytest.raises(ValueError, match="defined twice: SSC103"):
        _registry((CODES["SSC103"],), (twin,))
