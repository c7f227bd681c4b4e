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

import dataclasses
from dataclasses import dataclass, field

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedInput, UnexpectedToken

from numerla_dsl import cst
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

GRAMMAR_VERSION = "2"
MAX_DEPTH = 100  # nesting levels (parentheses, `not`, signs, operators) in one expression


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


class _TooDeep(Exception):
    def __init__(self, span: cst.Span):
        self.span = span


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
    """Parse a whole rule file. Never raises on bad input: problems become SSC001 diagnostics."""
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


def _tok_span(tok: Token) -> cst.Span:
    return cst.Span(tok.line, tok.column, tok.end_line, tok.end_column, tok.start_pos, tok.end_pos)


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
    head = chunk[0]
    too_deep = _too_deep(chunk)
    if too_deep is not None:
        diags.append(
            _diag(path, _tok_span(too_deep), f"expression nested too deeply (more than {MAX_DEPTH} levels)",
                  ["split it with `let` or remove redundant parentheses"])
        )
        return None, False
    key = tuple(t.type for t in chunk)
    program = _TEMPLATES.get(key)
    if program is not None:  # this item's token types parsed before: replay that parse
        try:
            return builder.run(program, chunk), False
        except _TooDeep as e:
            diags.append(
                _diag(path, e.span, f"expression nested too deeply (more than {MAX_DEPTH} levels)",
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
    if len(chunk) <= _TEMPLATE_MAX_TOKENS and len(_TEMPLATES) < _TEMPLATE_MAX_ITEMS:
        program = _template(tree, chunk)
        if program is not None:
            _TEMPLATES[key] = program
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
    ip = lark.parse_interactive()
    try:
        for tok in tokens:
            ip.feed_token(tok)
        return builder.build(ip.feed_eof(tokens[-1]))
    except (UnexpectedInput, _TooDeep):
        return None


# ---------------------------------------------------------------------------------------------
# Parse templates: an LALR parse depends on the token types alone
# ---------------------------------------------------------------------------------------------

# A generated table repeats a few item shapes thousands of times (`rule rK: when A <= x < B and ...`),
# and Lark's LALR parse of an item (about 60 % of the front end's time) depends only on the sequence
# of its token types. So the first parse of each sequence is recorded as a post-order program over
# the item's token indices (`_template`), and a later item with the same types replays it
# (`_CstBuilder.run`): the same tree, built from its own tokens and positions, with no parser
# step. A differential test checks that replayed and parsed CSTs are equal.
_TEMPLATE_MAX_TOKENS = 4096  # longer items are rare and parse once anyway
_TEMPLATE_MAX_ITEMS = 8192
_TEMPLATES: dict[tuple[str, ...], tuple] = {}


@dataclass(slots=True)
class _Meta:
    """The positions `_CstBuilder` reads from a Lark tree node's meta."""

    line: int
    column: int
    end_line: int
    end_column: int
    start_pos: int
    end_pos: int


def _template(tree: Tree, chunk: list[Token]) -> tuple | None:
    """The tree as a post-order program: ("t", k) pushes token k of the item, ("n",) a None
    placeholder, (rule, arity, first, last) reduces `arity` results by `rule` with the positions of
    tokens first..last. None when some piece is not one of the item's tokens (not replayable)."""
    index = {id(t): k for k, t in enumerate(chunk)}
    first = {}
    last = {}
    for k, t in enumerate(chunk):
        first.setdefault(t.start_pos, k)
        last[t.end_pos] = k
    program: list[tuple] = []
    stack: list[tuple[object, bool]] = [(tree, False)]
    while stack:
        node, done = stack.pop()
        if node is None:
            program.append(("n",))
        elif not isinstance(node, Tree):
            k = index.get(id(node))
            if k is None:
                return None
            program.append(("t", k))
        elif not done:
            stack.append((node, True))
            stack.extend((child, False) for child in reversed(node.children))
        else:
            m = node.meta
            if getattr(m, "empty", True):
                return None
            a, b = first.get(m.start_pos), last.get(m.end_pos)
            if a is None or b is None:
                return None
            program.append((str(node.data), len(node.children), a, b))
    return tuple(program)


# ---------------------------------------------------------------------------------------------
# Lark tree -> CST (non-recursive, so deep input cannot overflow the Python stack)
# ---------------------------------------------------------------------------------------------


class _CstBuilder:
    """Builds the CST bottom-up with an explicit stack: each rule `name` of the grammar has a
    method `name(meta, children)` (cheaper than Lark's Transformer, and no recursion)."""

    def __init__(self, text: str, lines: _Lines):
        self.text = text
        self.lines = lines
        self.depth: dict[int, tuple[object, int]] = {}

    def build(self, tree: Tree) -> cst.Item:
        self.depth.clear()
        results: list[object] = []
        stack: list[tuple[object, bool]] = [(tree, False)]
        while stack:
            node, done = stack.pop()
            if not isinstance(node, Tree):
                results.append(node)
            elif not done:
                stack.append((node, True))
                stack.extend((child, False) for child in reversed(node.children))
            else:
                n = len(node.children)
                args = results[len(results) - n :] if n else []
                del results[len(results) - n :]
                results.append(getattr(self, str(node.data))(node.meta, args))
        return results[0]  # type: ignore[return-value]

    def run(self, program: tuple, chunk: list[Token]) -> cst.Item:
        """`build` of the tree that `program` (`_template`) records, over this item's tokens."""
        self.depth.clear()
        results: list[object] = []
        for step in program:
            kind = step[0]
            if kind == "t":
                results.append(chunk[step[1]])
            elif kind == "n":
                results.append(None)
            else:
                _, n, a, b = step
                args = results[len(results) - n :] if n else []
                del results[len(results) - n :]
                ta, tb = chunk[a], chunk[b]
                meta = _Meta(ta.line, ta.column, tb.end_line, tb.end_column, ta.start_pos, tb.end_pos)
                results.append(getattr(self, kind)(meta, args))
        return results[0]  # type: ignore[return-value]

    def start(self, meta, ch):
        return ch[0]

    @staticmethod
    def _span(meta) -> cst.Span:
        return cst.Span(meta.line, meta.column, meta.end_line, meta.end_column, meta.start_pos, meta.end_pos)

    def _depth(self, node) -> int:
        entry = self.depth.get(id(node))
        return entry[1] if entry is not None and entry[0] is node else 0

    def _nest(self, node, *children, absorbed=None):
        """Record the node's nesting depth; a flattened chain (`absorbed`) does not deepen it."""
        d = 1 + max((self._depth(c) for c in children), default=0)
        if absorbed is not None:
            d = max(d, self._depth(absorbed))
        if d > MAX_DEPTH:
            raise _TooDeep(node.span)
        self.depth[id(node)] = (node, d)  # holding the node keeps its id from being reused
        return node

    @staticmethod
    def _tok(tok: Token) -> cst.Span:
        return _tok_span(tok)

    def _name(self, tok: Token) -> cst.Name:
        return cst.Name(str(tok), self._tok(tok))

    # -- leaves
    def signed_number(self, meta, ch):
        return cst.SignedNumber("".join(str(t) for t in ch), self._span(meta))

    def name(self, meta, ch):
        return self._name(ch[0])

    def set_lit(self, meta, ch):
        return cst.SetLit([c for c in ch if c is not None], self._span(meta))

    # -- expressions
    def number(self, meta, ch):
        return cst.Number(str(ch[0]), self._span(meta))

    def ref(self, meta, ch):
        return cst.Ref(str(ch[0]), self._span(meta))

    def signed(self, meta, ch):
        return self._nest(cst.Signed(str(ch[0]), ch[1], self._span(meta)), ch[1])

    def sum(self, meta, ch):
        left, op, right = ch
        if isinstance(left, cst.Sum):
            # The chain's list is extended in place (the left node is used only here): a copy per
            # step made a 30,000-term sum quadratic (97 s, 3.6 GB).
            left.rest.append((str(op), right))
            return self._nest(cst.Sum(left.first, left.rest, self._span(meta)), right, absorbed=left)
        return self._nest(cst.Sum(left, [(str(op), right)], self._span(meta)), left, right)

    def product(self, meta, ch):
        left, op, right = ch
        if isinstance(left, cst.Product):
            left.rest.append((str(op), right))  # the list extended in place, as in `sum`
            return self._nest(cst.Product(left.first, left.rest, self._span(meta)), right, absorbed=left)
        return self._nest(cst.Product(left, [(str(op), right)], self._span(meta)), left, right)

    def power(self, meta, ch):
        base, exponent = ch
        return self._nest(cst.Power(base, cst.Number(str(exponent), self._tok(exponent)), self._span(meta)), base)

    def call(self, meta, ch):
        args = [a for a in ch[1:] if a is not None]
        return self._nest(cst.Call(self._name(ch[0]), args, self._span(meta)), *args)

    def paren(self, meta, ch):
        # No node of its own (the formatter re-derives parentheses from precedence), but the
        # span covers them, so that a diagnostic underlines `(2 - 2)`, not `2 - 2`.
        inner = ch[0]
        return self._nest(dataclasses.replace(inner, span=self._span(meta)), inner)

    # -- predicates
    def true(self, meta, ch):
        return cst.BoolLit(True, self._span(meta))

    def false(self, meta, ch):
        return cst.BoolLit(False, self._span(meta))

    def comparison(self, meta, ch):
        operands = ch[0::2]
        ops = [self._name(t) for t in ch[1::2]]
        return self._nest(cst.Compare(operands, ops, self._span(meta)), *operands)

    def member(self, meta, ch):
        return self._nest(cst.Membership(ch[0], False, ch[1], self._span(meta)), ch[0])

    def not_member(self, meta, ch):
        return self._nest(cst.Membership(ch[0], True, ch[1], self._span(meta)), ch[0])

    def not_(self, meta, ch):
        return self._nest(cst.NotP(ch[0], self._span(meta)), ch[0])

    def and_(self, meta, ch):
        left, right = ch
        if isinstance(left, cst.AndP):
            left.args.append(right)  # the list extended in place, as in `sum`
            return self._nest(cst.AndP(left.args, self._span(meta)), right, absorbed=left)
        return self._nest(cst.AndP([left, right], self._span(meta)), left, right)

    def or_(self, meta, ch):
        left, right = ch
        if isinstance(left, cst.OrP):
            left.args.append(right)  # the list extended in place, as in `sum`
            return self._nest(cst.OrP(left.args, self._span(meta)), right, absorbed=left)
        return self._nest(cst.OrP([left, right], self._span(meta)), left, right)

    def implies(self, meta, ch):
        return self._nest(cst.Implies(ch[0], ch[1], self._span(meta)), ch[0], ch[1])

    # -- items
    def ruleset_decl(self, meta, ch):
        desc = _string(ch[1]) if len(ch) > 1 else None
        return cst.RulesetDecl(self._name(ch[0]), desc, self._span(meta))

    def mode_decl(self, meta, ch):
        return cst.ModeDecl(list(ch), self._span(meta))

    def mode_var(self, meta, ch):
        return cst.ModeVarDecl(self._name(ch[0]), ch[1], self._span(meta))

    def real_domain(self, meta, ch):
        return cst.RealDomain(ch[0], ch[1], self._span(meta))

    def action_decl(self, meta, ch):
        return cst.ControlDecl("action", self._name(ch[0]), ch[1], self._span(meta))

    def param_decl(self, meta, ch):
        return cst.ControlDecl("param", self._name(ch[0]), ch[1], self._span(meta))

    def let_decl(self, meta, ch):
        return cst.LetDecl(self._name(ch[0]), ch[1], self._span(meta))

    def assume_decl(self, meta, ch):
        return cst.AssumeDecl(ch[0], self._span(meta))

    def rule_decl(self, meta, ch):
        ch = [c for c in ch if c is not None]
        family = ch.pop(1) if len(ch) > 1 and isinstance(ch[1], list) else None
        if len(ch) == 4:
            name, desc, when, allow = ch
            description = _string(desc)
        else:
            name, when, allow = ch
            description = None
        return cst.RuleDecl(self._name(name), description, when, allow, self._span(meta), family)

    def family(self, meta, ch):
        return list(ch)

    def family_index(self, meta, ch):
        return cst.FamilyIndex(self._name(ch[0]), ch[1], ch[2], self._span(meta))

    def allow_all(self, meta, ch):
        return cst.AllowAll(self._span(meta))

    def allow_list(self, meta, ch):
        return cst.AllowList(list(ch), self._span(meta))

    def otherwise_decl(self, meta, ch):
        return cst.OtherwiseDecl(ch[0], self._span(meta))

    def fallback_decl(self, meta, ch):
        return cst.FallbackDecl(list(ch), self._span(meta))

    def fallback_item(self, meta, ch):
        return cst.FallbackItem(self._name(ch[0]), ch[1], self._span(meta))

    def forbid_decl(self, meta, ch):
        name, rest = ch[0], [c for c in ch[1:] if c is not None]
        description = _string(rest.pop(0)) if rest and isinstance(rest[0], Token) else None
        forbidden = rest[0]
        when = rest[1][0] if len(rest) > 1 else None
        return cst.ForbidDecl(self._name(name), description, forbidden, when, self._span(meta))

    def forbidden(self, meta, ch):
        return list(ch)

    def forbid_when(self, meta, ch):
        return (ch[0],)

    def require_decl(self, meta, ch):
        return cst.RequireDecl(self._name(ch[0]), ch[1], self._span(meta))

    # -- the safety model (numerla_dsl/lower_dynamics.py lowers these)
    def dynamics_decl(self, meta, ch):
        return cst.DynamicsDecl(list(ch), self._span(meta))

    def dyn_input(self, meta, ch):
        return cst.DynInput(self._name(ch[0]), ch[1], self._span(meta))

    def dyn_def(self, meta, ch):
        return cst.DynDef(self._name(ch[0]), ch[1], self._span(meta))

    def dyn_next(self, meta, ch):
        return cst.DynNext(self._name(ch[0]), ch[2], self._span(meta))

    def dyn_next_in(self, meta, ch):
        return cst.DynNextIn(self._name(ch[0]), ch[2], self._span(meta))

    def dyn_if(self, meta, ch):
        return self._nest(cst.DynIf(ch[0], ch[1], ch[2], self._span(meta)), ch[0], ch[1], ch[2])

    def init_decl(self, meta, ch):
        return cst.StateDecl("init", None, ch[0], self._span(meta))

    def hazard_decl(self, meta, ch):
        return cst.StateDecl("hazard", None, ch[0], self._span(meta))

    def safe_decl(self, meta, ch):
        return cst.StateDecl("safe", None, ch[0], self._span(meta))

    def invariant_decl(self, meta, ch):
        return cst.StateDecl("invariant", self._name(ch[0]), ch[1], self._span(meta))


def _string(tok: Token) -> str:
    body = str(tok)[1:-1]
    out: list[str] = []
    i = 0
    while i < len(body):
        c = body[i]
        if c == "\\" and i + 1 < len(body):
            nxt = body[i + 1]
            out.append({"n": "\n", "t": "\t"}.get(nxt, nxt))
            i += 2
            continue
        out.append(c)
        i += 1
    return "".join(out)
