"""The names of a rule file: where each is defined, where it is used, what hover says about it.

Built from the CST (`parser.parse_module`, so it works on a file with errors: broken items are
left out) and, when the file lowers, from the IR (a let's expansion over the mode variables, a
rule's allowed set). The walk over the CST is generic (every dataclass field), so that new kinds of
nodes still have their references found.

Kinds: mode variable, member (of an enumerated variable), action, param, choice (of a symbolic
control), let, rule, require.
Positions are 1-based (line, column) in characters, as in the CST spans.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Iterator

from numerla_dsl import cst
from numerla_dsl.formatter import allowed_text, domain_text, expr_text, pred_text
from numerla_dsl.ir import RulesetIR
from numerla_dsl.rational import rational_text


@dataclass
class Symbol:
    name: str
    kind: str
    definition: cst.Span
    detail: str  # the declaration, as fmt prints it
    notes: list[str] = field(default_factory=list)  # unit comment, expansion, allowed set
    references: list[cst.Span] = field(default_factory=list)  # uses, without the definition


def _walk(node: Any) -> Iterator[Any]:
    """Every CST node under `node` (depth first), through all dataclass fields and lists."""
    if isinstance(node, (list, tuple)):
        for x in node:
            yield from _walk(x)
        return
    if not dataclasses.is_dataclass(node) or isinstance(node, cst.Span):
        return
    yield node
    for f in dataclasses.fields(node):
        yield from _walk(getattr(node, f.name))


def _q(v: Any) -> str:
    return rational_text(v) if isinstance(v, Fraction) else str(v)


def _linear_text(lin: Any) -> str | None:
    coeffs = getattr(lin, "coeffs", None)
    if coeffs is None:
        return None
    parts = []
    for var, c in coeffs.items():
        c = Fraction(c)
        if c == 0:
            continue
        sign = "-" if c < 0 else "+"
        mag = abs(c)
        parts.append((sign, var if mag == 1 else f"{_q(mag)} * {var}"))
    const = Fraction(getattr(lin, "const", 0))
    if const != 0 or not parts:
        parts.append(("-" if const < 0 else "+", _q(abs(const))))
    first_sign, first = parts[0]
    text = ("-" if first_sign == "-" else "") + first
    return text + "".join(f" {s} {t}" for s, t in parts[1:])


_OPS = {"<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b, ">=": lambda a, b: a >= b,
        "==": lambda a, b: a == b, "!=": lambda a, b: a != b}


def allowed_summary(ir: RulesetIR, rule_name: str) -> list[str]:
    """Per control, what the rule allows: the choices left for a discrete control whose
    constraints do not depend on the mode, else the constraint as written."""
    rule = next((r for r in ir.rules if r.name == rule_name), None)
    if rule is None:
        return []
    if not rule.allow.constraints:
        return ["allows every action (`*`)"]
    out = []
    for control in ir.controls:
        mine = [c for c in rule.allow.constraints if c.control == control.name]
        if not mine:
            continue
        choices = getattr(control, "choices", None)
        constant = all(c.kind == "member" or not getattr(c.bound, "coeffs", {1: 1}) for c in mine)
        if choices is not None and constant:
            left = [v for v in choices if all(
                (v in c.values) if c.kind == "member" else _OPS[c.op](Fraction(v), Fraction(c.bound.const)) for c in mine)]
            out.append(f"{control.name} in {{{', '.join(_q(v) for v in left)}}}")
        else:
            out.append(", ".join(c.text or f"{control.name} (mode-dependent)" for c in mine))
    return out


def build(module: cst.Module, ir: RulesetIR | None = None) -> list[Symbol]:
    """Every declared name of the file with its references."""
    symbols: dict[str, Symbol] = {}
    members: dict[str, Symbol] = {}
    unit_comments = {c.span.line: c.text.lstrip("#").strip() for c in module.comments if not c.own_line}

    def add(sym: Symbol, table: dict[str, Symbol]) -> None:
        table.setdefault(sym.name, sym)  # a duplicate (SSC005) keeps the first definition

    def add_names(domain: cst.Domain, kind: str, what: str) -> None:  # the members of `{a, b}`
        if isinstance(domain, cst.SetLit):
            for m in domain.items:
                if isinstance(m, cst.Name):
                    add(Symbol(m.text, kind, m.span, f"{m.text}: {what}"), members)

    for item in module.items:
        if isinstance(item, cst.ModeDecl):
            for v in item.vars:
                sym = Symbol(v.name.text, "mode variable", v.name.span, f"{v.name.text} : {domain_text(v.domain)}")
                if v.span.line in unit_comments:
                    sym.notes.append(unit_comments[v.span.line])
                add(sym, symbols)
                add_names(v.domain, "member", f"a member of {sym.detail}")
        elif isinstance(item, cst.ControlDecl):
            sym = Symbol(item.name.text, item.role, item.name.span, f"{item.role} {item.name.text} : {domain_text(item.domain)}")
            add(sym, symbols)
            add_names(item.domain, "choice", f"a choice of {sym.detail}")
        elif isinstance(item, cst.LetDecl):
            sym = Symbol(item.name.text, "let", item.name.span, f"let {item.name.text} = {expr_text(item.expr)}")
            let_ir = next((x for x in ir.lets if x.name == item.name.text), None) if ir is not None else None
            expansion = _linear_text(let_ir.expr) if let_ir is not None else None
            if expansion is not None and expansion != expr_text(item.expr):
                sym.notes.append(f"expands to `{expansion}`")
            add(sym, symbols)
        elif isinstance(item, cst.RuleDecl):
            desc = f' "{item.description}"' if item.description else ""
            sym = Symbol(item.name.text, "rule", item.name.span,
                         f"rule {item.name.text}{desc}:\n  when {pred_text(item.when)}\n  allow {allowed_text(item.allow)}")
            if ir is not None:
                sym.notes.extend(allowed_summary(ir, item.name.text))
            add(sym, symbols)
        elif isinstance(item, cst.RequireDecl):
            add(Symbol(item.name.text, "require", item.name.span, f"require {item.name.text}: {pred_text(item.pred)}"), symbols)

    for item in module.items:
        if isinstance(item, cst.ModeDecl):
            continue
        for node in _walk(item):
            if isinstance(node, cst.Ref):
                target = symbols.get(node.name) or members.get(node.name)
                if target is not None:
                    target.references.append(node.span)
            elif isinstance(node, cst.SetLit) and not isinstance(item, cst.ControlDecl):
                for m in node.items:
                    if isinstance(m, cst.Name) and m.text in members:
                        members[m.text].references.append(m.span)
            elif isinstance(node, cst.FallbackItem):
                if node.name.text in symbols:
                    symbols[node.name.text].references.append(node.name.span)
                if isinstance(node.value, cst.Name) and node.value.text in members:
                    members[node.value.text].references.append(node.value.span)
    return list(symbols.values()) + list(members.values())


def _contains(span: cst.Span, line: int, column: int) -> bool:
    if (line, column) < (span.line, span.column):
        return False
    return (line, column) <= (span.end_line, span.end_column)  # the end too: a cursor right after a name


def at(symbols: list[Symbol], line: int, column: int) -> Symbol | None:
    """The symbol whose definition or a reference is at (line, column)."""
    for s in symbols:
        if _contains(s.definition, line, column) or any(_contains(r, line, column) for r in s.references):
            return s
    return None


def hover_markdown(s: Symbol) -> str:
    lines = [f"```ssc\n{s.detail}\n```", f"*{s.kind}*, defined on line {s.definition.line}"]
    lines.extend(f"- {n}" for n in s.notes)
    return "\n\n".join(lines[:2]) + ("\n\n" + "\n".join(lines[2:]) if len(lines) > 2 else "")
