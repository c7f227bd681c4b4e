"""`Lowerer`: the whole-file pass (items in order, rule families, SSC005 ordering) over the
scope, expression and allowed-set mixins; `lower_module` is the entry point.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from fractions import Fraction

from numerla_dsl import cst, deadline, ir
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.nonlinear import Term, constant_value
from numerla_dsl.lower.allowed import AllowedSetLowering
from numerla_dsl.lower.expressions import ExpressionLowering
from numerla_dsl.lower.scope import MAX_INSTANCES, ScopeLowering, _Decl


@dataclass
class _Items:
    """What pass 2 of `Lowerer.lower` collects, item by item."""

    controls: list
    lets: list[ir.Let] = field(default_factory=list)
    assumes: list[ir.Assume] = field(default_factory=list)
    rules: list[ir.Rule] = field(default_factory=list)
    requires: list[ir.Require] = field(default_factory=list)
    forbids: list[ir.Forbid] = field(default_factory=list)
    otherwise: ir.Otherwise | None = None
    otherwise_decl: cst.OtherwiseDecl | None = None
    fallback_decl: cst.FallbackDecl | None = None
    fallback: ir.Fallback | None = None
    rule_names: dict[str, cst.Span] = field(default_factory=dict)  # rules and forbids
    require_names: dict[str, cst.Span] = field(default_factory=dict)
    late_rule_reported: bool = False  # "rule after otherwise" is reported once per file


class Lowerer(ScopeLowering, ExpressionLowering, AllowedSetLowering):
    def __init__(self, text: str, path: str | None, broken_names: set[str] | None = None,
                 broken_items: set[str] | None = None):
        self.broken_names = broken_names or set()
        self.broken_items = broken_items or set()
        self.text = text
        self.path = path
        self.diags: list[Diagnostic] = []
        self.names: dict[str, _Decl] = {}
        self.member_of: dict[str, list[str]] = {}  # enum member -> the enum variables having it
        self.numbers: dict[str, Fraction] = {}  # number literal -> its value (`number`, only valid ones)
        self.number_terms: dict[str, Term] = {}  # the same as lowered terms (immutable, so shared)
        self.var_terms: dict[str, Term] = {}  # real mode variable -> its term
        self.choice_keys: dict[str, dict] = {}  # discrete control -> its choices by key (`in_order`)
        self.item_index = 0
        self.rule_name: str | None = None
        self.index_values: dict[str, Fraction] = {}  # (v2) the indices of the family instance being lowered
        self.index_texts: dict[str, str] = {}  # ... as `_src` writes them
        self.index_pattern = re.compile(r"(?!)")  # ... and their names as words, in one pattern
        self.index_pieces: dict[tuple[int, int], list[str]] = {}  # ... a span's text split at them (`_src`)
        self.index_words = self.index_pattern  # ... and any token that may be one (`_shared`)
        self.shared: dict[int, object] | None = None  # (v2) a family's index-free lowered nodes (`_shared`)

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
        acc = _Items(controls)
        for index, item in enumerate(items):
            deadline.check("the front end (lowering)")
            self.item_index = index
            self.rule_name = None
            lower_item = self._ITEM_KINDS.get(type(item))
            if lower_item is not None:
                lower_item(self, item, acc)
        lets, assumes, rules, requires, forbids = acc.lets, acc.assumes, acc.rules, acc.requires, acc.forbids
        otherwise, fallback_decl, fallback = acc.otherwise, acc.fallback_decl, acc.fallback

        if fallback_decl is None and header is not None and "fallback" not in self.broken_items:
            where = header.span
            listed = ", ".join(f"{c.name} = ..." for c in controls)
            self.error(
                "SSC007",
                where,
                "no `fallback`: the rule file must say what applies outside the mode space",
                [f"add `fallback {listed}`" if controls else "add a `fallback` line with one value per action and param"],
            )

        if fallback is None or any(d.severity == "error" for d in self.diags):
            return None  # (a broken fallback item is a syntax error, reported by the parser)
        return ir.RulesetIR.trusted(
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

    # -- items of pass 2 (one method per kind; `_ITEM_KINDS` dispatches) ---------------------
    def _let(self, item: cst.LetDecl, acc: "_Items") -> None:
        decl = self.names.get(item.name.text)
        mine = decl is not None and decl.kind == "let" and decl.span == item.name.span
        if self._is_pred(item.expr):
            # a named predicate: inlined where it is used; its nodes keep the spans of
            # this definition, so a diagnostic or an explanation points into it
            pred = self.pred(item.expr, "let")
            if mine:
                decl.node, decl.is_pred = pred, True  # type: ignore[union-attr]
                if pred is not None:
                    acc.lets.append(ir.Let.trusted(name=item.name.text, pred=pred, span=item.span.to_ir(),
                                           text=self._src(item.expr.span)))
        else:
            lin = self.linear(item.expr, "let")
            if mine:
                decl.node = lin  # type: ignore[union-attr]
                if lin is not None:
                    acc.lets.append(
                        ir.Let.trusted(name=item.name.text, expr=lin.to_ir(), span=item.span.to_ir(), text=self._src(item.expr.span))
                    )

    def _assume(self, item: cst.AssumeDecl, acc: "_Items") -> None:
        pred = self.pred(item.pred, "assume")
        if pred is not None:
            acc.assumes.append(ir.Assume.trusted(pred=pred, span=item.span.to_ir()))

    def _rule(self, item: cst.RuleDecl, acc: "_Items") -> None:
        self.rule_name = item.name.text
        if item.name.text in acc.rule_names:
            self.error(
                "SSC005",
                item.name.span,
                f"duplicate rule name `{item.name.text}`",
                [f"first defined at line {acc.rule_names[item.name.text].line}"],
            )
        else:
            acc.rule_names[item.name.text] = item.name.span
        if acc.otherwise_decl is not None and not acc.late_rule_reported:
            acc.late_rule_reported = True  # once: the fix (move `otherwise` down) is one edit
            self.error(
                "SSC001",
                item.name.span,
                f"rule `{item.name.text}` comes after `otherwise`",
                [f"`otherwise` (line {acc.otherwise_decl.span.line}) must follow the last rule"],
            )
        acc.rules.extend(self.rule(item))

    def _otherwise(self, item: cst.OtherwiseDecl, acc: "_Items") -> None:
        # Every `otherwise` after the first is an SSC005, whatever came between (a late rule is
        # reported on its own, once); the first one stays the file's `otherwise`.
        if acc.otherwise_decl is not None:
            self.error(
                "SSC005", item.span, "a second `otherwise`", [f"the first is at line {acc.otherwise_decl.span.line}"]
            )
            return
        acc.otherwise_decl = item
        allow = self.allowed(item.allow)
        if allow is not None:
            acc.otherwise = ir.Otherwise.trusted(allow=allow, span=item.span.to_ir())

    def _fallback_item(self, item: cst.FallbackDecl, acc: "_Items") -> None:
        if acc.fallback_decl is not None:
            self.error(
                "SSC005", item.span, "a second `fallback`", [f"the first is at line {acc.fallback_decl.span.line}"]
            )
            return
        acc.fallback_decl = item
        acc.fallback = self.fallback(item, acc.controls)

    def _forbid(self, item: cst.ForbidDecl, acc: "_Items") -> None:
        self.rule_name = item.name.text
        if item.name.text in acc.rule_names:
            self.error("SSC005", item.name.span, f"duplicate rule or forbid name `{item.name.text}`",
                       [f"first defined at line {acc.rule_names[item.name.text].line}"])
        else:
            acc.rule_names[item.name.text] = item.name.span
        fb = self.forbid(item)
        if fb is not None:
            acc.forbids.append(fb)

    def _require(self, item: cst.RequireDecl, acc: "_Items") -> None:
        name = item.name.text
        if name in acc.require_names:
            self.error(
                "SSC005",
                item.name.span,
                f"duplicate requirement name `{name}`",
                [f"first defined at line {acc.require_names[name].line}"],
            )
        else:
            acc.require_names[name] = item.name.span
        req = self.require(item)
        if req is not None:
            acc.requires.append(req)

    _ITEM_KINDS = {
        cst.LetDecl: _let,
        cst.AssumeDecl: _assume,
        cst.RuleDecl: _rule,
        cst.OtherwiseDecl: _otherwise,
        cst.FallbackDecl: _fallback_item,
        cst.ForbidDecl: _forbid,
        cst.RequireDecl: _require,
    }

    # -- rules and rule families -------------------------------------------------------------
    def rule(self, item: cst.RuleDecl) -> list[ir.Rule]:
        """The rule, or (v2) the instances of a rule family in order. A diagnostic in an instance
        points at the family and names the instance; the same diagnostic in several instances is
        reported once (naming the first)."""
        out: list[ir.Rule] = []
        instances = self.instances(item)
        seen: dict[tuple, Diagnostic] = {}
        if instances and instances[0][1]:
            names = "|".join(re.escape(n) for n in instances[0][1])
            self.index_pattern = re.compile(rf"\b({names})\b")
            self.index_pieces = {}
            # a name token, even right after a digit (`2k` lexes as `2`, `k`): over-finding only
            # keeps a node from being shared
            self.index_words = re.compile(rf"(?<![A-Za-z_])(?:{names})(?![A-Za-z0-9_])")
            self.shared = {}
        for name, values in instances:
            self.rule_name, self.index_values = name, values
            self.index_texts = {n: str(v) for n, v in values.items()}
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
                out.append(ir.Rule.trusted(name=name, description=item.description, when=when, allow=allow, span=item.span.to_ir()))
        self.index_values = {}
        self.shared = None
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



def _fold(p: ir.Pred) -> ir.Pred:
    """A predicate with its constant comparisons folded (family instances: `or k == 19`)."""
    if isinstance(p, ir.Cmp):
        value = constant_value(p.expr)
        return p if value is None else ir.Const.trusted(value=ir.COMPARE[p.op](value, 0), span=p.span, text=p.text)
    if isinstance(p, ir.Not):
        arg = _fold(p.arg)
        if isinstance(arg, ir.Const):
            return ir.Const.trusted(value=not arg.value, span=p.span, text=p.text)
        return p if arg is p.arg else p.model_copy(update={"arg": arg})
    if isinstance(p, (ir.And, ir.Or)):
        unit = isinstance(p, ir.And)  # the neutral value: True for and, False for or
        args = [_fold(a) for a in p.args]
        if any(isinstance(a, ir.Const) and a.value != unit for a in args):
            return ir.Const.trusted(value=not unit, span=p.span, text=p.text)
        args = [a for a in args if not isinstance(a, ir.Const)]
        if not args:
            return ir.Const.trusted(value=unit, span=p.span, text=p.text)
        if len(args) == 1:
            return args[0]
        if len(args) == len(p.args) and all(a is b for a, b in zip(args, p.args)):
            return p  # nothing folded (the copy would be equal)
        return p.model_copy(update={"args": args})
    return p



def lower_module(
    module: cst.Module,
    text: str,
    path: str | None = None,
    broken_names: set[str] | None = None,
    broken_items: set[str] | None = None,
) -> tuple[ir.RulesetIR | None, list[Diagnostic]]:
    from numerla_dsl.gc_pause import paused

    lowerer = Lowerer(text, path, broken_names, broken_items)
    with paused():  # (as in `parse_module`: a growing IR rescanned by every full collection)
        result = lowerer.lower(module)
    return result, lowerer.diags
