"""The parser's fast path: a hand-written tokenizer and recursive-descent parser for files that
parse cleanly (issue 20: the front end in linear time, and fast).

Lark (`grammar.lark`, `parser`) stays the definition of the language and the path for every file
with a problem: its error sets and recovery give the SSC001 messages. But its per-token objects and
per-node trees cost about 10 us per token, so a 130,000-term sum took 30 s and a 1000-rule file half
a second before any check. No parsing library builds this CST directly without them, so this
module does, for exactly the language of `grammar.lark`: `parse_clean(text)` is the module a Lark
parse gives, or None when the text has any lexical or syntax error, or nests deeper than
`MAX_NESTING` (then `parser.parse_module` takes Lark's path, which reports it). It never accepts a
text Lark rejects, and what it builds equals what Lark's path builds: differential tests over every
shipped file and random files (`tests/numerla_dsl/test_parser.py`).

Tokens are tuples `(type, value, start, end, line, column)` (no token spans a line: strings and
comments end at the line's end), typed with Lark's terminal names (a test compares them with
Lark's lexer).
"""

from __future__ import annotations

import dataclasses
import re

from numerla_dsl import cst, deadline

# The terminals of `grammar.lark` in the order Lark's basic lexer tries them (the first
# alternative that matches wins, as in Lark): unbounded patterns first, then by length. `//`
# (SLASH_COMMENT, an SSC001) and any character no terminal matches end the fast path.
_TOKEN = re.compile(
    r"[ \t\f\r]*(?:"  # (the blanks before a token are part of its match: half as many matches)
    r"(?P<NL>\n)"
    r"|(?P<COMMENT>#[^\n]*)"
    r"|(?P<NUMBER>(\d+(\.(?!\.)\d*)?|\.\d+)([eE][+-]?\d+)?)"
    r"|(?P<STRING>\"([^\"\\\n]|\\.)*\")"
    r"|(?P<NAME>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<CMP_OP><=|>=|==|!=|<|>)"
    r"|(?P<__ANON_1>=>)"
    r"|(?P<__ANON_0>\.\.)"
    r"|(?P<ADD_OP>[+\-])"
    r"|(?P<PUNCT>[{}:\[\],=^()*'])"
    r"|(?P<SLASH>/(?!/))"
    r"|(?P<END>\Z)"
    r"|(?P<BAD>.))"  # (any other character: every character is in some match, so no gap goes unseen)
)
_PUNCT = {"{": "LBRACE", "}": "RBRACE", ":": "COLON", "[": "LSQB", "]": "RSQB", ",": "COMMA", "=": "EQUAL",
          "^": "CIRCUMFLEX", "(": "LPAR", ")": "RPAR", "*": "STAR", "'": "PRIME"}
# Every string terminal of the grammar that is also a NAME: Lark types it by its upper-cased text.
_KEYWORDS = {w: w.upper() for w in (
    "ruleset mode action param real let assume rule when allow in otherwise fallback require forbid or and "
    "not true false dynamics if then else init hazard safe invariant").split()}
# Items start at these (`lexer.TOP_LEVEL_KEYWORDS`): the token stream is cut there, as in `parser`.
_ITEM_STARTS = frozenset(("RULESET", "MODE", "ACTION", "PARAM", "LET", "ASSUME", "RULE", "OTHERWISE", "FALLBACK",
                          "REQUIRE", "FORBID", "DYNAMICS", "INIT", "HAZARD", "SAFE", "INVARIANT"))

# Nesting (brackets, `not`, signs, `=>`, `if`) beyond which the fast path leaves the file to Lark's
# path and its `MAX_DEPTH` diagnostic. Each counted level adds at most 9 CST levels (implies, or,
# and, comparison, sum, product, power, parentheses, and the counted one), so 10 stays below
# MAX_DEPTH (100) and within Python's recursion limit.
MAX_NESTING = 10
# The tokens after a number or name that make it more than a leaf (`_Parser.expr`): an operator,
# a power, or the call's parenthesis.
_LEAF_ENDS_NOT = frozenset(("ADD_OP", "STAR", "SLASH", "CIRCUMFLEX", "LPAR"))

Tok = tuple  # (type, value, start, end, line, column)
_END: Tok = ("$END", "", -1, -1, 0, 0)  # (the sentinel after an item's tokens: its type is all that is read)


def tokens(text: str) -> tuple[list[Tok], list[cst.Comment]] | None:
    """The tokens and comments of `text`, or None when some character starts no token."""
    out: list[Tok] = []
    comments: list[cst.Comment] = []
    append = out.append
    pos = 0
    line = 1
    line_start = 0
    keywords = _KEYWORDS
    punct = _PUNCT
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup
        if kind == "NL":
            line += 1
            line_start = m.end()
            continue
        start, pos = m.span(m.lastindex)
        value = text[start:pos]
        col = start - line_start + 1
        if kind == "NAME":
            kind = keywords.get(value, "NAME")
        elif kind == "PUNCT":
            kind = punct[value]
        elif kind == "COMMENT":
            own = text[line_start:start].strip() == ""
            comments.append(cst.Comment(value.rstrip(), cst.Span(line, col, line, col + len(value), start, pos), own))
            continue
        elif kind == "END":
            break
        elif kind == "BAD":
            return None
        append((kind, value, start, pos, line, col))
    if pos != len(text):
        return None
    return out, comments


class _Reject(Exception):
    """The text is not for the fast path (a syntax error, or deep nesting): Lark's path decides."""


def _span(a: Tok, b: Tok) -> cst.Span:
    return cst.Span(a[4], a[5], b[4], b[5] + (b[3] - b[2]), a[2], b[3])


def _cover(a: cst.Span, b: cst.Span) -> cst.Span:
    return cst.Span(a.line, a.column, b.end_line, b.end_column, a.start, b.end)


def _tok_span(t: Tok) -> cst.Span:
    return cst.Span(t[4], t[5], t[4], t[5] + (t[3] - t[2]), t[2], t[3])


def unquote(value: str) -> str:
    """The text of a STRING token: without its quotes, `\\n` and `\\t` read, any other `\\c` is c."""
    body = value[1:-1]
    if "\\" not in body:
        return body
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


class _Parser:
    """One item's tokens -> its CST node, following `grammar.lark` rule by rule (method names are
    the grammar's rules). Raises `_Reject` at anything the grammar does not accept."""

    __slots__ = ("toks", "i", "n", "nesting")

    def __init__(self, toks: list[Tok]):
        self.n = len(toks)
        toks.append(_END)  # a sentinel: the next token's type is always toks[i][0], "$END" at the end
        self.toks = toks
        self.i = 0
        self.nesting = 0

    # -- token helpers
    def peek(self) -> str:
        return self.toks[self.i][0]

    def peek2(self) -> str:
        return self.toks[self.i + 1][0] if self.i + 1 < self.n else "$END"

    def take(self, kind: str) -> Tok:
        t = self.toks[self.i]
        if t[0] == kind:  # (never the sentinel's "$END")
            self.i += 1
            return t
        raise _Reject

    def deeper(self) -> None:
        self.nesting += 1
        if self.nesting > MAX_NESTING:
            raise _Reject

    def current(self) -> Tok:
        """The next token (not taken); at the end of the item, the text is not for the fast path
        (`fallback` or `rule r[` with nothing after: Lark's path reports it)."""
        if self.i >= self.n:
            raise _Reject
        return self.toks[self.i]

    def last(self) -> Tok:
        return self.toks[self.i - 1]

    def name(self) -> cst.Name:
        t = self.take("NAME")
        return cst.Name(t[1], _tok_span(t))

    # -- items
    def item(self) -> cst.Item:
        kind = self.peek()
        method = _ITEMS.get(kind)
        if method is None:
            raise _Reject
        node = method(self)
        if self.i != self.n:
            raise _Reject
        return node

    def ruleset_decl(self):
        first = self.take("RULESET")
        name = self.name()
        desc = unquote(self.take("STRING")[1]) if self.peek() == "STRING" else None
        return cst.RulesetDecl(name, desc, _span(first, self.last()))

    def mode_decl(self):
        first = self.take("MODE")
        self.take("LBRACE")
        items = []
        while self.peek() == "NAME":
            start = self.toks[self.i]
            name = self.name()
            self.take("COLON")
            domain = self.domain()
            items.append(cst.ModeVarDecl(name, domain, _span(start, self.last())))
        self.take("RBRACE")
        return cst.ModeDecl(items, _span(first, self.last()))

    def domain(self):
        kind = self.peek()
        if kind == "REAL":
            first = self.take("REAL")
            self.take("LSQB")
            lo = self.signed_number()
            self.take("COMMA")
            hi = self.signed_number()
            self.take("RSQB")
            return cst.RealDomain(lo, hi, _span(first, self.last()))
        if kind == "LBRACE":
            return self.set_lit()
        raise _Reject

    def set_lit(self) -> cst.SetLit:
        first = self.take("LBRACE")
        items = []
        if self.peek() != "RBRACE":
            items.append(self.value())
            while self.peek() == "COMMA":
                self.i += 1
                items.append(self.value())
        self.take("RBRACE")
        return cst.SetLit(items, _span(first, self.last()))

    def value(self):
        if self.peek() == "NAME":
            return self.name()
        return self.signed_number()

    def signed_number(self) -> cst.SignedNumber:
        if self.peek() == "ADD_OP":
            sign = self.take("ADD_OP")
            num = self.take("NUMBER")
            return cst.SignedNumber(sign[1] + num[1], _span(sign, num))
        num = self.take("NUMBER")
        return cst.SignedNumber(num[1], _tok_span(num))

    def control_decl(self):
        first = self.toks[self.i]
        self.i += 1
        name = self.name()
        self.take("COLON")
        domain = self.domain()
        return cst.ControlDecl(first[1], name, domain, _span(first, self.last()))

    def let_decl(self):
        first = self.take("LET")
        name = self.name()
        self.take("EQUAL")
        pred = self.pred()
        return cst.LetDecl(name, pred, _span(first, self.last()))

    def assume_decl(self):
        first = self.take("ASSUME")
        pred = self.pred()
        return cst.AssumeDecl(pred, _span(first, self.last()))

    def rule_decl(self):
        first = self.take("RULE")
        name = self.name()
        family = None
        if self.peek() == "LSQB":
            self.i += 1
            family = [self.family_index()]
            while self.peek() == "COMMA":
                self.i += 1
                family.append(self.family_index())
            self.take("RSQB")
        desc = unquote(self.take("STRING")[1]) if self.peek() == "STRING" else None
        self.take("COLON")
        self.take("WHEN")
        when = self.pred()
        self.take("ALLOW")
        allow = self.allowed()
        return cst.RuleDecl(name, desc, when, allow, _span(first, self.last()), family)

    def family_index(self) -> cst.FamilyIndex:
        start = self.current()
        name = self.name()
        self.take("IN")
        lo = self.signed_number()
        self.take("__ANON_0")
        hi = self.signed_number()
        return cst.FamilyIndex(name, lo, hi, _span(start, self.last()))

    def otherwise_decl(self):
        first = self.take("OTHERWISE")
        self.take("ALLOW")
        allow = self.allowed()
        return cst.OtherwiseDecl(allow, _span(first, self.last()))

    def fallback_decl(self):
        first = self.take("FALLBACK")
        items = [self.fallback_item()]
        while self.peek() == "COMMA":
            self.i += 1
            items.append(self.fallback_item())
        return cst.FallbackDecl(items, _span(first, self.last()))

    def fallback_item(self) -> cst.FallbackItem:
        start = self.current()
        name = self.name()
        self.take("EQUAL")
        value = self.value()
        return cst.FallbackItem(name, value, _span(start, self.last()))

    def require_decl(self):
        first = self.take("REQUIRE")
        name = self.name()
        self.take("COLON")
        pred = self.pred()
        return cst.RequireDecl(name, pred, _span(first, self.last()))

    def forbid_decl(self):
        first = self.take("FORBID")
        name = self.name()
        desc = unquote(self.take("STRING")[1]) if self.peek() == "STRING" else None
        self.take("COLON")
        constraints = [self.constraint()]
        while self.peek() == "COMMA":
            self.i += 1
            constraints.append(self.constraint())
        when = None
        if self.peek() == "WHEN":
            self.i += 1
            when = self.pred()
        return cst.ForbidDecl(name, desc, constraints, when, _span(first, self.last()))

    def allowed(self):
        if self.peek() == "STAR":
            t = self.take("STAR")
            return cst.AllowAll(_tok_span(t))
        first = self.toks[self.i] if self.i < self.n else None
        constraints = [self.constraint()]
        while self.peek() == "COMMA":
            self.i += 1
            constraints.append(self.constraint())
        return cst.AllowList(constraints, _span(first, self.last()))

    def constraint(self):
        """`comparison | membership`: a bare expression (even a parenthesised comparison) is none."""
        left = self.expr()
        node = self.atom_after(left)
        if node is left:
            raise _Reject
        return node

    # -- the safety model
    def dynamics_decl(self):
        first = self.take("DYNAMICS")
        self.take("LBRACE")
        entries = []
        while self.peek() == "NAME":
            start = self.toks[self.i]
            name = self.name()
            kind = self.peek()
            if kind == "COLON":
                self.i += 1
                entries.append(cst.DynInput(name, self.domain(), _span(start, self.last())))
            elif kind == "EQUAL":
                self.i += 1
                entries.append(cst.DynDef(name, self.dyn_expr(), _span(start, self.last())))
            elif kind == "PRIME":
                self.i += 1
                if self.peek() == "EQUAL":
                    self.i += 1
                    entries.append(cst.DynNext(name, self.dyn_expr(), _span(start, self.last())))
                else:
                    self.take("IN")
                    entries.append(cst.DynNextIn(name, self.set_lit(), _span(start, self.last())))
            else:
                raise _Reject
        self.take("RBRACE")
        return cst.DynamicsDecl(entries, _span(first, self.last()))

    def dyn_expr(self):
        if self.peek() != "IF":
            return self.expr()
        self.deeper()
        first = self.take("IF")
        cond = self.pred()
        self.take("THEN")
        then = self.dyn_expr()
        self.take("ELSE")
        other = self.dyn_expr()
        self.nesting -= 1
        return cst.DynIf(cond, then, other, _span(first, self.last()))

    def state_decl(self):
        first = self.toks[self.i]
        self.i += 1
        kind = first[1]
        name = None
        if kind == "invariant":
            name = self.name()
            self.take("COLON")
        pred = self.pred()
        return cst.StateDecl(kind, name, pred, _span(first, self.last()))

    # -- predicates, loosest first
    def pred(self):
        """`disj | disj "=>" pred` (right-associative)."""
        self.deeper()
        left = self.disj()
        if self.peek() == "__ANON_1":
            self.i += 1
            right = self.pred()
            left = cst.Implies(left, right, _cover(left.span, right.span))
        self.nesting -= 1
        return left

    def disj(self):
        return self.flat(self.conj, "OR", cst.OrP)

    def conj(self):
        return self.flat(self.neg, "AND", cst.AndP)

    def flat(self, operand, op: str, node):
        """`operand (op operand)*` as one flat `node` (AndP, OrP), a parenthesised left one of
        the same kind included, as Lark's path builds it."""
        left = operand()
        if self.peek() != op:
            return left
        args = list(left.args) if isinstance(left, node) else [left]
        while self.peek() == op:
            self.i += 1
            args.append(operand())
        return node(args, _cover(left.span, args[-1].span))

    def neg(self):
        if self.peek() != "NOT":
            return self.atom()
        self.deeper()
        first = self.take("NOT")
        arg = self.neg()
        self.nesting -= 1
        return cst.NotP(arg, _cover(_tok_span(first), arg.span))

    def atom(self):
        """`comparison | membership | expr`."""
        return self.atom_after(self.expr())

    def atom_after(self, left):
        """The comparison or membership test that starts with the expression `left`, or `left`."""
        kind = self.peek()
        if kind == "CMP_OP":
            operands = [left]
            ops = []
            while self.peek() == "CMP_OP":
                t = self.take("CMP_OP")
                ops.append(cst.Name(t[1], _tok_span(t)))
                operands.append(self.expr())
            return cst.Compare(operands, ops, _cover(left.span, operands[-1].span))
        if kind == "IN":
            self.i += 1
            items = self.set_lit()
            return cst.Membership(left, False, items, _cover(left.span, items.span))
        if kind == "NOT" and self.peek2() == "IN":
            self.i += 2
            items = self.set_lit()
            return cst.Membership(left, True, items, _cover(left.span, items.span))
        return left

    # -- expressions
    def expr(self):
        # Most operands are a lone number or name: built here, they skip the six calls below
        # (sum, product, sign, power, primary), a tenth of the parse of a generated file.
        toks = self.toks
        i = self.i
        t = toks[i]
        kind = t[0]
        if (kind == "NUMBER" or kind == "NAME") and toks[i + 1][0] not in _LEAF_ENDS_NOT:  # (the sentinel ends toks)
            self.i = i + 1
            return cst.Number(t[1], _tok_span(t)) if kind == "NUMBER" else cst.Ref(t[1], _tok_span(t))
        return self.chain(self.term, ("ADD_OP",), cst.Sum)

    def term(self):
        return self.chain(self.factor, ("STAR", "SLASH"), cst.Product)

    def chain(self, operand, ops: tuple[str, ...], node):
        """`operand (op operand)*` as one flat `node` (Sum, Product): `(a + b) + c` is one sum, as
        Lark's path builds it."""
        left = operand()
        toks = self.toks
        if toks[self.i][0] not in ops:
            return left
        first, rest = (left.first, list(left.rest)) if isinstance(left, node) else (left, [])
        while toks[self.i][0] in ops:
            op = toks[self.i][1]
            self.i += 1
            rest.append((op, operand()))
        return node(first, rest, _cover(left.span, rest[-1][1].span))

    def factor(self):
        if self.toks[self.i][0] != "ADD_OP":
            return self.power()
        self.deeper()
        sign = self.take("ADD_OP")
        arg = self.factor()
        self.nesting -= 1
        return cst.Signed(sign[1], arg, _cover(_tok_span(sign), arg.span))

    def power(self):
        base = self.primary()
        if self.toks[self.i][0] != "CIRCUMFLEX":
            return base
        self.i += 1
        exp = self.take("NUMBER")
        return cst.Power(base, cst.Number(exp[1], _tok_span(exp)), _cover(base.span, _tok_span(exp)))

    def primary(self):
        i = self.i
        if i >= self.n:
            raise _Reject
        t = self.toks[i]
        kind = t[0]
        if kind == "NAME":
            self.i = i + 1
            if self.peek() != "LPAR":
                return cst.Ref(t[1], _tok_span(t))
            self.i += 1
            args = []
            if self.peek() != "RPAR":
                args.append(self.pred())
                while self.peek() == "COMMA":
                    self.i += 1
                    args.append(self.pred())
            self.take("RPAR")
            return cst.Call(cst.Name(t[1], _tok_span(t)), args, _span(t, self.last()))
        if kind == "NUMBER":
            self.i = i + 1
            return cst.Number(t[1], _tok_span(t))
        if kind == "TRUE" or kind == "FALSE":
            self.i = i + 1
            return cst.BoolLit(kind == "TRUE", _tok_span(t))
        if kind == "LPAR":
            self.i = i + 1
            inner = self.pred()
            close = self.take("RPAR")
            # No node of its own (as in `cst_builder.paren`): the inner node, spanning the parentheses.
            return dataclasses.replace(inner, span=_span(t, close))
        raise _Reject


_ITEMS = {
    "RULESET": _Parser.ruleset_decl,
    "MODE": _Parser.mode_decl,
    "ACTION": _Parser.control_decl,
    "PARAM": _Parser.control_decl,
    "LET": _Parser.let_decl,
    "ASSUME": _Parser.assume_decl,
    "RULE": _Parser.rule_decl,
    "OTHERWISE": _Parser.otherwise_decl,
    "FALLBACK": _Parser.fallback_decl,
    "REQUIRE": _Parser.require_decl,
    "FORBID": _Parser.forbid_decl,
    "DYNAMICS": _Parser.dynamics_decl,
    "INIT": _Parser.state_decl,
    "HAZARD": _Parser.state_decl,
    "SAFE": _Parser.state_decl,
    "INVARIANT": _Parser.state_decl,
}


def parse_clean(text: str) -> cst.Module | None:
    """The module of a text without any syntax error, as Lark's path builds it; None otherwise."""
    lexed = tokens(text)
    if lexed is None:
        return None
    toks, comments = lexed
    if not toks or toks[0][0] != "RULESET":
        return None
    module = cst.Module(comments=comments)
    items = module.items
    starts = _ITEM_STARTS
    begin = 0
    n = len(toks)
    try:
        for k in range(1, n + 1):
            if k == n or toks[k][0] in starts:
                deadline.check("the front end (parsing)")
                items.append(_Parser(toks[begin:k]).item())
                begin = k
    except (_Reject, RecursionError):
        return None
    return module


__all__ = ["MAX_NESTING", "parse_clean", "tokens", "unquote"]
