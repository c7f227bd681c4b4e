"""Front-end checks SSC020..SSC024 and lowering of the safety model (CST -> `numerla_dsl.dynamics_ir`).

It runs after the ruleset has lowered without errors (`frontend.check`), since it resolves names
against the ruleset's mode variables, controls and lets. Like `lower.py` it reports and carries on:
a broken term lowers to None and poisons only its own entry, so one file gives all its errors.

Typing: every lowered term is real, enumerated (with the member list of its enumeration, its value
the member index) or a bare member name whose enumeration the other side of `==` / `!=`, the target
of an update or the other branch of an `if` decides. An update of an enumerated variable from a
choice input with other members (`light' = light_now` where `light_now : {red, yellow, green}`) maps
the members by name.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction

from numerla_dsl import cst, ir
from numerla_dsl import dynamics_ir as D
from numerla_dsl.diagnostics import Diagnostic

_COMMENT = re.compile(r"#[^\n]*")


@dataclass(frozen=True)
class _Typed:
    """A lowered term and its type: `members` None for a real term, else the enumeration's members.
    `member` is set (and term None) for a bare member name not yet tied to an enumeration."""

    term: D.Term | None
    members: tuple[str, ...] | None = None
    member: str | None = None


_REAL = None  # the type of a real term


def has_safety_items(module: cst.Module) -> bool:
    return any(isinstance(item, cst.SAFETY_ITEMS) for item in module.items)


def lower_safety(module: cst.Module, ruleset: ir.RulesetIR, text: str, path: str | None) -> tuple[D.SafetyModel | None, list[Diagnostic]]:
    """The safety model of a parsed file whose ruleset lowered to `ruleset`, and its diagnostics."""
    lowerer = _SafetyLowerer(ruleset, text, path)
    model = lowerer.lower(module)
    return (None if lowerer.diags else model), lowerer.diags


class _SafetyLowerer:
    def __init__(self, ruleset: ir.RulesetIR, text: str, path: str | None):
        self.ir = ruleset
        self.text = text
        self.path = path
        self.diags: list[Diagnostic] = []
        self.mode = {v.name: v for v in ruleset.mode}
        self.controls = {c.name: c for c in ruleset.controls}
        self.lets = {let.name: let for let in ruleset.lets}
        self.inputs: dict[str, D.RealInput | D.ChoiceInput] = {}
        self.defs: dict[str, _Typed] = {}
        self.in_dynamics = False

    # -- reporting ---------------------------------------------------------------------------
    def error(self, code: str, span: cst.Span, message: str, notes: list[str] | None = None) -> None:
        end_line, end_col = span.end_line, span.end_column
        if (end_line, end_col) <= (span.line, span.column):
            end_line, end_col = span.line, span.column + 1
        self.diags.append(
            Diagnostic(code=code, severity="error", message=message, path=self.path, line=span.line, column=span.column,
                       end_line=end_line, end_column=end_col, notes=notes or [])
        )

    def src(self, span: cst.Span) -> str:
        return " ".join(_COMMENT.sub("", self.text[span.start : span.end]).split())

    # -- entry point -----------------------------------------------------------------------------
    def lower(self, module: cst.Module) -> D.SafetyModel:
        dynamics: D.Dynamics | None = None
        first_dynamics: cst.DynamicsDecl | None = None
        lists: dict[str, list[D.StatePred]] = {"init": [], "hazard": [], "safe": [], "invariant": []}
        invariant_names: dict[str, cst.Span] = {}
        for item in module.items:
            if isinstance(item, cst.DynamicsDecl):
                if first_dynamics is not None:
                    self.error("SSC020", item.span, "a second `dynamics` block",
                               [f"the first is at line {first_dynamics.span.line}; put every entry in one block"])
                    continue
                first_dynamics = item
                dynamics = self.dynamics(item)
            elif isinstance(item, cst.StateDecl):
                if item.name is not None:
                    if item.name.text in invariant_names:
                        self.error("SSC023", item.name.span, f"duplicate invariant name `{item.name.text}`",
                                   [f"first defined at line {invariant_names[item.name.text].line}"])
                    invariant_names[item.name.text] = item.name.span
                cond = self.cond(item.pred, state_only=True)
                if cond is not None:
                    lists[item.kind].append(
                        D.StatePred(kind=item.kind, name=item.name.text if item.name else None, cond=cond,
                                    span=item.span.to_ir(), text=self.src(item.pred.span))
                    )
        return D.SafetyModel(dynamics=dynamics, init=lists["init"], hazard=lists["hazard"], safe=lists["safe"],
                             invariants=lists["invariant"])

    # -- the dynamics block ----------------------------------------------------------------------
    def dynamics(self, decl: cst.DynamicsDecl) -> D.Dynamics | None:
        self.in_dynamics = True
        updates: list[D.Update] = []
        updated: dict[str, cst.Span] = {}
        dt: Fraction | None = None
        hold = 1
        ok = True
        for entry in decl.entries:
            name = entry.name
            if isinstance(entry, (cst.DynInput, cst.DynDef)):
                if not self.fresh(name):
                    ok = False
                    continue
            if isinstance(entry, cst.DynInput):
                node = self.input(entry)
                if node is None:
                    ok = False
                else:
                    self.inputs[name.text] = node
            elif isinstance(entry, cst.DynDef):
                typed = self.term(entry.expr)
                if typed is None:
                    ok = False
                    continue
                self.defs[name.text] = typed
                if name.text == "hold":
                    value = self.constant(typed, entry.expr.span, "`hold`")
                    if value is not None and (value.denominator != 1 or value < 1):
                        self.error("SSC020", entry.expr.span, f"`hold` must be a whole number of steps >= 1, got {value}")
                        value = None
                    if value is None:
                        ok = False
                    else:
                        hold = int(value)
                if name.text == "dt":
                    dt = self.constant(typed, entry.expr.span, "`dt`")
                    if dt is not None and dt <= 0:
                        self.error("SSC020", entry.expr.span, f"`dt` must be a positive number of seconds, got {dt}")
                        dt = None
                    if dt is None:
                        ok = False
            else:
                var = self.mode.get(name.text)
                if var is None:
                    what = "an action or param" if name.text in self.controls else "an input" if name.text in self.inputs else None
                    self.error("SSC021", name.span, f"`{name.text}'` updates {what or 'an undeclared name'}; only mode variables have a next value",
                               [f"mode variables are {', '.join(self.mode)}"])
                    ok = False
                    continue
                if name.text in updated:
                    self.error("SSC023", name.span, f"`{name.text}` is updated twice", [f"first updated at line {updated[name.text].line}"])
                    ok = False
                    continue
                updated[name.text] = name.span
                update = self.update(entry, var)
                if update is None:
                    ok = False
                else:
                    updates.append(update)
        self.in_dynamics = False
        if dt is None and "dt" not in self.defs and ok:
            self.error("SSC020", decl.span, "the `dynamics` block does not set its step `dt`",
                       ["add `dt = 0.1` (seconds between two decisions)"])
            ok = False
        if not ok or dt is None:
            return None
        return D.Dynamics(dt=dt, hold=hold, inputs=list(self.inputs.values()), updates=updates, span=decl.span.to_ir())

    def fresh(self, name: cst.Name) -> bool:
        clash = ("a mode variable" if name.text in self.mode else "an action or param" if name.text in self.controls
                 else "a `let`" if name.text in self.lets else "an input" if name.text in self.inputs
                 else "a definition" if name.text in self.defs else None)
        if clash is None:
            return True
        self.error("SSC023", name.span, f"`{name.text}` is already defined as {clash}",
                   ["names of inputs and definitions in `dynamics` must be new"])
        return False

    def input(self, entry: cst.DynInput) -> D.RealInput | D.ChoiceInput | None:
        span = entry.span.to_ir()
        if isinstance(entry.domain, cst.RealDomain):
            lo, hi = entry.domain.lo.value, entry.domain.hi.value
            if lo > hi:
                self.error("SSC020", entry.domain.span, f"inverted range of the input `{entry.name.text}`",
                           [f"write `real [{entry.domain.hi.text}, {entry.domain.lo.text}]`"])
                return None
            return D.RealInput(name=entry.name.text, lo=lo, hi=hi, span=span)
        names = [i.text for i in entry.domain.items if isinstance(i, cst.Name)]
        if not entry.domain.items or len(names) != len(entry.domain.items) or len(set(names)) != len(names):
            self.error("SSC022", entry.domain.span, f"the choice input `{entry.name.text}` needs distinct member names",
                       ["write `NAME : {A, B}`; for a number in a range write `NAME : real [LO, HI]`"])
            return None
        return D.ChoiceInput(name=entry.name.text, members=names, span=span)

    def update(self, entry: cst.DynNext | cst.DynNextIn, var: ir.RealVar | ir.EnumVar) -> D.Update | None:
        span, text = entry.span.to_ir(), self.src(entry.span)
        if isinstance(entry, cst.DynNextIn):
            if not isinstance(var, ir.EnumVar):
                self.error("SSC022", entry.items.span, f"`{var.name}` is real: write `{var.name}' = EXPR`, with an input for a range")
                return None
            indices: list[int] = []
            for item in entry.items.items:
                if not isinstance(item, cst.Name) or item.text not in var.members:
                    self.error("SSC022", item.span, f"`{item.text}` is not a member of `{var.name}`",
                               [f"members are {', '.join(var.members)}"])
                    return None
                indices.append(var.members.index(item.text))
            return D.Update(var=var.name, members=sorted(set(indices)), span=span, text=text)
        typed = self.term(entry.expr)
        if typed is None:
            return None
        if isinstance(var, ir.RealVar):
            if typed.members is not None or typed.member is not None:
                self.error("SSC022", entry.expr.span, f"`{var.name}` is real, but `{self.src(entry.expr.span)}` is a member of an enumeration")
                return None
            return D.Update(var=var.name, term=typed.term, span=span, text=text)
        term = self.as_enum(typed, tuple(var.members), entry.expr.span)
        return None if term is None else D.Update(var=var.name, term=term, span=span, text=text)

    def as_enum(self, typed: _Typed, members: tuple[str, ...], span: cst.Span) -> D.Term | None:
        """The term as an index into `members` (mapping another enumeration's members by name)."""
        if typed.member is not None:
            if typed.member not in members:
                self.error("SSC022", span, f"`{typed.member}` is not one of {', '.join(members)}")
                return None
            return D.EnumConst(index=members.index(typed.member))
        if typed.members is None:
            self.error("SSC022", span, f"`{self.src(span)}` is a number where a member of {{{', '.join(members)}}} is needed")
            return None
        if typed.members == members:
            return typed.term
        missing = [m for m in typed.members if m not in members]
        if missing:
            self.error("SSC022", span, f"`{self.src(span)}` may be `{missing[0]}`, which is not one of {', '.join(members)}")
            return None
        assert typed.term is not None
        out: D.Term = D.EnumConst(index=members.index(typed.members[-1]))
        for k in range(len(typed.members) - 2, -1, -1):
            out = D.Ite(cond=D.EnumIs(term=typed.term, indices=[k]), then=D.EnumConst(index=members.index(typed.members[k])), other=out)
        return out

    # -- terms -------------------------------------------------------------------------------------
    def constant(self, typed: _Typed, span: cst.Span, what: str) -> Fraction | None:
        from numerla_dsl.verify.evaluate import evaluate_term

        if typed.members is not None or typed.member is not None or typed.term is None or _has_var(typed.term):
            self.error("SSC020", span, f"{what} must be a number (a constant expression)")
            return None
        return Fraction(evaluate_term(typed.term, {}))

    def term(self, e: cst.DynExpr) -> _Typed | None:
        if isinstance(e, cst.Number):
            return _Typed(D.Num(value=Fraction(e.text)))
        if isinstance(e, cst.Ref):
            return self.ref(e)
        if isinstance(e, cst.Signed):
            inner = self.real(e.arg)
            if inner is None:
                return None
            return _Typed(D.Mul(args=[D.Num(value=Fraction(-1)), inner]) if e.sign == "-" else inner)
        if isinstance(e, cst.Sum):
            parts = [self.real(e.first)] + [self.real(t) for _, t in e.rest]
            if any(p is None for p in parts):
                return None
            args = [parts[0]] + [p if op == "+" else D.Mul(args=[D.Num(value=Fraction(-1)), p]) for (op, _), p in zip(e.rest, parts[1:])]
            return _Typed(D.Add(args=args))  # type: ignore[arg-type]
        if isinstance(e, cst.Product):
            acc = self.real(e.first)
            args = [acc]
            for op, f in e.rest:
                t = self.real(f)
                if t is None or acc is None:
                    acc = None
                    continue
                if op == "*":
                    args.append(t)
                    continue
                if _has_var(t):
                    self.error("SSC024", f.span, f"division by `{self.src(f.span)}`, which depends on the state",
                               ["divide only by a number; write a piecewise `if` for a divisor that takes a few values"])
                    acc = None
                    continue
                from numerla_dsl.verify.evaluate import evaluate_term

                divisor = Fraction(evaluate_term(t, {}))
                if divisor == 0:
                    self.error("SSC024", f.span, "division by zero")
                    acc = None
                    continue
                args.append(D.Num(value=1 / divisor))
            if acc is None:
                return None
            return _Typed(D.Mul(args=args))  # type: ignore[arg-type]
        if isinstance(e, cst.DynIf):
            cond = self.cond(e.cond, state_only=False)
            then, other = self.term(e.then), self.term(e.other)
            if cond is None or then is None or other is None:
                return None
            return self.ite(cond, then, other, e)
        power, call = getattr(cst, "Power", None), getattr(cst, "Call", None)  # language v2
        if power is not None and isinstance(e, power):
            base = self.real(e.base)
            n = Fraction(e.exponent.text)
            if base is None:
                return None
            if n.denominator != 1 or not 1 <= n <= 16:
                self.error("SSC024", e.exponent.span, f"the exponent `{e.exponent.text}` must be a whole number from 1 to 16")
                return None
            return _Typed(D.Mul(args=[base] * int(n)))
        if call is not None and isinstance(e, call):
            args = [self.real(a) for a in e.args]
            fn = e.name.text
            if any(a is None for a in args):
                return None
            if fn == "abs" and len(args) == 1:
                return _Typed(_abs(args[0]))
            if fn in ("min", "max") and len(args) >= 2:
                return _Typed(_fold(fn, args))
            self.error("SSC024", e.span, f"`{fn}(...)` with {len(args)} argument(s) is not supported in the safety model",
                       ["`min(a, b, ...)` and `max(a, b, ...)` take two or more arguments, `abs(a)` one"])
            return None
        self.error("SSC024", e.span, f"`{self.src(e.span)}` is not supported in the safety model",
                   ["terms are numbers, names, + - * / (by a number), powers, min/max/abs and `if ... then ... else ...`"])
        return None

    def ite(self, cond: D.Cond, then: _Typed, other: _Typed, e: cst.DynIf) -> _Typed | None:
        if then.members is None and then.member is None and other.members is None and other.member is None:
            return _Typed(D.Ite(cond=cond, then=then.term, other=other.term))  # type: ignore[arg-type]
        wanted = [v for x in (then, other) for v in ((x.member,) if x.member is not None else x.members or ())]
        candidates = [m for m in (then.members, other.members) if m is not None] + self.member_lists()
        members = next((m for m in candidates if all(v in m for v in wanted)), None)
        if members is None:
            self.error("SSC022", e.span, f"the branches of `{self.src(e.span)}` are not members of one enumeration")
            return None
        a = self.as_enum(then, members, e.then.span)
        b = self.as_enum(other, members, e.other.span)
        if a is None or b is None:
            return None
        return _Typed(D.Ite(cond=cond, then=a, other=b), members=members)

    def real(self, e: cst.DynExpr) -> D.Term | None:
        typed = self.term(e)
        if typed is None:
            return None
        if typed.members is not None or typed.member is not None:
            self.error("SSC022", e.span, f"`{self.src(e.span)}` is a member of an enumeration, not a number",
                       ["compare it instead: `light == red`"])
            return None
        return typed.term

    def ref(self, e: cst.Ref, state_only: bool = False) -> _Typed | None:
        name = e.name
        if name in self.mode:
            v = self.mode[name]
            return _Typed(D.Var(name=name, role="mode"), tuple(v.members) if isinstance(v, ir.EnumVar) else None)
        if name in self.lets:
            let = self.lets[name]
            if getattr(let, "expr", None) is None:  # (v2) a named predicate: only a condition
                self.error("SSC022", e.span, f"`{name}` is a condition (a named predicate), not a number")
                return None
            return _Typed(expr_term(let.expr))
        if not self.in_dynamics or state_only:
            if name in self.controls or name in self.inputs or name in self.defs:
                self.error("SSC021", e.span, f"`{name}` cannot appear in `init`, `hazard`, `safe` or `invariant`",
                           ["these are sets of modes: use mode variables and lets only"])
                return None
        else:
            if name in self.defs:
                return self.defs[name]
            if name in self.inputs:
                node = self.inputs[name]
                return _Typed(D.Var(name=name, role="input"), tuple(node.members) if isinstance(node, D.ChoiceInput) else None)
            if name in self.controls:
                c = self.controls[name]
                return _Typed(D.Var(name=name, role="control"), tuple(c.choices) if isinstance(c, ir.SymbolicChoice) else None)
        if any(name in ms for ms in self.member_lists()):
            return _Typed(None, member=name)
        self.error("SSC021", e.span, f"undefined name `{name}` in the safety model",
                   ["names are mode variables, lets, and in `dynamics` also actions, params, inputs and earlier definitions"])
        return None

    def member_lists(self) -> list[tuple[str, ...]]:
        lists = [tuple(v.members) for v in self.mode.values() if isinstance(v, ir.EnumVar)]
        lists += [tuple(c.choices) for c in self.controls.values() if isinstance(c, ir.SymbolicChoice)]
        lists += [tuple(i.members) for i in self.inputs.values() if isinstance(i, D.ChoiceInput)]
        return lists

    # -- conditions --------------------------------------------------------------------------------
    def cond(self, p: cst.Pred, state_only: bool) -> D.Cond | None:
        if isinstance(p, cst.BoolLit):
            return D.Bool(value=p.value)
        if isinstance(p, cst.NotP):
            arg = self.cond(p.arg, state_only)
            return None if arg is None else D.Neg(arg=arg)
        if isinstance(p, (cst.AndP, cst.OrP)):
            args = [self.cond(a, state_only) for a in p.args]
            if any(a is None for a in args):
                return None
            return D.All(args=args) if isinstance(p, cst.AndP) else D.Any_(args=args)  # type: ignore[arg-type]
        if isinstance(p, cst.Implies):
            a, b = self.cond(p.left, state_only), self.cond(p.right, state_only)
            return None if a is None or b is None else D.Any_(args=[D.Neg(arg=a), b])
        if isinstance(p, cst.Compare):
            sides = [self.operand(o, state_only) for o in p.operands]
            if any(s is None for s in sides):
                return None
            parts: list[D.Cond] = []
            for k, op in enumerate(p.ops):
                c = self.compare(sides[k], op.text, sides[k + 1], p)  # type: ignore[arg-type]
                if c is None:
                    return None
                parts.append(c)
            return parts[0] if len(parts) == 1 else D.All(args=parts)
        if isinstance(p, cst.Membership):
            subject = self.operand(p.subject, state_only)
            if subject is None:
                return None
            alternatives: list[D.Cond] = []
            for item in p.items.items:
                value = _Typed(None, member=item.text) if isinstance(item, cst.Name) else _Typed(D.Num(value=item.value))
                c = self.compare(subject, "==", value, p)
                if c is None:
                    return None
                alternatives.append(c)
            inside = D.Any_(args=alternatives)
            return D.Neg(arg=inside) if p.negated else inside
        if isinstance(p, cst.Ref) and p.name in self.lets and getattr(self.lets[p.name], "pred", None) is not None:
            return pred_cond(self.ir, self.lets[p.name].pred)  # (v2) a named predicate used by its name
        self.error("SSC024", p.span, f"`{self.src(p.span)}` is not a condition the safety model supports")
        return None

    def operand(self, e: cst.Expr, state_only: bool) -> _Typed | None:
        if state_only:
            saved, self.in_dynamics = self.in_dynamics, False
            try:
                return self.term(e)
            finally:
                self.in_dynamics = saved
        return self.term(e)

    def compare(self, a: _Typed, op: str, b: _Typed, p: cst.Pred) -> D.Cond | None:
        enum_a = a.members is not None or a.member is not None
        enum_b = b.members is not None or b.member is not None
        if not enum_a and not enum_b:
            return D.Compare(left=a.term, op=op, right=b.term)  # type: ignore[arg-type]
        if op not in ("==", "!="):
            self.error("SSC022", p.span, f"`{op}` on members of an enumeration; only `==`, `!=`, `in` compare them")
            return None
        if enum_a != enum_b:
            self.error("SSC022", p.span, f"`{self.src(p.span)}` compares a member of an enumeration with a number")
            return None
        if a.members is None and b.members is None:
            self.error("SSC022", p.span, f"`{self.src(p.span)}` compares two member names; compare a variable with a member")
            return None
        if a.members is None:
            a, b = b, a
        members = a.members
        assert members is not None and a.term is not None
        if b.member is not None:
            if b.member not in members:
                self.error("SSC022", p.span, f"`{b.member}` is not one of {', '.join(members)}")
                return None
            same: D.Cond = D.EnumIs(term=a.term, indices=[members.index(b.member)])
        else:
            assert b.members is not None and b.term is not None
            pairs = [(i, b.members.index(m)) for i, m in enumerate(members) if m in b.members]
            same = D.Any_(args=[D.All(args=[D.EnumIs(term=a.term, indices=[i]), D.EnumIs(term=b.term, indices=[j])]) for i, j in pairs])
        return same if op == "==" else D.Neg(arg=same)


def _has_var(t: D.Term) -> bool:
    if isinstance(t, D.Var):
        return True
    if isinstance(t, (D.Add, D.Mul)):
        return any(_has_var(a) for a in t.args)
    if isinstance(t, D.Ite):
        return True  # a condition is about the state (constant conditions are not worth folding)
    return False


def _abs(t: D.Term) -> D.Term:
    return D.Ite(cond=D.Compare(left=t, op=">=", right=D.Num(value=Fraction(0))), then=t,
                 other=D.Mul(args=[D.Num(value=Fraction(-1)), t]))


def _fold(fn: str, args: list[D.Term]) -> D.Term:
    out = args[0]
    for a in args[1:]:
        out = D.Ite(cond=D.Compare(left=out, op="<=" if fn == "min" else ">=", right=a), then=out, other=a)
    return out


def expr_term(e) -> D.Term:
    """An IR expression (`ir.Linear`, or language v2's polynomial with min/max/abs calls) as a term."""
    if isinstance(e, ir.Linear):
        return _linear(e)
    args: list[D.Term] = []
    for m in e.terms:
        factors: list[D.Term] = []
        for f in m.factors:
            if isinstance(f, str):
                factors.append(D.Var(name=f, role="mode"))
            else:
                inner = [expr_term(a) for a in f.args]
                factors.append(_abs(inner[0]) if f.fn == "abs" else _fold(f.fn, inner))
        args.append(D.Mul(args=[D.Num(value=m.coeff), *factors]))
    args.append(D.Num(value=e.const))
    return D.Add(args=args)


def pred_cond(ruleset: ir.RulesetIR, p) -> D.Cond:
    """A ruleset predicate over the mode (`ir.Pred`) as a safety-model condition."""
    if isinstance(p, ir.Const):
        return D.Bool(value=p.value)
    if isinstance(p, ir.Cmp):
        return D.Compare(left=expr_term(p.expr), op=p.op, right=D.Num(value=Fraction(0)))
    if isinstance(p, ir.EnumIn):
        members = ruleset.mode_var(p.var).members
        return D.EnumIs(term=D.Var(name=p.var, role="mode"), indices=[members.index(m) for m in p.members])
    if isinstance(p, ir.And):
        return D.All(args=[pred_cond(ruleset, a) for a in p.args])
    if isinstance(p, ir.Or):
        return D.Any_(args=[pred_cond(ruleset, a) for a in p.args])
    if isinstance(p, ir.Not):
        return D.Neg(arg=pred_cond(ruleset, p.arg))
    raise TypeError(f"not a condition on the mode: {type(p).__name__}")


def _linear(lin: ir.Linear) -> D.Term:
    args: list[D.Term] = [D.Mul(args=[D.Num(value=c), D.Var(name=v, role="mode")]) for v, c in lin.coeffs.items()]
    args.append(D.Num(value=lin.const))
    return D.Add(args=args)
