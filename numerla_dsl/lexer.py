"""Lexing with recovery, and the names of tokens as a user says them.

The grammar (`grammar.lark`, LALR, built once and cached), the keywords, offsets to lines and
columns, and the SSC001 diagnostics of the lexer; `parser` cuts the tokens into items.
"""

from __future__ import annotations

import bisect
from functools import lru_cache
from importlib import resources
from typing import TYPE_CHECKING

from numerla_dsl import cst, deadline
from numerla_dsl.diagnostics import Diagnostic

if TYPE_CHECKING:  # Lark is imported only on the path of a file with a syntax error (`descent`)
    from lark import Lark, Token

MAX_SYNTAX_ERRORS = 50

TOP_LEVEL_KEYWORDS = {
    "RULESET": "ruleset",
    "MODE": "mode",
    "ACTION": "action",
    "PARAM": "param",
    "LET": "let",
    "ASSUME": "assume",
    "RULE": "rule",
    "OTHERWISE": "otherwise",
    "FALLBACK": "fallback",
    "REQUIRE": "require",
    "FORBID": "forbid",
    # the safety model (numerla_dsl/lower_dynamics.py)
    "DYNAMICS": "dynamics",
    "INIT": "init",
    "HAZARD": "hazard",
    "SAFE": "safe",
    "INVARIANT": "invariant",
}
KEYWORDS = frozenset(
    "ruleset mode action param let assume rule when allow otherwise fallback require real and or "
    "not in true false forbid".split()
) | frozenset("dynamics init hazard safe invariant if then else".split())  # the safety model

_HUMAN = {
    "NAME": "a name",
    "NUMBER": "a number",
    "STRING": "a string",
    "CMP_OP": "a comparison (`<`, `<=`, `>`, `>=`, `==`, `!=`)",
    "ADD_OP": "`+`, `-`",
    "$END": "a new item (`rule`, `let`, `fallback`, ...)",  # a chunk ends where the next item starts
}
# The order in which expected things are listed: nouns first, then keywords and punctuation.
_FIRST = ["NAME", "NUMBER", "STRING", "CMP_OP"]


@lru_cache(maxsize=1)
def _lark() -> "Lark":
    from lark import Lark

    text = resources.files("numerla_dsl").joinpath("grammar.lark").read_text(encoding="utf-8")
    # cache=True keeps the built LALR tables in the temp folder: `numerla lint` starts faster.
    return Lark(text, parser="lalr", lexer="basic", propagate_positions=True, start="start", cache=True)


# ---------------------------------------------------------------------------------------------
# Positions
# ---------------------------------------------------------------------------------------------


class _Lines:
    """Offset -> (line, column) for one text."""

    def __init__(self, text: str):
        self.text = text
        self.starts = [0]
        pos = text.find("\n")
        while pos != -1:
            self.starts.append(pos + 1)
            pos = text.find("\n", pos + 1)

    def at(self, offset: int) -> tuple[int, int]:
        i = bisect.bisect_right(self.starts, offset) - 1
        return i + 1, offset - self.starts[i] + 1

    def span(self, start: int, end: int) -> cst.Span:
        line, col = self.at(start)
        end_line, end_col = self.at(end)
        return cst.Span(line, col, end_line, end_col, start, end)


def _diag(path: str | None, span: cst.Span, message: str, notes: list[str] | None = None) -> Diagnostic:
    end_line, end_col = span.end_line, span.end_column
    if (end_line, end_col) <= (span.line, span.column):
        end_line, end_col = span.line, span.column + 1
    return Diagnostic(
        code="SSC001",
        severity="error",
        message=message,
        path=path,
        line=span.line,
        column=span.column,
        end_line=end_line,
        end_column=end_col,
        notes=notes or [],
    )


# ---------------------------------------------------------------------------------------------
# Lexing with recovery
# ---------------------------------------------------------------------------------------------


def _lex(text: str, lines: _Lines, path: str | None) -> tuple[list["Token"], list[cst.Comment], list[Diagnostic]]:
    from lark import Token
    from lark.exceptions import UnexpectedCharacters

    lark = _lark()
    tokens: list[Token] = []
    comments: list[cst.Comment] = []
    diags: list[Diagnostic] = []
    offset = 0
    while offset <= len(text):
        base_line, base_col = lines.at(offset)
        try:
            for tok in lark.lex(text[offset:] if offset else text, dont_ignore=True):
                kind = tok.type
                if kind.startswith("__IGNORE"):
                    continue
                if offset:  # resumed after a bad character: shift to positions in the whole text
                    tok = Token(
                        kind,
                        tok.value,
                        tok.start_pos + offset,
                        tok.line + base_line - 1,
                        tok.column + (base_col - 1 if tok.line == 1 else 0),
                        tok.end_line + base_line - 1,
                        tok.end_column + (base_col - 1 if tok.end_line == 1 else 0),
                        tok.end_pos + offset,
                    )
                if kind == "SLASH_COMMENT":  # reported once and skipped: the rest of the line is not parsed
                    diags.append(_diag(path, cst.Span(tok.line, tok.column, tok.line, tok.column + 2, tok.start_pos, tok.start_pos + 2),
                                       "`//` does not start a comment", ["comments start with `#`: write `# ...`"]))
                    continue
                if kind == "COMMENT":
                    start, end = tok.start_pos, tok.end_pos
                    own = text[start - tok.column + 1 : start].strip() == ""
                    span = cst.Span(tok.line, tok.column, tok.end_line, tok.end_column, start, end)
                    comments.append(cst.Comment(tok.value.rstrip(), span, own))
                    continue
                tokens.append(tok)
                if not len(tokens) & 1023:
                    deadline.check("the front end (lexing)")
            break
        except UnexpectedCharacters as e:
            bad = offset + e.pos_in_stream
            stop = bad + 1
            char = text[bad]
            if char == '"':
                nl = text.find("\n", bad)
                stop = len(text) if nl == -1 else nl
                message = "unterminated string: a string ends with `\"` on the same line"
            else:
                # One diagnostic for a run of unknown characters, not one per character.
                while stop < len(text) and not text[stop].isspace() and _unknown_at(text, stop):
                    stop += 1
                message = f"unexpected character {_show_chars(text[bad:stop])}"
            diags.append(_diag(path, lines.span(bad, stop), message, _char_notes(text[bad:stop])))
            if len(diags) >= MAX_SYNTAX_ERRORS:
                # Stop here: resuming costs a copy of the rest of the text each time.
                diags.append(_diag(path, lines.span(stop, stop), f"too many syntax errors; stopped after {MAX_SYNTAX_ERRORS}"))
                break
            offset = stop
    return tokens, comments, diags


def _unknown_at(text: str, pos: int) -> bool:
    from lark.exceptions import UnexpectedCharacters

    try:
        next(iter(_lark().lex(text[pos : pos + 64], dont_ignore=True)))
    except UnexpectedCharacters as e:
        return e.pos_in_stream == 0
    except StopIteration:
        return False
    return False


def _show_chars(s: str) -> str:
    if len(s) > 20:
        s = s[:20] + "..."
    if all(c.isprintable() for c in s):
        return f"`{s}`"
    return repr(s)


def _char_notes(s: str) -> list[str]:
    hints = {
        "&": "use `and` for conjunction",
        "|": "use `or` for disjunction",
        "!": "use `not` for negation, `!=` for inequality",
        "'": "strings use double quotes",
        "\x00": "the file looks binary (it contains NUL bytes)",
    }
    for c, hint in hints.items():
        if s.startswith(c):
            return [hint]
    return []


def _describe(tok: Token) -> str:
    if tok.type == "$END":
        return "end of file"
    if tok.value in KEYWORDS and tok.type != "STRING":
        return f"keyword `{tok.value}`"
    if tok.type == "NAME":
        return f"name `{tok.value}`"
    if tok.type == "NUMBER":
        return f"number `{tok.value}`"
    if tok.type == "STRING":
        return f"string {tok.value}"
    return f"`{tok.value}`"


def human_expected(names: set[str] | frozenset[str]) -> list[str]:
    """Terminal names -> what a user would call them, in a stable order."""
    from lark.lexer import PatternStr

    lark = _lark()
    names = set(names)
    if "CMP_OP" in names:
        names.discard("LPAR")  # after a name: a call `f(...)` is possible, but rarely what is meant
    out: list[str] = []
    if {"NAME", "NUMBER", "LPAR"} <= names:
        out.append("a condition" if "NOT" in names else "an expression")
        names -= {"NAME", "NUMBER", "LPAR", "ADD_OP", "NOT", "TRUE", "FALSE"}
    for name in _FIRST:
        if name in names:
            out.append(_HUMAN[name])
    rest: list[str] = []
    for name in sorted(names):
        if name in _FIRST:
            continue
        if name in _HUMAN:
            rest.append(_HUMAN[name])
            continue
        try:
            pattern = lark.get_terminal(name).pattern
        except KeyError:
            rest.append(name)
            continue
        rest.append(f"`{pattern.value}`" if isinstance(pattern, PatternStr) else name)
    return out + sorted(set(rest), key=lambda s: (s.startswith("`"), s))


def _join_or(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " or " + items[-1]

