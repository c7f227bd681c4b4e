"""The TextMate grammar (editors/ssc.tmLanguage.json) against the real lexer, on every shipped file.

Each rule file in rules/ and in the test cases is tokenised twice: by the language's own lexer
(Lark, from numerla_dsl/grammar.lark) and by the TextMate grammar (textmate-grammar-python, a
port of vscode-textmate's engine on Oniguruma). Every token of the lexer must get the scope of its
kind: keywords `keyword.*` (or `storage.type` / `constant.language`), names `variable.*` /
`entity.name.*`, numbers `constant.numeric`, strings, comments, operators, punctuation. A keyword
added to the language but not to the TextMate grammar fails here.
"""

from __future__ import annotations

import json
import logging
import os
import re
from importlib import resources
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GRAMMAR = ROOT / "editors" / "ssc.tmLanguage.json"
FILES = sorted((ROOT / "rules").glob("*.ssc")) + [
    p for p in sorted((ROOT / "tests").rglob("*.ssc")) if "SSC001" not in p.parts
]


@pytest.fixture(scope="module")
def textmate(tmp_path_factory):
    pytest.importorskip("textmate_grammar")
    cwd = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("textmate"))  # the package makes a cache folder in the cwd on import
    try:
        from textmate_grammar.parsers.base import LanguageParser
    finally:
        os.chdir(cwd)
    logging.getLogger("textmate_grammar").setLevel(logging.ERROR)
    return LanguageParser(json.loads(GRAMMAR.read_text()))


@pytest.fixture(scope="module")
def lexer():
    from lark import Lark

    text = resources.files("numerla_dsl").joinpath("grammar.lark").read_text(encoding="utf-8")
    return Lark(text, parser="lalr", lexer="basic", start="start")


def expected_scopes(lexer, token_type: str) -> tuple[str, ...]:
    if token_type == "COMMENT":
        return ("comment.",)
    if token_type == "STRING":
        return ("string.",)
    if token_type == "NUMBER":
        return ("constant.numeric.",)
    if token_type == "NAME":
        return ("variable.", "entity.name.", "support.function.")
    pattern = lexer.get_terminal(token_type).pattern
    if pattern.type == "str" and pattern.value.isalpha():
        return ("keyword.", "storage.type.", "constant.language.")
    if re.fullmatch(r"[-+*/^<>=!|&]+", pattern.value) or token_type in ("CMP_OP", "ADD_OP"):
        return ("keyword.operator.",)
    return ("punctuation.",)


def test_the_grammar_is_valid_json_with_every_regex_compiling() -> None:
    onig = pytest.importorskip("onigurumacffi")
    grammar = json.loads(GRAMMAR.read_text())
    assert grammar["scopeName"] == "source.ssc" and "ssc" in grammar["fileTypes"]

    def regexes(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in ("match", "begin", "end") and isinstance(v, str):
                    yield v
                else:
                    yield from regexes(v)
        elif isinstance(node, list):
            for x in node:
                yield from regexes(x)

    found = list(regexes(grammar))
    assert len(found) > 10
    for r in found:
        onig.compile(r)  # raises on an invalid Oniguruma pattern


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_token_of_the_lexer_gets_its_scope(path: Path, textmate, lexer) -> None:
    text = path.read_text()
    element = textmate.parse_string(text)
    assert element is not None
    scopes: dict[tuple[int, int], list[str]] = {}
    for (line, column), token, token_scopes in element.flatten():
        for k in range(len(token)):
            scopes[(line, column + k)] = token_scopes
    for tok in lexer.lex(text, dont_ignore=True):
        if not tok.value.strip():
            continue
        want = expected_scopes(lexer, tok.type)
        for k, ch in enumerate(tok.value.split("\n")[0]):
            if ch.isspace():
                continue
            got = scopes.get((tok.line - 1, tok.column - 1 + k), [])
            assert any(s.startswith(want) for s in got), (
                f"{path.name}:{tok.line}:{tok.column + k}: {tok.type} {tok.value!r} has scopes {got}, expected {want}"
            )
