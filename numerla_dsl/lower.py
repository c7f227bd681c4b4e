"""Front-end checks SSC002..SSC008 and lowering of the CST to the IR (`numerla_dsl.ir`).

Every check reports and carries on, so one file gives all its front-end errors: a broken
expression lowers to `None`, which silently poisons only the item it belongs to. The IR is
built only when there are no errors. Numbers are exact: `Fraction` of the decimal text, never a
float. The conventions of the IR (lets inlined, `expr OP 0`, complements for `!=` / `not in` on
enumerations, `=>` as `Or(Not a, b)`, chains as `And`) are applied here; see `ir.py`.
"""

from __future__ import annotations

import difflib
import itertools
import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

from numerla_dsl import cst, ir
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.nonlinear import MAX_DEGREE, MAX_TERMS, Term, constant_value

Context = Literal["when", "let", "assume", "require", "constraint", "bound"]
_CONTEXT_WORDS = {
    "when": "a `when`",
    "let": "a `let`",
    "assume": "an `assume`",
    "require": "the condition of a `require`",
    "bound": "the bound of an allowed-set constraint",
    "constraint": "a `require` constraint",
}
_NUMBER = re.compile(r"^[+-]?(?P<mant>\d*\.?\d*)(?:[eE](?P<exp>[+-]?\d+))?$")
_COMMENT = re.compile(r"#[^\n]*")
MAX_INSTANCES = 10000  # rules one family may stand for
MAX_DIGITS = 50
MAX_EXPONENT = 50


_Lin = Term  # a lowered expression: an exact polynomial (linear in version-1 files)
_FUNCTIONS = {"min": "two or more", "max": "two or more", "abs": "one"}
_NONLINEAR_HELP = ("allowed: sums, products and whole powers (`v^2`) of mode variables and lets, "
                   "`min(...)`, `max(...)`, `abs(...)`, and division by a non-zero number")


@dataclass
class _Decl:
    kind: str  # "real", "enum", "control", "let"
    name: str
    span: cst.Span
    node: object = None  # the IR node (RealVar, EnumVar, Control), the let's Term or its ir.Pred (None if broken)
    order: int = 0  # item index, for "let used before it is defined"
    is_pred: bool = False  # (v2) a named predicate `let p = x > 1 and ...`


class Lowerer:
    def __init__(self, text: str, path: str | None, broken_names: set[str] | None = None,
                 broken_items: set[str] | None = None):
        self.broken_names = broken_names or set()
        self.broken_items = broken_items or set()
        self.text = text
        self.path = path
        self.diags: list[Diagnostic] = []
        self.names: dict[str, _Decl] = {}
        self.member_of: dict[str, list[str]] = {}  # enum member -> the enum variables having it
        self.item_index = 0
        self.rule_name: str | None = None
        self.index_values: dict[str, Fraction] = {}  # (v2) the indices of the family instance being lowered

    # -- reporting --------------------------------------------------------------------------
    def error(self, code: str, span: cst.Span, message: str, notes: list[str] | None = None) -> None:
        end_line, end_col = span.end_line, span.end_column
        if (end_line, end_col) <= (span.line, span.column):
            end_line, end_col = span.line, span.column + 1
        self.diags.append(
            Diagnostic(
                code=code,
                severity="error",
                message=message,
                path=self.path,
                line=span.line,
                column=span.column,
                end_line=end_line,
                end_column=end_col,
                rule=self.rule_name,
                notes=notes or [],
            )
        )

    def _src(self, span: cst.Span) -> str:
        """The source of a span on one line: comments dropped, whitespace runs collapsed (for
        messages and the IR's `text`, which explain prints)."""
        raw = self.text[span.start : span.end]
        if "\n" in raw or "  " in raw or "\t" in raw:
            raw = " ".join(_COMMENT.sub("", raw).split())
        for name, value in self.index_values.items():  # a family instance: its index values
            raw = re.sub(rf"\b{re.escape(name)}\b", str(value), raw)
        return raw

    def _suggest(self, name: str, candidates: list[str]) -> list[str]:
        close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
        return [f"did you mean `{close[0]}`?"] if close else []

    # -- numbers ----------------------------------------------------------------------------
    def number(self, text: str, span: cst.Span) -> Fraction | None:
        m = _NUMBER.match(text)
        mant = m.group("mant") if m else text
        exp = int(m.group("exp")) if m and m.group("exp") else 0
        if len(mant.replace(".", "").lstrip("0")) > MAX_DIGITS or abs(exp) > MAX_EXPONENT:
            self.error(
                "SSC006",
                span,
                f"number `{text}` is outside the supported range",
                [f"numbers have at most {MAX_DIGITS} digits and an exponent within ±{MAX_EXPONENT}"],
            )
            return None
        return Fraction(text)

    # -- entry point ------------------------------------------------------------------------
    def lower(self, module: cst.Module) -> ir.RulesetIR | None:
        items = module.items
        header: cst.RulesetDecl | None = None
        mode: list[ir.RealVar | ir.EnumVar] = []
        controls: list[ir.NumericChoice | ir.SymbolicChoice | ir.Interval] = []

        # Pass 1: the header and every declared name, so that later items may use any of them.
        for index, item in enumerate(items):
            if isinstance(item, cst.RulesetDecl):
                if header is None:
                    header = item
                else:
                    self.error(
                        "SSC005",
                        item.span,
                        "a second `ruleset` header",
                        [f"the file is already named `{header.name.text}` at line {header.span.line}"],
                    )
            elif isinstance(item, cst.ModeDecl):
                for var in item.vars:
                    node = self.mode_var(var)
                    kind = "broken" if node is None else "enum" if isinstance(node, ir.EnumVar) else "real"
                    if self.declare(var.name, kind, node, index) and node is not None:
                        mode.append(node)
            elif isinstance(item, cst.ControlDecl):
                node = self.control(item)
                if self.declare(item.name, "control" if node is not None else "broken", node, index) and node is not None:
                    controls.append(node)
        for index, item in enumerate(items):
            if isinstance(item, cst.LetDecl):
                self.declare(item.name, "let", None, index)

        # Pass 2: lets in order (each may use the earlier ones), then everything else.
        lets: list[ir.Let] = []
        assumes: list[ir.Assume] = []
        rules: list[ir.Rule] = []
        requires: list[ir.Require] = []
        forbids: list[ir.Forbid] = []
        otherwise: ir.Otherwise | None = None
        otherwise_decl: cst.OtherwiseDecl | None = None
        fallback_decl: cst.FallbackDecl | None = None
        fallback: ir.Fallback | None = None
        rule_names: dict[str, cst.Span] = {}
        late_rule_reported = False
        require_names: dict[str, cst.Span] = {}
        for index, item in enumerate(items):
            self.item_index = index
            self.rule_name = None
            if isinstance(item, cst.LetDecl):
                decl = self.names.get(item.name.text)
                mine = decl is not None and decl.kind == "let" and decl.span == item.name.span
                if self._is_pred(item.expr):
                    # a named predicate: inlined where it is used; its nodes keep the spans of
                    # this definition, so a diagnostic or an explanation points into it
                    pred = self.pred(item.expr, "let")
                    if mine:
                        decl.node, decl.is_pred = pred, True  # type: ignore[union-attr]
                        if pred is not None:
                            lets.append(ir.Let(name=item.name.text, pred=pred, span=item.span.to_ir(),
                                               text=self._src(item.expr.span)))
                else:
                    lin = self.linear(item.expr, "let")
                    if mine:
                        decl.node = lin  # type: ignore[union-attr]
                        if lin is not None:
                            lets.append(
                                ir.Let(name=item.name.text, expr=lin.to_ir(), span=item.span.to_ir(), text=self._src(item.expr.span))
                            )
            elif isinstance(item, cst.AssumeDecl):
                pred = self.pred(item.pred, "assume")
                if pred is not None:
                    assumes.append(ir.Assume(pred=pred, span=item.span.to_ir()))
            elif isinstance(item, cst.RuleDecl):
                self.rule_name = item.name.text
                if item.name.text in rule_names:
                    self.error(
                        "SSC005",
                        item.name.span,
                        f"duplicate rule name `{item.name.text}`",
                        [f"first defined at line {rule_names[item.name.text].line}"],
                    )
                else:
                    rule_names[item.name.text] = item.name.span
                if otherwise_decl is not None and not late_rule_reported:
                    late_rule_reported = True  # once: the fix (move `otherwise` down) is one edit
                    self.error(
                        "SSC001",
                        item.name.span,
                        f"rule `{item.name.text}` comes after `otherwise`",
                        [f"`otherwise` (line {otherwise_decl.span.line}) must follow the last rule"],
                    )
                rules.extend(self.rule(item))
            elif isinstance(item, cst.OtherwiseDecl):
                if otherwise_decl is not None and not late_rule_reported:
                    late_rule_reported = True  # once: the fix (move `otherwise` down) is one edit
                    self.error(
                        "SSC005", item.span, "a second `otherwise`", [f"the first is at line {otherwise_decl.span.line}"]
                    )
                    continue
                otherwise_decl = item
                allow = self.allowed(item.allow)
                if allow is not None:
                    otherwise = ir.Otherwise(allow=allow, span=item.span.to_ir())
            elif isinstance(item, cst.FallbackDecl):
                if fallback_decl is not None:
                    self.error(
                        "SSC005", item.span, "a second `fallback`", [f"the first is at line {fallback_decl.span.line}"]
                    )
                    continue
                fallback_decl = item
                fallback = self.fallback(item, controls)
            elif isinstance(item, cst.ForbidDecl):
                self.rule_name = item.name.text
                if item.name.text in rule_names:
                    self.error("SSC005", item.name.span, f"duplicate rule or forbid name `{item.name.text}`",
                               [f"first defined at line {rule_names[item.name.text].line}"])
                else:
                    rule_names[item.name.text] = item.name.span
                fb = self.forbid(item)
                if fb is not None:
                    forbids.append(fb)
            elif isinstance(item, cst.RequireDecl):
                name = item.name.text
                if name in require_names:
                    self.error(
                        "SSC005",
                        item.name.span,
                        f"duplicate requirement name `{name}`",
                        [f"first defined at line {require_names[name].line}"],
                    )
                else:
                    require_names[name] = item.name.span
                req = self.require(item)
                if req is not None:
                    requires.append(req)

        if fallback_decl is None and header is not None and "fallback" not in self.broken_items:
            where = header.span if header is not None else cst.Span(1, 1, 1, 2, 0, 1)
            listed = ", ".join(f"{c.name} = ..." for c in controls)
            self.error(
                "SSC007",
                where,
                "no `fallback`: the rule file must say what applies outside the mode space",
                [f"add `fallback {listed}`" if controls else "add a `fallback` line with one value per action and param"],
            )

        if fallback is None or any(d.severity == "error" for d in self.diags):
            return None  # (a broken fallback item is a syntax error, reported by the parser)
        return ir.RulesetIR(
            name=header.name.text if header is not None else "unnamed",
            description=header.description if header is not None else None,
            source_path=self.path,
            mode=mode,
            controls=controls,
            lets=lets,
            assumes=assumes,
            rules=rules,
            otherwise=otherwise,
            fallback=fallback,
            requires=requires,
            forbids=forbids,
        )

    # -- rules and rule families -------------------------------------------------------------
    def rule(self, item: cst.RuleDecl) -> list[ir.Rule]:
        """The rule, or (v2) the instances of a rule family in order. A diagnostic in an instance
        points at the family and names the instance; the same diagnostic in several instances is
        reported once (naming the first)."""
        out: list[ir.Rule] = []
        instances = self.instances(item)
        seen: dict[tuple, Diagnostic] = {}
        for name, values in instances:
            self.rule_name, self.index_values = name, values
            before = len(self.diags)
            when = self.pred(item.when, "when")
            allow = self.allowed(item.allow)
            if item.family is not None and when is not None:
                when = _fold(when)  # `k == 19` is a constant in each instance: drop what it decides
            if item.family is not None:
                new, self.diags = self.diags[before:], self.diags[:before]
                for d in new:
                    key = (d.code, d.line, d.column, d.message)
                    if key in seen:
                        continue
                    seen[key] = d
                    self.diags.append(d.model_copy(update={"notes": [f"in the instance `{name}` of the rule family `{item.name.text}`"] + list(d.notes)}))
            if when is not None and allow is not None:
                out.append(ir.Rule(name=name, description=item.description, when=when, allow=allow, span=item.span.to_ir()))
        self.index_values = {}
        return out

    def instances(self, item: cst.RuleDecl) -> list[tuple[str, dict[str, Fraction]]]:
        """(name, index values) of each rule the declaration stands for; [] after an SSC009."""
        if item.family is None:
            return [(item.name.text, {})]
        ranges: list[tuple[str, list[int]]] = []
        for idx in item.family:
            name = idx.name.text
            if name in self.names or any(name == n for n, _ in ranges):
                first = self.names[name].span.line if name in self.names else idx.span.line
                self.error("SSC005", idx.name.span, f"the family index `{name}` is already defined",
                           [f"first defined at line {first}; pick another index name"])
                return []
            lo, hi = self.number(idx.lo.text, idx.lo.span), self.number(idx.hi.text, idx.hi.span)
            if lo is None or hi is None:
                return []
            if lo.denominator != 1 or hi.denominator != 1:
                self.error("SSC009", idx.span, f"the range of `{name}` must have whole-number ends",
                           [f"e.g. `{name} in 0..19` (both ends included)"])
                return []
            if lo > hi:
                self.error("SSC009", idx.span, f"the range `{idx.lo.text}..{idx.hi.text}` of `{name}` is empty",
                           [f"write `{name} in {idx.hi.text}..{idx.lo.text}`; both ends are included"])
                return []
            ranges.append((name, list(range(int(lo), int(hi) + 1))))
        total = 1
        for _, r in ranges:
            total *= len(r)
        if total > MAX_INSTANCES:
            self.error("SSC009", item.family[0].span.cover(item.family[-1].span),
                       f"the rule family `{item.name.text}` stands for {total} rules", [f"at most {MAX_INSTANCES} per family"])
            return []
        out = []
        for combo in itertools.product(*(r for _, r in ranges)):
            label = f"{item.name.text}[{','.join(str(v) for v in combo)}]"
            out.append((label, {n: Fraction(v) for (n, _), v in zip(ranges, combo)}))
        return out

    # -- declarations -----------------------------------------------------------------------
    def declare(self, name: cst.Name, kind: str, node: object, index: int) -> bool:
        prior = self.names.get(name.text)
        if prior is not None:
            what = {"real": "mode variable", "enum": "mode variable", "control": "action or param", "let": "let",
                    "broken": "name"}[prior.kind]
            self.error(
                "SSC005",
                name.span,
                f"`{name.text}` is already defined",
                [f"first defined as a {what} at line {prior.span.line}"],
            )
            return False
        self.names[name.text] = _Decl(kind, name.text, name.span, node, index)
        if kind == "enum" and isinstance(node, ir.EnumVar):
            for m in node.members:
                self.member_of.setdefault(m, []).append(name.text)
        return True

    def real_bounds(self, domain: cst.RealDomain) -> tuple[Fraction, Fraction] | None:
        lo = self.number(domain.lo.text, domain.lo.span)
        hi = self.number(domain.hi.text, domain.hi.span)
        if lo is None or hi is None:
            return None
        if lo > hi:
            self.error(
                "SSC008",
                domain.span,
                f"inverted range `[{domain.lo.text}, {domain.hi.text}]`: the lower end is above the upper end",
                [f"write `real [{domain.hi.text}, {domain.lo.text}]`"],
            )
            return None
        return lo, hi

    def _set_values(self, lit: cst.SetLit, what: str) -> list[tuple[Fraction | str, cst.SetItem]] | None:
        """The items of a declared set, checked for emptiness and duplicates."""
        if not lit.items:
            self.error("SSC008", lit.span, f"empty set `{{}}`: {what} needs at least one value")
            return None
        seen: dict[Fraction | str, cst.SetItem] = {}
        out: list[tuple[Fraction | str, cst.SetItem]] = []
        ok = True
        for item in lit.items:
            if isinstance(item, cst.Name):
                value: Fraction | str | None = item.text
            else:
                value = self.number(item.text, item.span)
                if value is None:
                    ok = False
                    continue
            if value in seen:
                self.error(
                    "SSC005",
                    item.span,
                    f"duplicate member `{item.text}`",
                    [f"`{seen[value].text}` is already in the set"],
                )
                ok = False
                continue
            seen[value] = item
            out.append((value, item))
        return out if ok else None

    def mode_var(self, var: cst.ModeVarDecl) -> ir.RealVar | ir.EnumVar | None:
        span = var.span.to_ir()
        if isinstance(var.domain, cst.RealDomain):
            bounds = self.real_bounds(var.domain)
            if bounds is None:
                return None
            return ir.RealVar(name=var.name.text, lo=bounds[0], hi=bounds[1], span=span)
        values = self._set_values(var.domain, f"the enumeration `{var.name.text}`")
        if values is None:
            return None
        numbers = [item for v, item in values if not isinstance(v, str)]
        if numbers:
            self.error(
                "SSC003",
                numbers[0].span,
                f"enumeration members are names, not numbers (`{numbers[0].text}` in `{var.name.text}`)",
                [f"for a numeric mode variable write `{var.name.text} : real [LO, HI]`"],
            )
            return None
        return ir.EnumVar(name=var.name.text, members=[str(v) for v, _ in values], span=span)

    def control(self, decl: cst.ControlDecl) -> ir.NumericChoice | ir.SymbolicChoice | ir.Interval | None:
        span = decl.span.to_ir()
        role = decl.role
        if isinstance(decl.domain, cst.RealDomain):
            bounds = self.real_bounds(decl.domain)
            if bounds is None:
                return None
            return ir.Interval(role=role, name=decl.name.text, lo=bounds[0], hi=bounds[1], span=span)
        values = self._set_values(decl.domain, f"the {role} `{decl.name.text}`")
        if values is None:
            return None
        names = [item for v, item in values if isinstance(v, str)]
        if names and len(names) != len(values):
            number = next(item for v, item in values if not isinstance(v, str))
            self.error(
                "SSC003",
                decl.domain.span,
                f"the choices of `{decl.name.text}` mix names and numbers",
                [f"`{names[0].text}` is a name, `{number.text}` a number; use one kind"],
            )
            return None
        if names:
            return ir.SymbolicChoice(role=role, name=decl.name.text, choices=[str(v) for v, _ in values], span=span)
        return ir.NumericChoice(role=role, name=decl.name.text, choices=[v for v, _ in values], span=span)

    # -- linear expressions -----------------------------------------------------------------
    def _is_pred(self, e: cst.Pred) -> bool:
        """Whether a parsed node is a condition (rather than a number): a predicate node or the
        name of a named predicate."""
        if isinstance(e, cst.PRED_NODES):
            return True
        return self._kind_of(e) == "plet"  # type: ignore[arg-type]

    def _not_a_number(self, e: cst.Pred, ctx: Context) -> None:
        shown = self._src(e.span)
        what = "the named predicate" if self._kind_of(e) == "plet" else "the condition"  # type: ignore[arg-type]
        self.error("SSC003", e.span, f"{what} `{shown}` is used where a number is needed",
                   ["a condition is true or false, not a number: use it in `when`, `assume`, `require` or "
                    "`let NAME = ...`, and compare numbers with `<`, `<=`, `==`, ... (e.g. `x > 0 and y < 1`)"])

    def linear(self, expr: cst.Pred, ctx: Context) -> _Lin | None:
        """The expression as an exact polynomial (None after reporting). Products, whole powers
        and min/max/abs calls are allowed (v2); division only by a non-zero number."""
        if self._is_pred(expr):
            self._not_a_number(expr, ctx)
            return None
        if isinstance(expr, cst.Number):
            value = self.number(expr.text, expr.span)
            return None if value is None else Term.number(value)
        if isinstance(expr, cst.Ref):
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
        span = p.span.to_ir()
        text = self._src(p.span)
        if not isinstance(p, cst.PRED_NODES):
            return self.named_pred(p, ctx)
        if isinstance(p, cst.BoolLit):
            return ir.Const(value=p.value, span=span, text=text)
        if isinstance(p, cst.NotP):
            arg = self.pred(p.arg, ctx)
            return None if arg is None else ir.Not(arg=arg, span=span, text=text)
        if isinstance(p, (cst.AndP, cst.OrP)):
            args = [self.pred(a, ctx) for a in p.args]
            if any(a is None for a in args):
                return None
            cls = ir.And if isinstance(p, cst.AndP) else ir.Or
            return cls(args=args, span=span, text=text)
        if isinstance(p, cst.Implies):
            left = self.pred(p.left, ctx)
            right = self.pred(p.right, ctx)
            if left is None or right is None:
                return None
            neg = ir.Not(arg=left, span=p.left.span.to_ir(), text=self._src(p.left.span))
            return ir.Or(args=[neg, right], span=span, text=text)
        if isinstance(p, cst.Compare):
            parts: list[ir.Pred | None] = []
            for i, op in enumerate(p.ops):
                left, right = p.operands[i], p.operands[i + 1]
                pspan = left.span.cover(right.span)
                parts.append(self.compare(left, op, right, ctx, pspan))
            if any(x is None for x in parts):
                return None
            if len(parts) == 1:
                return parts[0].model_copy(update={"span": span, "text": text})  # type: ignore[union-attr]
            return ir.And(args=parts, span=span, text=text)
        if isinstance(p, cst.Membership):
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
            return ir.And(args=[node], span=e.span.to_ir(), text=e.name)  # type: ignore[list-item]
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
        ispan, text = span.to_ir(), self._src(span)
        kl, kr = self._kind_of(left), self._kind_of(right)
        if "broken" in (kl, kr) or self._broken(left) or self._broken(right):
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
        self._check_point(left, op.text, right, a, b)
        return ir.Cmp(expr=a.plus(b, -1).to_ir(), op=op.text, span=ispan, text=text)  # type: ignore[arg-type]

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
        return ir.EnumIn(var=var.name, members=members, span=span.to_ir(), text=self._src(span))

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
            return ir.EnumIn(var=node.name, members=members, span=span, text=text)
        if kind == "control" and ctx == "constraint":
            ctl = self.names[p.subject.name].node  # type: ignore[union-attr]
            if ctl is None:
                return None
            values = self.control_values(ctl, p.items)
            if values is None:
                return None
            if p.negated:
                values = [c for c in ctl.choices if c not in values]
            return ir.CtlIn(control=ctl.name, values=values, span=span, text=text)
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
            parts.append(ir.Cmp(expr=lin.plus(Term.number(value), -1).to_ir(), op="!=" if p.negated else "==",
                                span=item.span.to_ir(), text=f"{self._src(p.subject.span)} {'!=' if p.negated else '=='} {item.text}"))
        cls = ir.And if p.negated else ir.Or
        return cls(args=parts, span=span, text=text)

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
            elif value not in chosen:
                chosen.append(value)
        if not ok:
            return None
        return [c for c in ctl.choices if c in chosen]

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
        if value not in ctl.choices:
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
            values = [value] if op == "==" else [c for c in ctl.choices if c != value]
            return ir.CtlIn(control=ctl.name, values=values, span=ispan, text=text)
        bound = self.linear(other, "bound")
        if bound is None:
            return None
        return ir.CtlCmp(control=ctl.name, op=op, bound=bound.to_ir(), span=ispan, text=text)  # type: ignore[arg-type]

    def allowed(self, allow: cst.Allowed) -> ir.AllowSet | None:
        span, text = allow.span.to_ir(), self._src(allow.span)
        if isinstance(allow, cst.AllowAll):
            return ir.AllowSet(constraints=[], span=span, text=text)
        out: list[ir.Member | ir.Bound] = []
        ok = True
        for c in allow.constraints:
            got = self.allow_constraint(c)
            if got is None:
                ok = False
            else:
                out.extend(got)
        return ir.AllowSet(constraints=out, span=span, text=text) if ok else None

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
        span, text = c.span.to_ir(), self._src(c.span)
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
                values = [v for v in ctl.choices if v not in values]
            return [ir.Member(control=ctl.name, values=values, span=span, text=text)]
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
            values = [value] if op == "==" else [v for v in ctl.choices if v != value]
            return ir.Member(control=ctl.name, values=values, span=ispan, text=text)
        bound = self.linear(other, "bound")
        if bound is None:
            return None
        if op == "!=":
            if isinstance(ctl, ir.NumericChoice) and bound.is_const:
                value = self.check_value(ctl, bound.const, self._src(other.span), other.span)
                if value is None:
                    return None
                return ir.Member(control=ctl.name, values=[v for v in ctl.choices if v != value], span=ispan, text=text)
            self.error("SSC003", op_tok.span,
                       f"`!=` on `{ctl.name}` is not allowed here" + (" (an interval minus a point is not an interval)" if isinstance(ctl, ir.Interval) else " (the value depends on the mode)"),
                       ["use `<` / `>` bounds" if isinstance(ctl, ir.Interval) else "use `not in {...}` with numbers"])
            return None
        if op == "==" and bound.is_const:
            value = self.check_value(ctl, bound.const, self._src(other.span), other.span)
            if value is None:
                return None
            if isinstance(ctl, ir.NumericChoice):
                return ir.Member(control=ctl.name, values=[value], span=ispan, text=text)
        return ir.Bound(control=ctl.name, op=op, bound=bound.to_ir(), span=ispan, text=text)  # type: ignore[arg-type]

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
        return ir.Fallback(values=values, span=decl.span.to_ir()) if ok else None

    def forbid(self, decl: cst.ForbidDecl) -> ir.Forbid | None:
        """(v2) A forbid: its condition, and the complement of each forbidden constraint."""
        when = self.pred(decl.when, "when") if decl.when is not None else ir.Const(value=True, text="true")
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
        return ir.Forbid(name=decl.name.text, description=decl.description, when=when,  # type: ignore[arg-type]
                         allow=ir.AllowSet(constraints=allowed, span=aspan.to_ir(), text=self._src(aspan)),
                         span=decl.span.to_ir(), text=self._src(decl.span))

    def complement(self, c: cst.Pred, parts: list[ir.Member | ir.Bound]) -> list[ir.Member | ir.Bound] | None:
        """What stays allowed when the constraint `c` (lowered to `parts`) is forbidden."""
        ctl = self.names[parts[0].control].node
        span, text = c.span.to_ir(), f"not ({self._src(c.span)})"
        if isinstance(ctl, (ir.NumericChoice, ir.SymbolicChoice)):
            static = all(isinstance(p, ir.Member) or constant_value(p.bound) is not None for p in parts)
            if static:  # a fixed set of choices: its complement
                kept = [v for v in ctl.choices if not all(_member_allows(p, v) for p in parts)]
                return [ir.Member(control=ctl.name, values=kept, span=span, text=text)]
        if len(parts) == 1 and isinstance(parts[0], ir.Bound) and parts[0].op != "==":
            b = parts[0]
            return [ir.Bound(control=b.control, op=ir.NEGATED[b.op], bound=b.bound, span=span, text=text)]  # type: ignore[arg-type]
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
            cond = ir.Const(value=True, span=p.span.to_ir(), text="true")
            constraint = self.pred(p, "constraint")
        if cond is None or constraint is None:
            return None
        return ir.Require(name=decl.name.text, pred=cond, constraint=constraint, span=decl.span.to_ir())


# ---------------------------------------------------------------------------------------------


def _fold(p: ir.Pred) -> ir.Pred:
    """A predicate with its constant comparisons folded (family instances: `or k == 19`)."""
    if isinstance(p, ir.Cmp):
        value = constant_value(p.expr)
        return p if value is None else ir.Const(value=ir.COMPARE[p.op](value, 0), span=p.span, text=p.text)
    if isinstance(p, ir.Not):
        arg = _fold(p.arg)
        return ir.Const(value=not arg.value, span=p.span, text=p.text) if isinstance(arg, ir.Const) else p.model_copy(update={"arg": arg})
    if isinstance(p, (ir.And, ir.Or)):
        unit = isinstance(p, ir.And)  # the neutral value: True for and, False for or
        args = [_fold(a) for a in p.args]
        if any(isinstance(a, ir.Const) and a.value != unit for a in args):
            return ir.Const(value=not unit, span=p.span, text=p.text)
        args = [a for a in args if not isinstance(a, ir.Const)]
        if not args:
            return ir.Const(value=unit, span=p.span, text=p.text)
        return args[0] if len(args) == 1 else p.model_copy(update={"args": args})
    return p


def _member_allows(p: ir.Member | ir.Bound, v: Fraction | str) -> bool:
    """A fixed constraint (a member list, or a bound that does not move) holds for the choice v."""
    if isinstance(p, ir.Member):
        return v in p.values
    value = constant_value(p.bound)
    return not isinstance(v, str) and value is not None and ir.COMPARE[p.op](v, value)


def _q(value: Fraction) -> str:
    """A rational as the user would write it (exact; decimal when it terminates)."""
    if value.denominator == 1:
        return str(value.numerator)
    d = value.denominator
    for p in (2, 5):
        while d % p == 0:
            d //= p
    if d == 1:
        from decimal import Decimal

        return format(Decimal(value.numerator) / Decimal(value.denominator), "f")
    return f"{value.numerator}/{value.denominator}"


def _members(members: list[str]) -> str:
    return "{" + ", ".join(members) + "}"


def _choices(ctl) -> str:
    return "{" + ", ".join(c if isinstance(c, str) else _q(c) for c in ctl.choices) + "}"


def lower_module(
    module: cst.Module,
    text: str,
    path: str | None = None,
    broken_names: set[str] | None = None,
    broken_items: set[str] | None = None,
) -> tuple[ir.RulesetIR | None, list[Diagnostic]]:
    lowerer = Lowerer(text, path, broken_names, broken_items)
    result = lowerer.lower(module)
    return result, lowerer.diags
