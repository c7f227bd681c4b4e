"""Lowering expressions and predicates: linear (or, v2, polynomial) terms, comparisons, chains,
membership tests, named predicates; checks SSC002..SSC004.
"""

from __future__ import annotations

from fractions import Fraction

from numerla_dsl import cst, ir
from numerla_dsl.nonlinear import MAX_DEGREE, MAX_TERMS, Term
from numerla_dsl.lower.scope import _members, _q, Context, _Lin

_CONTEXT_WORDS = {
    "when": "a `when`",
    "let": "a `let`",
    "assume": "an `assume`",
    "require": "the condition of a `require`",
    "bound": "the bound of an allowed-set constraint",
    "constraint": "a `require` constraint",
}
_PRED_TYPES = frozenset(cst.PRED_NODES)  # (the CST's classes are final: a type test is exact)
_DEPENDS = object()  # (`_shared`) a node that names a family index
_FUNCTIONS = {"min": "two or more", "max": "two or more", "abs": "one"}
_NONLINEAR_HELP = ("allowed: sums, products and whole powers (`v^2`) of mode variables and lets, "
                   "`min(...)`, `max(...)`, `abs(...)`, and division by a non-zero number")


class ExpressionLowering:
    """Expressions and predicates (a mixin of `Lowerer`)."""

    # -- linear expressions -----------------------------------------------------------------
    def _is_pred(self, e: cst.Pred) -> bool:
        """Whether a parsed node is a condition (rather than a number): a predicate node or the
        name of a named predicate."""
        kind = type(e)
        if kind in _PRED_TYPES:
            return True
        return kind is cst.Ref and self._kind_of(e) == "plet"  # type: ignore[arg-type]

    def _not_a_number(self, e: cst.Pred, ctx: Context) -> None:
        shown = self._src(e.span)
        what = "the named predicate" if self._kind_of(e) == "plet" else "the condition"  # type: ignore[arg-type]
        self.error("SSC003", e.span, f"{what} `{shown}` is used where a number is needed",
                   ["a condition is true or false, not a number: use it in `when`, `assume`, `require` or "
                    "`let NAME = ...`, and compare numbers with `<`, `<=`, `==`, ... (e.g. `x > 0 and y < 1`)"])

    def linear(self, expr: cst.Pred, ctx: Context) -> _Lin | None:
        """The expression as an exact polynomial (None after reporting). Products, whole powers
        and min/max/abs calls are allowed (v2); division only by a non-zero number."""
        kind = type(expr)
        if kind is cst.Number:  # the two leaves first: most nodes are one of them
            known = self.number_terms.get(expr.text)
            if known is None:
                value = self.number(expr.text, expr.span)
                if value is None:
                    return None
                known = self.number_terms[expr.text] = Term.number(value)
            return known
        if kind is cst.Ref:  # (the common cases of `ref`, without its errors)
            name = expr.name
            if name in self.index_values:  # (an index is never a declared name: SSC005)
                return Term.number(self.index_values[name])
            decl = self.names.get(name)
            if decl is not None:
                if decl.kind == "real":
                    known = self.var_terms.get(name)
                    if known is None:
                        known = self.var_terms[name] = Term.var(name)
                    return known
                if decl.kind == "let" and not decl.is_pred and decl.order < self.item_index:
                    return decl.node  # type: ignore[return-value]  # None if the let itself was broken
        if self._is_pred(expr):
            self._not_a_number(expr, ctx)
            return None
        if kind is cst.Ref:
            return self.ref(expr, ctx)
        if isinstance(expr, cst.Signed):
            inner = self.linear(expr.arg, ctx)
            if inner is None:
                return None
            return inner.scaled(Fraction(-1)) if expr.sign == "-" else inner
        if isinstance(expr, cst.Sum):
            total = self.linear(expr.first, ctx)
            for op, term in expr.rest:
                lin = self.linear(term, ctx)
                if total is not None and lin is not None:
                    total = total.plus(lin, -1 if op == "-" else 1)
                else:
                    total = None
            return self._bounded(total, expr.span)
        if isinstance(expr, cst.Product):
            acc = self.linear(expr.first, ctx)
            acc_span = expr.first.span
            for op, factor in expr.rest:
                lin = self.linear(factor, ctx)
                fspan = factor.span
                whole = acc_span.cover(fspan)
                if acc is None or lin is None:
                    acc = None
                elif op == "*":
                    if acc.is_const:
                        acc = lin.scaled(acc.const)
                    elif lin.is_const:
                        acc = acc.scaled(lin.const)
                    else:
                        acc = self._bounded(acc.times(lin), whole)
                else:
                    if not lin.is_const:
                        self.error(
                            "SSC004",
                            whole,
                            f"`{self._src(whole)}` divides by `{self._src(fspan)}`, which depends on the mode",
                            ["division by a mode variable is not supported; multiply it out instead "
                             f"(`a / v < b` is `a < b * v` when v > 0); {_NONLINEAR_HELP}"],
                        )
                        acc = None
                    elif lin.const == 0:
                        self.error("SSC004", fspan, f"division by zero in `{self._src(whole)}`")
                        acc = None
                    else:
                        acc = acc.scaled(1 / lin.const)
                acc_span = whole
            return acc
        if isinstance(expr, cst.Power):
            base = self.linear(expr.base, ctx)
            exp_text = expr.exponent.text
            try:
                n = Fraction(exp_text)
            except ValueError:  # pragma: no cover - the grammar gives a number
                n = Fraction(-1)
            if n.denominator != 1 or not (0 <= n <= MAX_DEGREE):
                self.error("SSC004", expr.exponent.span,
                           f"the exponent `{exp_text}` is not a whole number from 0 to {MAX_DEGREE}",
                           [f"write `x^2`, `x^3`, ...; {_NONLINEAR_HELP}"])
                return None
            if base is None:
                return None
            return self._bounded(base.power(int(n)), expr.span)
        if isinstance(expr, cst.Call):
            return self.call(expr, ctx)
        raise TypeError(f"not an expression: {expr!r}")  # pragma: no cover - grammar guarantees

    def _bounded(self, t: _Lin | None, span: cst.Span) -> _Lin | None:
        """SSC004 for a polynomial beyond the supported degree or size (the exactness bounds and the
        solver stay practical within them)."""
        if t is None:
            return None
        if t.degree > MAX_DEGREE or len(t.coeffs) > MAX_TERMS:
            self.error("SSC004", span, f"`{self._src(span)}` is too large a polynomial",
                       [f"at most degree {MAX_DEGREE} and {MAX_TERMS} terms once multiplied out; split it with `let`"])
            return None
        return t

    def call(self, expr: cst.Call, ctx: Context) -> _Lin | None:
        name = expr.name.text
        if name not in _FUNCTIONS:
            self.error("SSC002", expr.name.span, f"unknown function `{name}`",
                       self._suggest(name, list(_FUNCTIONS)) + ["the functions are `min(a, b, ...)`, `max(a, b, ...)` and `abs(a)`"])
            return None
        arity = _FUNCTIONS[name]
        if (arity == "one") != (len(expr.args) == 1) or not expr.args:
            self.error("SSC003", expr.span, f"`{name}` takes {arity} argument{'s' if arity != 'one' else ''}; got {len(expr.args)}",
                       [f"e.g. `{name}(x, 1)`" if arity != "one" else "e.g. `abs(x - 1)`"])
            return None
        args = [self.linear(a, ctx) for a in expr.args]
        if any(a is None for a in args):
            return None
        if all(a.is_const for a in args):  # a constant call folds to its value
            vals = [a.const for a in args]  # type: ignore[union-attr]
            return Term.number(min(vals) if name == "min" else max(vals) if name == "max" else abs(vals[0]))
        return Term.call(name, args)  # type: ignore[arg-type]

    def ref(self, expr: cst.Ref, ctx: Context) -> _Lin | None:
        if expr.name in self.index_values:  # (v2) a rule family's index: a number in each instance
            return Term.number(self.index_values[expr.name])
        decl = self.names.get(expr.name)
        where = _CONTEXT_WORDS[ctx]
        if decl is None:
            if expr.name in self.broken_names:
                return None  # declared by an item with a syntax error, already reported
            if expr.name in self.member_of:
                owners = ", ".join(f"`{v}`" for v in self.member_of[expr.name])
                self.error(
                    "SSC003",
                    expr.span,
                    f"`{expr.name}` is a member of the enumeration {owners}, not a number",
                    [f"compare the variable with it instead, e.g. `{self.member_of[expr.name][0]} == {expr.name}`"],
                )
                return None
            self.error(
                "SSC002",
                expr.span,
                f"undefined name `{expr.name}`",
                self._suggest(expr.name, [n for n, d in self.names.items() if d.kind in ("real", "let")])
                or self._suggest(expr.name, list(self.names)),
            )
            return None
        if decl.kind == "broken":
            return None  # its declaration has an error, already reported
        if decl.kind == "real":
            return Term.var(expr.name)
        if decl.kind == "let":
            if decl.order >= self.item_index:
                self.error(
                    "SSC002",
                    expr.span,
                    f"`{expr.name}` is used before its `let`",
                    [f"`let {expr.name}` is at line {decl.span.line}; move it above"],
                )
                return None
            return decl.node  # type: ignore[return-value]  # None if the let itself was broken
        if decl.kind == "enum":
            self.error(
                "SSC003",
                expr.span,
                f"`{expr.name}` is an enumeration; it cannot be used as a number",
                [f"compare it with a member: `{expr.name} == A`, `{expr.name} in {{A, B}}`"],
            )
            return None
        node = decl.node
        role = getattr(node, "role", "action")
        self.error(
            "SSC003",
            expr.span,
            f"the {role} `{expr.name}` cannot appear in {where}",
            ["actions and params belong in `allow` sets and `require` constraints; conditions are about the mode"],
        )
        return None

    # -- predicates -------------------------------------------------------------------------
    def pred(self, p: cst.Pred, ctx: Context) -> ir.Pred | None:
        if self.shared is not None:  # in a rule family: what does not mention an index is lowered once
            return self._shared(p, self._pred, ctx)
        return self._pred(p, ctx)

    def _shared(self, node, lower, *args):
        """`lower(node, *args)`, lowered once per rule family when `node`'s text names no index
        (then every instance lowers it to the same IR: only an index's value differs between
        them); a result with diagnostics is not kept, so each instance reports them as before."""
        key = id(node)  # (the family's CST outlives `shared`)
        hit = self.shared.get(key)
        if hit is not None and hit is not _DEPENDS:
            return hit
        before = len(self.diags)
        out = lower(node, *args)
        if hit is None and out is not None and len(self.diags) == before:
            free = self.index_words.search(self.text[node.span.start : node.span.end]) is None
            self.shared[key] = out if free else _DEPENDS
        return out

    def _pred(self, p: cst.Pred, ctx: Context) -> ir.Pred | None:
        # (type tests by identity, commonest first: the CST's classes are final)
        kind = type(p)
        if kind not in _PRED_TYPES:
            return self.named_pred(p, ctx)
        if kind is cst.Compare and len(p.ops) == 1:  # the commonest node: no chain, no `And`
            return self.compare(p.operands[0], p.ops[0], p.operands[1], ctx, p.span)
        span = p.span.to_ir()
        text = self._src(p.span)
        if kind is cst.AndP or kind is cst.OrP:
            pred = self._pred if self.shared is None else self.pred  # (`pred` without its test per argument)
            args = [pred(a, ctx) for a in p.args]
            for a in args:  # (not `None in args`: that calls each node's `__eq__`)
                if a is None:
                    return None
            return (ir.And if kind is cst.AndP else ir.Or).trusted(args=args, span=span, text=text)
        if kind is cst.BoolLit:
            return ir.Const.trusted(value=p.value, span=span, text=text)
        if kind is cst.NotP:
            arg = self.pred(p.arg, ctx)
            return None if arg is None else ir.Not.trusted(arg=arg, span=span, text=text)
        if kind is cst.Implies:
            left = self.pred(p.left, ctx)
            right = self.pred(p.right, ctx)
            if left is None or right is None:
                return None
            neg = ir.Not.trusted(arg=left, span=p.left.span.to_ir(), text=self._src(p.left.span))
            return ir.Or.trusted(args=[neg, right], span=span, text=text)
        if kind is cst.Compare:
            parts: list[ir.Pred | None] = []
            for i, op in enumerate(p.ops):
                left, right = p.operands[i], p.operands[i + 1]
                pspan = left.span.cover(right.span)
                parts.append(self.compare(left, op, right, ctx, pspan))
            for x in parts:
                if x is None:
                    return None
            return ir.And.trusted(args=parts, span=span, text=text)
        if kind is cst.Membership:
            return self.membership(p, ctx)
        raise TypeError(f"not a predicate: {p!r}")  # pragma: no cover

    def named_pred(self, e: cst.Expr, ctx: Context) -> ir.Pred | None:
        """(v2) An expression where a condition is expected: the use of a named predicate (its
        definition's predicate, wrapped in a one-argument `And` that carries the use's span and
        text), or an error saying what to write."""
        if isinstance(e, cst.Ref) and self._kind_of(e) == "plet":
            node = self.names[e.name].node
            if node is None:
                return None  # the definition is broken, already reported
            return ir.And.trusted(args=[node], span=e.span.to_ir(), text=e.name)  # type: ignore[list-item]
        if isinstance(e, cst.Ref) and e.name not in self.index_values:
            decl = self.names.get(e.name)
            if (decl is None and e.name in self.broken_names) or (decl is not None and decl.kind == "broken"):
                return None  # declared by a broken item, already reported
        shown = self._src(e.span)
        if self._kind_of(e) == "enum":  # type: ignore[arg-type]
            node = self.names[e.name].node  # type: ignore[union-attr]
            members = _members(node.members) if isinstance(node, ir.EnumVar) else "its members"
            self.error("SSC003", e.span, f"the enumeration `{shown}` is used where a condition is needed",
                       [f"compare it with a member, e.g. `{shown} == ...` or `{shown} in {members}`"])
            return None
        before = len(self.diags)
        self.linear(e, ctx)  # its own errors first (an undefined name inside, ...)
        if len(self.diags) == before:
            self.error("SSC003", e.span, f"`{shown}` is a number, not a condition",
                       [f"compare it, e.g. `{shown} > 0`, or name a condition with `let NAME = ... > ...`"])
        return None

    def _kind_of(self, expr: cst.Expr) -> str | None:
        if isinstance(expr, cst.Ref):
            decl = self.names.get(expr.name)
            if decl is not None:
                return "plet" if decl.kind == "let" and decl.is_pred else decl.kind
        return None

    def _broken(self, expr: cst.Pred) -> bool:
        """A name whose declaration failed (to parse or to check): its kind is unknown, so nothing
        about its use is reported (that would only repeat the declaration's error)."""
        return isinstance(expr, cst.Ref) and (self._kind_of(expr) == "broken" or
                                              (expr.name not in self.names and expr.name in self.broken_names))

    def compare(self, left: cst.Expr, op: cst.Name, right: cst.Expr, ctx: Context, span: cst.Span) -> ir.Pred | None:
        """One comparison `left op right`; `span` is the node's (the whole comparison's when it is
        not part of a chain)."""
        # (`_kind_of` inlined for both sides: this is the front end's commonest call, ~5 per rule)
        names = self.names
        kl = kr = None
        if type(left) is cst.Ref:
            decl = names.get(left.name)
            if decl is not None:
                kl = "plet" if decl.kind == "let" and decl.is_pred else decl.kind
        if type(right) is cst.Ref:
            decl = names.get(right.name)
            if decl is not None:
                kr = "plet" if decl.kind == "let" and decl.is_pred else decl.kind
        if kl == "broken" or kr == "broken" or (self.broken_names and (self._broken(left) or self._broken(right))):
            return None  # a variable whose declaration has an error: its kind is unknown
        if "enum" in (kl, kr):
            var, other, opname = (left, right, op.text) if kl == "enum" else (right, left, ir.FLIPPED[op.text])
            return self.enum_compare(var, opname, other, op, ctx, span)  # type: ignore[arg-type]
        if ctx == "constraint" and "control" in (kl, kr):
            ctl, other, opname = (left, right, op.text) if kl == "control" else (right, left, ir.FLIPPED[op.text])
            return self.control_compare(ctl, opname, other, op, span)  # type: ignore[arg-type]
        a = self.linear(left, ctx)
        b = self.linear(right, ctx)
        if a is None or b is None:
            return None
        text = op.text
        if text == "==":
            self._check_point(left, text, right, a, b)
        return ir.Cmp.trusted(expr=a.minus_ir(b), op=text, span=span.to_ir(), text=self._src(span))  # type: ignore[arg-type]

    def _check_point(self, left: cst.Expr, op: str, right: cst.Expr, a: _Lin, b: _Lin) -> None:
        """`x == 30` where x is a real mode variable in [0, 20]: SSC006."""
        if op != "==":
            return
        for var_side, const, const_expr in ((left, b, right), (right, a, left)):
            if isinstance(var_side, cst.Ref) and const.is_const and self._kind_of(var_side) == "real":
                v = self.names[var_side.name].node
                if isinstance(v, ir.RealVar) and not (v.lo <= const.const <= v.hi):
                    self.error(
                        "SSC006",
                        const_expr.span,
                        f"`{self._src(const_expr.span)}` is outside the range of `{v.name}`",
                        [f"`{v.name}` is declared `real [{_q(v.lo)}, {_q(v.hi)}]`"],
                    )

    def enum_compare(self, var: cst.Ref, op: str, other: cst.Expr, op_tok: cst.Name, ctx: Context, span: cst.Span) -> ir.Pred | None:
        node = self.names[var.name].node
        if not isinstance(node, ir.EnumVar):
            return None  # its declaration is broken and already reported
        if op not in ("==", "!="):
            self.error(
                "SSC003",
                op_tok.span,
                f"`{op_tok.text}` is not defined on the enumeration `{var.name}`",
                ["enumerations support `==`, `!=`, `in {...}` and `not in {...}`"],
            )
            return None
        if not isinstance(other, cst.Ref):
            self.error(
                "SSC003",
                other.span,
                f"the enumeration `{var.name}` is compared with a number",
                [f"its members are {_members(node.members)}"],
            )
            return None
        member = self.member(node, other.name, other.span)
        if member is None:
            return None
        members = [member] if op == "==" else [m for m in node.members if m != member]
        return ir.EnumIn.trusted(var=var.name, members=members, span=span.to_ir(), text=self._src(span))

    def member(self, var: ir.EnumVar, name: str, span: cst.Span) -> str | None:
        if name in var.members:
            return name
        decl = self.names.get(name)
        if decl is not None:
            self.error(
                "SSC003",
                span,
                f"the enumeration `{var.name}` can only be compared with its members, not with `{name}`",
                [f"its members are {_members(var.members)}"],
            )
            return None
        self.error(
            "SSC006",
            span,
            f"`{name}` is not a member of `{var.name}`",
            self._suggest(name, var.members) + [f"its members are {_members(var.members)}"],
        )
        return None

    def membership(self, p: cst.Membership, ctx: Context) -> ir.Pred | None:
        span, text = p.span.to_ir(), self._src(p.span)
        kind = self._kind_of(p.subject)
        if self._broken(p.subject):
            return None
        if not p.items.items:
            self.error("SSC008", p.items.span, "empty set `{}`: nothing can be a member")
            return None
        if kind == "enum":
            node = self.names[p.subject.name].node  # type: ignore[union-attr]
            if not isinstance(node, ir.EnumVar):
                return None
            chosen: set[str] = set()
            ok = True
            for item in p.items.items:
                if not isinstance(item, cst.Name):
                    self.error("SSC003", item.span, f"the enumeration `{node.name}` is compared with a number",
                               [f"its members are {_members(node.members)}"])
                    ok = False
                    continue
                m = self.member(node, item.text, item.span)
                if m is None:
                    ok = False
                else:
                    chosen.add(m)
            if not ok:
                return None
            members = [m for m in node.members if (m in chosen) != p.negated]
            return ir.EnumIn.trusted(var=node.name, members=members, span=span, text=text)
        if kind == "control" and ctx == "constraint":
            ctl = self.names[p.subject.name].node  # type: ignore[union-attr]
            if ctl is None:
                return None
            values = self.control_values(ctl, p.items)
            if values is None:
                return None
            if p.negated:
                values = self.others(ctl, values)
            return ir.CtlIn.trusted(control=ctl.name, values=values, span=span, text=text)
        # A real expression in a set of numbers: a disjunction of equalities.
        lin = self.linear(p.subject, ctx)
        if lin is None:
            return None
        parts: list[ir.Pred] = []
        for item in p.items.items:
            if isinstance(item, cst.Name):
                self.error("SSC003", item.span, f"`{self._src(p.subject.span)}` is a number; `{item.text}` is a name",
                           ["`in {A, B}` with names is for enumerated variables"])
                return None
            value = self.number(item.text, item.span)
            if value is None:
                return None
            parts.append(ir.Cmp.trusted(expr=lin.minus_ir(Term.number(value)), op="!=" if p.negated else "==",
                                span=item.span.to_ir(), text=f"{self._src(p.subject.span)} {'!=' if p.negated else '=='} {item.text}"))
        cls = ir.And if p.negated else ir.Or
        return cls.trusted(args=parts, span=span, text=text)
