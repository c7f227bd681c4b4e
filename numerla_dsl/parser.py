"""Text -> CST (`numerla_dsl.cst`), with SSC001 syntax errors and recovery.

How recovery works: the whole file is lexed once (an unknown character is reported and skipped,
then lexing resumes), the token stream is cut at every top-level keyword (`ruleset`, `mode`,
`action`, `param`, `let`, `assume`, `rule`, `otherwise`, `fallback`, `require`; no expression can
contain one), and each piece is parsed on its own by Lark's LALR parser with `start: item`. So a
file reports one syntax error per broken item, and the items that parse are still checked by the
front end. Nesting deeper than `MAX_DEPTH` is an SSC001 as well, which bounds every recursion
downstream (lowering, the compiled function, the Z3 translation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from typing import TYPE_CHECKING

from numerla_dsl import cst, deadline
from numerla_dsl.cst_builder import MAX_DEPTH, _CstBuilder, _tok_span, _TooDeep
from numerla_dsl.descent import parse_clean
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.lexer import (
    KEYWORDS,
    MAX_SYNTAX_ERRORS,
    TOP_LEVEL_KEYWORDS,
    _describe,
    _diag,
    _join_or,
    _lark,
    _lex,
    _Lines,
    human_expected,
)

if TYPE_CHECKING:  # Lark is imported only on the path of a file with a syntax error
    from lark import Lark, Token

GRAMMAR_VERSION = "2"


@dataclass
class ParseResult:
    module: cst.Module
    diagnostics: list[Diagnostic] = field(default_factory=list)
    # Names declared by items that failed to parse: the front end does not report them as
    # undefined, which would only repeat the syntax error.
    broken_names: set[str] = field(default_factory=set)
    broken_items: set[str] = field(default_factory=set)  # keywords of the items that failed


# ---------------------------------------------------------------------------------------------
# Parsing items
# ---------------------------------------------------------------------------------------------



def _too_deep(chunk: list[Token]) -> Token | None:
    """The first bracket past MAX_DEPTH, found before parsing (cheap, and a clear position)."""
    depth = 0
    for tok in chunk:
        if tok.type in ("LPAR", "LBRACE", "LSQB"):
            depth += 1
            if depth > MAX_DEPTH:
                return tok
        elif tok.type in ("RPAR", "RBRACE", "RSQB"):
            depth -= 1
    return None


def _exact_expected(lark: Lark, prefix: list[Token]) -> set[str]:
    """The terminals that can really follow `prefix` (LALR's own error set merges states)."""
    from lark.exceptions import UnexpectedInput

    ip = lark.parse_interactive()
    try:
        for tok in prefix:
            ip.feed_token(tok)
        return set(ip.accepts())
    except UnexpectedInput:
        return set()



def _chunks(tokens: list[Token]) -> list[list[Token]]:
    chunks: list[list[Token]] = []
    for tok in tokens:
        if tok.type in TOP_LEVEL_KEYWORDS or not chunks:
            chunks.append([tok])
        else:
            chunks[-1].append(tok)
    return chunks


def parse_module(text: str, path: str | None = None) -> ParseResult:
    """Parse a whole rule file. Never raises on bad input: problems become SSC001 diagnostics.

    A file without syntax errors takes the fast path (`descent`); any other takes Lark's, which
    gives the SSC001 diagnostics and the recovery (the same CST for the items that parse). The
    collector is paused meanwhile (`gc_pause`: the growing CST made a 10,000-rule parse 2 s, not 0.7)."""
    from numerla_dsl.gc_pause import paused

    with paused():
        module = parse_clean(text)
        if module is not None:
            return ParseResult(module)
        return parse_with_lark(text, path)


def parse_with_lark(text: str, path: str | None = None) -> ParseResult:
    """`parse_module` on Lark's path, whatever the file (the reference the fast path is tested against)."""
    lines = _Lines(text)
    tokens, comments, diags = _lex(text, lines, path)
    # (a `//` is skipped like a comment: it explains no parse error)
    lex_errors = [lines.starts[d.line - 1] + d.column - 1 for d in diags if not d.message.startswith("`//`")]
    module = cst.Module(comments=comments)
    end_span = lines.span(len(text), len(text))
    if not tokens:
        if not diags:
            diags.append(
                _diag(path, cst.Span(1, 1, 1, 1, 0, 0), "empty rule file: expected `ruleset NAME`",
                      ["a rule file starts with `ruleset NAME [\"description\"]`"])
            )
        return ParseResult(module, diags)
    chunks = _chunks(tokens)
    if tokens[0].type != "RULESET":
        first = tokens[0]
        diags.append(
            _diag(path, _tok_span(first), f"unexpected {_describe(first)}; expected `ruleset`",
                  ["a rule file starts with `ruleset NAME [\"description\"]` (after any comments)"])
        )
        if first.type not in TOP_LEVEL_KEYWORDS:
            chunks = chunks[1:]  # the junk before the first item is already reported
    builder = _CstBuilder(text, lines)
    lark = _lark()
    result = ParseResult(module, diags)
    swallow = False
    for i, chunk in enumerate(chunks):
        deadline.check("the front end (parsing)")
        if len(diags) >= MAX_SYNTAX_ERRORS:
            diags.append(_diag(path, _tok_span(chunk[0]), f"too many syntax errors; stopped after {MAX_SYNTAX_ERRORS}"))
            break
        following = chunks[i + 1][0] if i + 1 < len(chunks) else None
        if swallow:
            # The previous item ended where this keyword was used as a name (`rule mode: ...`):
            # what follows is the rest of that item, already reported.
            swallow = False
            result.broken_names |= _declared_names(chunk)
            continue
        before = len(diags)
        item, swallow = _parse_chunk(lark, builder, chunk, following, end_span, path, diags)
        if item is not None:
            module.items.append(item)
        elif len(diags) > before:
            if chunk[0].type == "MODE":
                # Keep the variables that parse on their own: only the broken one is unknown, and
                # its enumeration members are not reported as undefined at every use.
                kept, broken = _recover_mode(lark, builder, chunk)
                if kept is not None:
                    module.items.append(kept)
                result.broken_names |= broken
                continue
            result.broken_names |= _declared_names(chunk)
            result.broken_items.add(str(chunk[0].value))
            stop = following.start_pos if following is not None else len(text)
            if any(chunk[0].start_pos <= pos < stop for pos in lex_errors):
                del diags[before:]  # the skipped character explains this one; do not repeat it
    return result


def _recover_mode(lark: Lark, builder: "_CstBuilder", chunk: list[Token]) -> tuple[cst.ModeDecl | None, set[str]]:
    """A broken `mode { ... }`: each `NAME : ...` parsed on its own. Returns the block with the
    variables that parse, and the names (variables and members) of those that do not."""
    from lark import Token

    starts = [i for i in range(len(chunk) - 1) if chunk[i].type == "NAME" and chunk[i + 1].type == "COLON"]
    if not starts:
        return None, _declared_names(chunk)
    head = chunk[0]
    lbrace = Token("LBRACE", "{", head.end_pos, head.end_line, head.end_column, head.end_line, head.end_column, head.end_pos)
    last = chunk[-1]
    rbrace = Token("RBRACE", "}", last.end_pos, last.end_line, last.end_column, last.end_line, last.end_column, last.end_pos)
    kept: list[cst.ModeVarDecl] = []
    broken: set[str] = set()
    for a, b in zip(starts, starts[1:] + [len(chunk)]):
        part = [t for t in chunk[a:b] if t.type != "RBRACE" or t is not chunk[-1]]
        item = _complete_item(lark, builder, [head, lbrace, *part, rbrace])
        if isinstance(item, cst.ModeDecl) and len(item.vars) == 1:
            kept.append(item.vars[0])
        else:
            broken |= {str(t) for t in part if t.type == "NAME"}
    if not kept:
        return None, broken
    span = _tok_span(head).cover(_tok_span(last))
    return cst.ModeDecl(kept, span), broken


def _declared_names(chunk: list[Token]) -> set[str]:
    head = chunk[0].type
    if head == "MODE":
        return {
            str(a) for a, b in zip(chunk, chunk[1:]) if a.type == "NAME" and b.type == "COLON"
        }
    if head in ("ACTION", "PARAM", "LET") and len(chunk) > 1 and chunk[1].type == "NAME":
        return {str(chunk[1])}
    return set()


def _parse_chunk(
    lark: Lark,
    builder: "_CstBuilder",
    chunk: list[Token],
    following: Token | None,
    end_span: cst.Span,
    path: str | None,
    diags: list[Diagnostic],
) -> tuple[cst.Item | None, bool]:
    """The item, or None after reporting; and whether it broke on a keyword used as a name."""
    from lark.exceptions import UnexpectedInput, UnexpectedToken

    head = chunk[0]
    too_deep = _too_deep(chunk)
    if too_deep is not None:
        diags.append(
            _diag(path, _tok_span(too_deep), f"expression nested too deeply (more than {MAX_DEPTH} levels)",
                  ["split it with `let` or remove redundant parentheses"])
        )
        return None, False
    ip = lark.parse_interactive()
    fed = 0
    try:
        for tok in chunk:
            ip.feed_token(tok)
            fed += 1
        tree = ip.feed_eof(chunk[-1])
    except UnexpectedToken as e:
        tok = e.token
        at_end = tok.type == "$END"
        expected = human_expected(_exact_expected(lark, chunk[:fed]) or set(e.expected))
        if at_end:
            shown = following
            span = _tok_span(following) if following is not None else end_span
            what = _describe(following) if following is not None else "end of file"
        else:
            shown = tok
            span = _tok_span(tok)
            what = _describe(tok)
        message = f"unexpected {what}"
        if expected:
            message += f"; expected {_join_or(expected)}"
        notes: list[str] = []
        keyword_as_name = False
        previous = chunk[fed - 1] if fed else None
        if (
            shown is not None
            and shown.value in KEYWORDS
            and "NAME" in e.expected
            and "NUMBER" not in e.expected
            and previous is not None
            and previous.end_line == shown.line
        ):
            notes.append(f"`{shown.value}` is a reserved keyword and cannot be used as a name")
            keyword_as_name = at_end
        if at_end and head.type in TOP_LEVEL_KEYWORDS:
            notes.append(f"the `{head.value}` item that starts at line {head.line} is incomplete")
        if shown is not None and shown.type == "NAME" and "CMP_OP" in e.expected and shown.value in {"is", "equals"}:
            notes.append("write `==` for equality")
        if shown is not None and shown.value == "," and previous is not None and previous.type == "STAR":
            notes.append("`allow *` allows everything; it cannot be combined with constraints")
        if shown is not None and shown.type in ("NAME", "ELSE", "IF") and shown.value in _FOREIGN:
            notes.append(_FOREIGN[shown.value])
        if previous is not None and previous.value == "^":
            notes.append("the exponent is a whole number from 0 to 8, written as a number: `x^2`")
        if shown is not None and shown.value == "=" and "CMP_OP" in e.expected:
            notes.append("write `==` to compare; `=` only appears in `let` and `fallback`")
        diags.append(_diag(path, span, message, notes))
        if not at_end and fed and not keyword_as_name:
            # A stray token after a complete item (`... allow *  bogus`, `const X = 1`): keep the
            # item, so that its names stay declared and nothing else is reported because of it.
            item = _complete_item(lark, builder, chunk[:fed])
            if item is not None:
                return item, False
        return None, keyword_as_name
    except UnexpectedInput as e:  # pragma: no cover - the basic lexer already ran
        diags.append(_diag(path, _tok_span(head), f"syntax error: {e}"))
        return None, False
    try:
        return builder.build(tree), False
    except _TooDeep as e:
        diags.append(
            _diag(path, e.span, f"expression nested too deeply (more than {MAX_DEPTH} levels)",
                  ["split it with `let` or remove redundant parentheses"])
        )
        return None, False


# Words from other languages that start no item here, with what to write instead.
_FOREIGN = {
    "elif": "there is no `elif`: rules are tried in order, so write the next case as another `rule NAME: when ...`",
    "elsif": "there is no `elsif`: rules are tried in order, so write the next case as another `rule NAME: when ...`",
    "else": "there is no `else`: write `otherwise allow ...` after the last rule",
    "if": "a rule is written `rule NAME: when CONDITION allow ...`",
    "const": "a named value is written `let NAME = ...`",
    "var": "a mode variable is declared inside `mode { NAME : real [LO, HI] }`",
    "define": "a named value is written `let NAME = ...`",
}


def _complete_item(lark: Lark, builder: "_CstBuilder", tokens: list[Token]) -> cst.Item | None:
    """The item `tokens` form on their own, or None if they do not form a whole one."""
    from lark.exceptions import UnexpectedInput

    ip = lark.parse_interactive()
    try:
        for tok in tokens:
            ip.feed_token(tok)
        return builder.build(ip.feed_eof(tokens[-1]))
    except (UnexpectedInput, _TooDeep):
        return None
