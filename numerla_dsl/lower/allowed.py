"""Lowering allowed sets: control values and bounds, the fallback, forbids and requirements
(checks SSC006 and the control errors).
"""

from __future__ import annotations

from fractions import Fraction

from numerla_dsl import cst, ir
from numerla_dsl.nonlinear import constant_value
from numerla_dsl.lower.scope import _choices, _q


class AllowedSetLowering:
    """Allowed sets, the fallback, forbids, requirements (a mixin of `Lowerer`)."""

    # -- controls ---------------------------------------------------------------------------
    def control_values(self, ctl, lit: cst.SetLit) -> list[Fraction | str] | None:
        """The written members of a set about a discrete control, in declaration order."""
        if isinstance(ctl, ir.Interval):
            self.error(
                "SSC003",
                lit.span,
                f"`in {{...}}` needs a discrete control; `{ctl.name}` is an interval `real [{_q(ctl.lo)}, {_q(ctl.hi)}]`",
                [f"use comparisons, e.g. `{ctl.name} <= {_q(ctl.hi)}`"],
            )
            return None
        if not lit.items:
            self.error("SSC008", lit.span, "empty set `{}`: nothing can be a member")
            return None
        chosen: list[Fraction | str] = []
        ok = True
        for item in lit.items:
            value = self.control_value(ctl, item)
            if value is None:
                ok = False
            else:
                chosen.append(value)
        if not ok:
            return None
        return self.in_order(ctl, chosen)

    # A discrete control's choices compared by key (the name, or a number's numerator and
    # denominator): Fraction's == is Python code, and a set was compared with every choice,
    # choices x members times per constraint.
    def _choice_keys(self, ctl) -> dict:
        keys = self.choice_keys.get(ctl.name)
        if keys is None:
            keys = self.choice_keys[ctl.name] = {_key(c): c for c in ctl.choices}
        return keys

    def in_order(self, ctl, values: list) -> list:
        """The choices of `ctl` among `values`, in declaration order."""
        wanted = {_key(v) for v in values}
        return [c for k, c in self._choice_keys(ctl).items() if k in wanted]

    def others(self, ctl, values: list) -> list:
        """The choices of `ctl` not among `values`, in declaration order."""
        unwanted = {_key(v) for v in values}
        return [c for k, c in self._choice_keys(ctl).items() if k not in unwanted]

    def control_value(self, ctl, item: cst.SetItem, code: str = "SSC006") -> Fraction | str | None:
        if isinstance(item, cst.Name):
            return self.check_value(ctl, item.text, item.text, item.span, code)
        value = self.number(item.text, item.span)
        return None if value is None else self.check_value(ctl, value, item.text, item.span, code)

    def check_value(self, ctl, value: Fraction | str, shown: str, span: cst.Span, code: str = "SSC006") -> Fraction | str | None:
        """`value` for the control `ctl`: of the right kind (SSC003) and inside its domain (`code`)."""
        symbolic = isinstance(ctl, ir.SymbolicChoice)
        if isinstance(value, str) != symbolic:
            kind = "names" if symbolic else "numbers"
            self.error("SSC003", span, f"`{ctl.name}` takes {kind}; `{shown}` is not one",
                       [f"its choices are {_choices(ctl)}"] if not isinstance(ctl, ir.Interval) else [])
            return None
        if isinstance(ctl, ir.Interval):
            if not (ctl.lo <= value <= ctl.hi):  # type: ignore[operator]
                self.error(code, span, f"`{shown}` is outside the range of `{ctl.name}`",
                           [f"`{ctl.name}` is declared `real [{_q(ctl.lo)}, {_q(ctl.hi)}]`"])
                return None
            return value
        if _key(value) not in self._choice_keys(ctl):
            notes = self._suggest(str(value), [str(c) for c in ctl.choices]) if symbolic else []
            self.error(code, span, f"`{shown}` is not a choice of `{ctl.name}`", notes + [f"its choices are {_choices(ctl)}"])
            return None
        return value

    def control_compare(self, ctl_ref: cst.Ref, op: str, other: cst.Expr, op_tok: cst.Name, span: cst.Span) -> ir.Pred | None:
        """A comparison about a control inside a `require` constraint -> CtlCmp / CtlIn."""
        ctl = self.names[ctl_ref.name].node
        if ctl is None:
            return None
        ispan, text = span.to_ir(), self._src(span)
        if isinstance(ctl, ir.SymbolicChoice):
            if op not in ("==", "!=") or not isinstance(other, cst.Ref):
                self.error("SSC003", op_tok.span if op not in ("==", "!=") else other.span,
                           f"`{ctl.name}` takes names; compare it with `==`, `!=` or `in {{...}}`",
                           [f"its choices are {_choices(ctl)}"])
                return None
            value = self.check_value(ctl, other.name, other.name, other.span)
            if value is None:
                return None
            values = [value] if op == "==" else self.others(ctl, [value])
            return ir.CtlIn.trusted(control=ctl.name, values=values, span=ispan, text=text)
        bound = self.linear(other, "bound")
        if bound is None:
            return None
        return ir.CtlCmp.trusted(control=ctl.name, op=op, bound=bound.to_ir(), span=ispan, text=text)  # type: ignore[arg-type]

    def allowed(self, allow: cst.Allowed) -> ir.AllowSet | None:
        if self.shared is not None:  # (a rule family's: see `_shared`)
            return self._shared(allow, self._allowed)
        return self._allowed(allow)

    def _allowed(self, allow: cst.Allowed) -> ir.AllowSet | None:
        span, text = allow.span.to_ir(), self._src(allow.span)
        if isinstance(allow, cst.AllowAll):
            return ir.AllowSet.trusted(constraints=[], span=span, text=text)
        out: list[ir.Member | ir.Bound] = []
        ok = True
        for c in allow.constraints:
            got = self.allow_constraint(c)
            if got is None:
                ok = False
            else:
                out.extend(got)
        return ir.AllowSet.trusted(constraints=out, span=span, text=text) if ok else None

    def _not_a_control(self, expr: cst.Expr, span: cst.Span) -> None:
        kind = self._kind_of(expr)
        shown = self._src(expr.span)
        if kind in ("real", "enum"):
            self.error("SSC003", expr.span,
                       f"the mode variable `{shown}` cannot be constrained in an allowed set",
                       ["an allowed set constrains actions and params; put conditions on the mode in `when`"])
        elif kind in ("let", "plet"):
            self.error("SSC003", expr.span, f"the let `{shown}` cannot be constrained in an allowed set",
                       ["an allowed set constrains actions and params"])
        elif kind == "broken" or (isinstance(expr, cst.Ref) and expr.name in self.broken_names):
            pass  # already reported
        elif isinstance(expr, cst.Ref):
            controls = [n for n, d in self.names.items() if d.kind == "control"]
            self.error("SSC002", expr.span, f"undefined name `{shown}`", self._suggest(shown, controls) or self._suggest(shown, list(self.names)))
        else:
            self.error("SSC003", span, f"`{self._src(span)}` does not constrain an action or param",
                       ["each constraint is `NAME in {...}`, `NAME not in {...}`, `NAME == V`, `NAME != V` or `NAME CMP LINEAR`"])

    def allow_constraint(self, c: cst.Pred) -> list[ir.Member | ir.Bound] | None:
        if isinstance(c, cst.Membership):
            if self._broken(c.subject):
                return None
            if self._kind_of(c.subject) != "control":
                self._not_a_control(c.subject, c.span)
                return None
            ctl = self.names[c.subject.name].node  # type: ignore[union-attr]
            if ctl is None:
                return None
            values = self.control_values(ctl, c.items)
            if values is None:
                return None
            if c.negated:
                values = self.others(ctl, values)
            return [ir.Member.trusted(control=ctl.name, values=values, span=c.span.to_ir(), text=self._src(c.span))]
        assert isinstance(c, cst.Compare)
        out: list[ir.Member | ir.Bound] = []
        for i, op_tok in enumerate(c.ops):
            left, right = c.operands[i], c.operands[i + 1]
            pspan = left.span.cover(right.span)
            if self._broken(left) or self._broken(right):
                return None
            if self._kind_of(left) == "control":
                ctl_ref, other, op = left, right, op_tok.text
            elif self._kind_of(right) == "control":
                ctl_ref, other, op = right, left, ir.FLIPPED[op_tok.text]
            else:
                self._not_a_control(left, pspan)
                return None
            got = self.control_bound(ctl_ref, op, other, op_tok, pspan if len(c.ops) > 1 else c.span)  # type: ignore[arg-type]
            if got is None:
                return None
            out.append(got)
        return out

    def control_bound(self, ctl_ref: cst.Ref, op: str, other: cst.Expr, op_tok: cst.Name, span: cst.Span) -> ir.Member | ir.Bound | None:
        ctl = self.names[ctl_ref.name].node
        if ctl is None:
            return None
        ispan, text = span.to_ir(), self._src(span)
        if self._kind_of(other) == "control":
            self.error("SSC003", other.span, f"`{ctl.name}` is compared with another control `{self._src(other.span)}`",
                       ["a bound may use mode variables and numbers only"])
            return None
        if isinstance(ctl, ir.SymbolicChoice):
            if op not in ("==", "!="):
                self.error("SSC003", op_tok.span, f"`{op_tok.text}` is not defined on the symbolic {ctl.role} `{ctl.name}`",
                           [f"use `==`, `!=`, `in {{...}}` or `not in {{...}}`; its choices are {_choices(ctl)}"])
                return None
            if not isinstance(other, cst.Ref):
                self.error("SSC003", other.span, f"`{ctl.name}` takes names, not numbers", [f"its choices are {_choices(ctl)}"])
                return None
            if other.name in self.names and other.name not in ctl.choices:
                self.error("SSC003", other.span, f"`{ctl.name}` is compared with `{other.name}`, which is not one of its choices but a declared name",
                           [f"its choices are {_choices(ctl)}"])
                return None
            value = self.check_value(ctl, other.name, other.name, other.span)
            if value is None:
                return None
            values = [value] if op == "==" else self.others(ctl, [value])
            return ir.Member.trusted(control=ctl.name, values=values, span=ispan, text=text)
        bound = self.linear(other, "bound")
        if bound is None:
            return None
        if op == "!=":
            if isinstance(ctl, ir.NumericChoice) and bound.is_const:
                value = self.check_value(ctl, bound.const, self._src(other.span), other.span)
                if value is None:
                    return None
                return ir.Member.trusted(control=ctl.name, values=self.others(ctl, [value]), span=ispan, text=text)
            self.error("SSC003", op_tok.span,
                       f"`!=` on `{ctl.name}` is not allowed here" + (" (an interval minus a point is not an interval)" if isinstance(ctl, ir.Interval) else " (the value depends on the mode)"),
                       ["use `<` / `>` bounds" if isinstance(ctl, ir.Interval) else "use `not in {...}` with numbers"])
            return None
        if op == "==" and bound.is_const:
            value = self.check_value(ctl, bound.const, self._src(other.span), other.span)
            if value is None:
                return None
            if isinstance(ctl, ir.NumericChoice):
                return ir.Member.trusted(control=ctl.name, values=[value], span=ispan, text=text)
        return ir.Bound.trusted(control=ctl.name, op=op, bound=bound.to_ir(), span=ispan, text=text)  # type: ignore[arg-type]

    # -- fallback and requirements ----------------------------------------------------------
    def fallback(self, decl: cst.FallbackDecl, controls: list) -> ir.Fallback | None:
        values: dict[str, Fraction | str] = {}
        seen: dict[str, cst.Span] = {}
        ok = True
        for item in decl.items:
            name = item.name.text
            if name in seen:
                self.error("SSC005", item.name.span, f"`{name}` is given twice in the fallback", [f"first given at column {seen[name].column}"])
                ok = False
                continue
            seen[name] = item.name.span
            kind = self.names[name].kind if name in self.names else None
            if kind is None and name in self.broken_names:
                ok = False
                continue
            if kind is None:
                self.error("SSC002", item.name.span, f"undefined name `{name}`",
                           self._suggest(name, [c.name for c in controls]))
                ok = False
                continue
            if kind == "broken":
                ok = False
                continue
            if kind != "control":
                self.error("SSC003", item.name.span, f"`{name}` is not an action or param; the fallback sets controls only")
                ok = False
                continue
            ctl = self.names[name].node
            if ctl is None:
                ok = False
                continue
            value = self.control_value(ctl, item.value, code="SSC007")
            if value is None:
                ok = False
                continue
            values[name] = value
        missing = [c.name for c in controls if c.name not in seen]
        if missing:
            self.error(
                "SSC007",
                decl.span,
                "the fallback gives no value for " + ", ".join(f"`{m}`" for m in missing),
                ["the fallback needs one value for every action and param"],
            )
            ok = False
        return ir.Fallback.trusted(values=values, span=decl.span.to_ir()) if ok else None

    def forbid(self, decl: cst.ForbidDecl) -> ir.Forbid | None:
        """(v2) A forbid: its condition, and the complement of each forbidden constraint."""
        when = self.pred(decl.when, "when") if decl.when is not None else ir.Const.trusted(value=True, text="true")
        allowed: list[ir.Member | ir.Bound] = []
        ok = when is not None
        for c in decl.constraints:
            got = self.allow_constraint(c)
            if got is None:
                ok = False
                continue
            rest = self.complement(c, got)
            if rest is None:
                ok = False
            else:
                allowed.extend(rest)
        if not ok:
            return None
        first, last = decl.constraints[0].span, decl.constraints[-1].span
        aspan = first.cover(last)
        return ir.Forbid.trusted(name=decl.name.text, description=decl.description, when=when,  # type: ignore[arg-type]
                         allow=ir.AllowSet.trusted(constraints=allowed, span=aspan.to_ir(), text=self._src(aspan)),
                         span=decl.span.to_ir(), text=self._src(decl.span))

    def complement(self, c: cst.Pred, parts: list[ir.Member | ir.Bound]) -> list[ir.Member | ir.Bound] | None:
        """What stays allowed when the constraint `c` (lowered to `parts`) is forbidden."""
        ctl = self.names[parts[0].control].node
        span, text = c.span.to_ir(), f"not ({self._src(c.span)})"
        if isinstance(ctl, (ir.NumericChoice, ir.SymbolicChoice)):
            static = all(isinstance(p, ir.Member) or constant_value(p.bound) is not None for p in parts)
            if static:  # a fixed set of choices: its complement
                kept = [v for v in ctl.choices if not all(_member_allows(p, v) for p in parts)]
                return [ir.Member.trusted(control=ctl.name, values=kept, span=span, text=text)]
        if len(parts) == 1 and isinstance(parts[0], ir.Bound) and parts[0].op != "==":
            b = parts[0]
            return [ir.Bound.trusted(control=b.control, op=ir.NEGATED[b.op], bound=b.bound, span=span, text=text)]  # type: ignore[arg-type]
        why = ("the rest of an interval around a point or a band is not an interval" if isinstance(ctl, ir.Interval)
               else "a band that moves with the mode has no fixed complement")
        self.error("SSC003", c.span, f"`{self._src(c.span)}` cannot be forbidden: {why}",
                   ["forbid one side at a time (`forbid f: a > HI` and `forbid g: a < LO`), or forbid listed choices"])
        return None

    def require(self, decl: cst.RequireDecl) -> ir.Require | None:
        self.rule_name = None
        p = decl.pred
        if isinstance(p, cst.Implies):
            cond = self.pred(p.left, "require")
            constraint = self.pred(p.right, "constraint")
        else:
            # `require NAME: CONSTRAINT` holds in every mode.
            cond = ir.Const.trusted(value=True, span=p.span.to_ir(), text="true")
            constraint = self.pred(p, "constraint")
        if cond is None or constraint is None:
            return None
        return ir.Require.trusted(name=decl.name.text, pred=cond, constraint=constraint, span=decl.span.to_ir())



def _key(v: Fraction | str) -> object:
    return v if isinstance(v, str) else (v.numerator, v.denominator)


def _member_allows(p: ir.Member | ir.Bound, v: Fraction | str) -> bool:
    """A fixed constraint (a member list, or a bound that does not move) holds for the choice v."""
    if isinstance(p, ir.Member):
        return v in p.values
    value = constant_value(p.bound)
    return not isinstance(v, str) and value is not None and ir.COMPARE[p.op](v, value)
