"""Lark tree -> CST: the builder of the concrete syntax tree on Lark's path (`parser`; a file
without syntax errors takes the fast path, `descent`, which builds the same CST).
"""

from __future__ import annotations

import dataclasses

from typing import TYPE_CHECKING

from numerla_dsl import cst
from numerla_dsl.descent import unquote as _string
from numerla_dsl.lexer import _Lines

if TYPE_CHECKING:
    from lark import Token, Tree


MAX_DEPTH = 100  # nesting levels (parentheses, `not`, signs, operators) in one expression


def _tok_span(tok: Token) -> cst.Span:
    return cst.Span(tok.line, tok.column, tok.end_line, tok.end_column, tok.start_pos, tok.end_pos)


class _TooDeep(Exception):
    def __init__(self, span: cst.Span):
        self.span = span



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

    def build(self, tree: "Tree") -> cst.Item:
        from lark import Tree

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
        description = _string(rest.pop(0)) if rest and isinstance(rest[0], str) else None  # a STRING token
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
