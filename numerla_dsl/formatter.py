"""`numerla fmt`: the canonical text of a rule file.

The canonical form: one item per line group, two-space indentation, `when` and `allow` on their
own lines, single spaces around operators, the fewest parentheses that keep the meaning, numbers
and names as written, at most one blank line, and lines of at most `line_width` characters (100
by default) where a break is possible (see "Layout" below). Comments are kept where they stand: a
comment on its own line stays before the line it preceded; a comment at the end of a line stays
at the end of that line (trailing comments in a `mode` block are aligned), and a construct with
comments inside (a multi-line `when` with one comment per conjunct) is laid out one operand per
line, each with its comment.

Safety: `format_text` re-parses its output and checks that the lowered IR (spans aside) and the
comments are unchanged; if not, it raises `FormatError` instead of returning a different meaning.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from numerla_dsl import cst
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.parser import parse_module


class FormatError(Exception):
    """The text cannot be formatted: syntax errors (in `diagnostics`) or an internal check failed."""

    def __init__(self, message: str, diagnostics: list[Diagnostic] | None = None):
        super().__init__(message)
        self.diagnostics = diagnostics or []


# ---------------------------------------------------------------------------------------------
# Expressions and predicates
# ---------------------------------------------------------------------------------------------

_EXPR_PREC = {cst.Sum: 1, cst.Product: 2, cst.Signed: 3, cst.Power: 4}
_PRED_PREC = {cst.Implies: 0, cst.OrP: 1, cst.AndP: 2, cst.NotP: 3}


def expr_text(e: cst.Expr, need: int = 0) -> str:
    if isinstance(e, cst.PRED_NODES):  # (v2) a condition where a number goes: always in parentheses
        return f"({pred_text(e)})"
    prec = _EXPR_PREC.get(type(e), 5)
    if isinstance(e, cst.Number):
        s = e.text
    elif isinstance(e, cst.Ref):
        s = e.name
    elif isinstance(e, cst.Signed):
        s = e.sign + expr_text(e.arg, 4)
    elif isinstance(e, cst.Sum):
        s = expr_text(e.first, 1) + "".join(f" {op} {expr_text(t, 2)}" for op, t in e.rest)
    elif isinstance(e, cst.Product):
        s = expr_text(e.first, 2) + "".join(f" {op} {expr_text(f, 3)}" for op, f in e.rest)
    elif isinstance(e, cst.Power):
        s = f"{expr_text(e.base, 5)}^{e.exponent.text}"
    elif isinstance(e, cst.BoolLit):
        s = "true" if e.value else "false"
    elif isinstance(e, cst.Call):
        s = f"{e.name.text}(" + ", ".join(pred_text(a) for a in e.args) + ")"
    else:  # pragma: no cover - the CST has no other expressions
        raise TypeError(e)
    return f"({s})" if prec < need else s


def _number(n: cst.SignedNumber) -> str:
    return n.text.replace(" ", "")


def _item(i: cst.SetItem) -> str:
    return i.text if isinstance(i, cst.Name) else _number(i)


def set_text(s: cst.SetLit) -> str:
    return "{" + ", ".join(_item(i) for i in s.items) + "}"


def pred_text(p: cst.Pred, need: int = 0) -> str:
    if not isinstance(p, cst.PRED_NODES):  # (v2) an expression as a condition (a named predicate)
        return expr_text(p)
    prec = _PRED_PREC.get(type(p), 4)
    if isinstance(p, cst.BoolLit):
        s = "true" if p.value else "false"
    elif isinstance(p, cst.Compare):
        s = expr_text(p.operands[0])
        for op, operand in zip(p.ops, p.operands[1:]):
            s += f" {op.text} {expr_text(operand)}"
    elif isinstance(p, cst.Membership):
        s = f"{expr_text(p.subject)} {'not in' if p.negated else 'in'} {set_text(p.items)}"
    elif isinstance(p, cst.NotP):
        s = "not " + pred_text(p.arg, 3)
    elif isinstance(p, cst.AndP):
        s = " and ".join(pred_text(a, 2) for a in p.args)
    elif isinstance(p, cst.OrP):
        s = " or ".join(pred_text(a, 1) for a in p.args)
    elif isinstance(p, cst.Implies):
        s = f"{pred_text(p.left, 1)} => {pred_text(p.right, 0)}"
    else:  # pragma: no cover
        raise TypeError(p)
    return f"({s})" if prec < need else s


def constraint_text(c: cst.Pred) -> str:
    return pred_text(c, 4) if isinstance(c, (cst.Compare, cst.Membership)) else pred_text(c)


def allowed_text(a: cst.Allowed) -> str:
    if isinstance(a, cst.AllowAll):
        return "*"
    return ", ".join(constraint_text(c) for c in a.constraints)


def _string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'


def domain_text(d: cst.Domain) -> str:
    if isinstance(d, cst.RealDomain):
        return f"real [{_number(d.lo)}, {_number(d.hi)}]"
    return set_text(d)


# ---------------------------------------------------------------------------------------------
# Layout: breaking a construct that does not fit the line width, or that holds comments
# ---------------------------------------------------------------------------------------------
#
# The breaks: before each operator of an `and` / `or` / `=>` chain (one operand per line,
# continuation lines two spaces deeper), inside the parentheses of a chain nested in another,
# between the terms of a long sum, and after the commas of an allowed set or a fallback. A chain
# is broken when its flat text is longer than the width, or when a comment stands inside it (on a
# line where it goes on): then every operand keeps its end-of-line comment beside it.
# Why not a pretty-printing library (Wadler-style `prettyprinter`, black's line splitter): they
# lay out their own document trees; these few breaks over our CST, with the comments attached by
# source line, are shorter to write than the translation into theirs.

_CONT = "  "  # a continuation line is two spaces deeper than the line it continues


@dataclass
class _Line:
    text: str  # with its indentation
    first: int  # the source lines it stands for (their end-of-line comments attach to it)
    last: int


def _text(node: Any, need: int) -> str:
    return pred_text(node, need) if isinstance(node, cst.PRED_NODES) else expr_text(node, need)


def _chain(node: Any) -> list[tuple[str, Any, int]] | None:
    """(operator before it, operand, precedence it needs) for each operand of a breakable chain."""
    if isinstance(node, (cst.AndP, cst.OrP)):
        word, need = ("and ", 2) if isinstance(node, cst.AndP) else ("or ", 1)
        flat = _operands(node, type(node))  # `a or (b or c)` prints, and so breaks, as `a or b or c`
        return [(word if k else "", a, need) for k, a in enumerate(flat)]
    if isinstance(node, cst.Implies):
        return [("", node.left, 1), ("=> ", node.right, 0)]
    if isinstance(node, cst.Sum):
        head = _chain(node.first) if isinstance(node.first, cst.Sum) else [("", node.first, 1)]
        return (head or []) + [(f"{op} ", t, 2) for op, t in node.rest]
    return None


def _operands(node: Any, kind: type) -> list[Any]:
    return [x for a in node.args for x in (_operands(a, kind) if isinstance(a, kind) else [a])]


class _Layout:
    def __init__(self, width: int, comment_lines: set[int]):
        self.width = width
        self.comment_lines = comment_lines

    def _holds_comment(self, first: int, last: int) -> bool:
        return any(first <= c < last for c in self.comment_lines)

    def node(self, node: Any, need: int, prefix: str, indent: str, cont: str) -> list[_Line]:
        """`prefix` and the predicate or expression `node`, from `indent`; `cont` for its breaks."""
        first, last = node.span.line, node.span.end_line
        flat = indent + prefix + _text(node, need)
        chain = _chain(node)
        if chain is None or (len(flat) <= self.width and not self._holds_comment(first, last)):
            return [_Line(flat, first, last)]
        prec = _PRED_PREC[type(node)] if isinstance(node, cst.PRED_NODES) else _EXPR_PREC[type(node)]
        if prec < need:  # it is parenthesised: break inside the parentheses
            inner = self.node(node, 0, "", indent + _CONT, indent + _CONT)
            # `)` claims no source line: a comment on the last line stays with the last operand
            return [_Line(indent + prefix + "(", first, first), *inner, _Line(indent + ")", 0, 0)]
        lines: list[_Line] = []
        for k, (op, child, child_need) in enumerate(chain):
            lines += self.node(child, child_need, prefix if k == 0 else op, indent if k == 0 else cont, cont + _CONT)
        return lines

    def items(self, prefix: str, items: list[tuple[str, cst.Span]], indent: str, cont: str) -> list[_Line]:
        """`prefix` and a comma-separated list (an allowed set, a fallback), broken after commas."""
        first, last = items[0][1].line, items[-1][1].end_line
        flat = indent + prefix + ", ".join(t for t, _ in items)
        if len(items) == 1 or (len(flat) <= self.width and not self._holds_comment(first, last)):
            return [_Line(flat, first, last)]
        return [
            _Line((indent + prefix if k == 0 else cont) + t + ("," if k < len(items) - 1 else ""), s.line, s.end_line)
            for k, (t, s) in enumerate(items)
        ]


def _allowed_items(a: cst.Allowed) -> list[tuple[str, cst.Span]] | None:
    return None if isinstance(a, cst.AllowAll) else [(constraint_text(c), c.span) for c in a.constraints]

# ---------------------------------------------------------------------------------------------
# Items as line units, with comments attached
# ---------------------------------------------------------------------------------------------


@dataclass
class _Unit:
    text: str
    first: int  # source lines this unit stands for (comments on them attach to it)
    last: int
    indent: str = ""
    span: cst.Span | None = None  # the construct itself, when it may span several lines
    align_group: int | None = None  # units of one group align their trailing comments
    leading: list[cst.Comment] = field(default_factory=list)
    trailing: list[cst.Comment] = field(default_factory=list)
    # how to lay `text` out over several lines (given the layout and the indentation); None: never
    layout: Callable[[_Layout, str], list[_Line]] | None = None

    def lines(self, layout: _Layout) -> list[_Line]:
        if self.layout is None:
            return [_Line(self.indent + self.text, self.first, self.last)]
        return self.layout(layout, self.indent)


def _breaking(node: Any, prefix: str) -> Callable[[_Layout, str], list[_Line]]:
    return lambda layout, indent: layout.node(node, 0, prefix, indent, indent + _CONT)


def _listing(prefix: str, items: list[tuple[str, cst.Span]] | None) -> Callable[[_Layout, str], list[_Line]] | None:
    if not items:
        return None
    return lambda layout, indent: layout.items(prefix, items, indent, indent + _CONT)


def _units(item: cst.Item) -> list[_Unit]:
    sp = item.span
    if isinstance(item, cst.RulesetDecl):
        desc = f" {_string(item.description)}" if item.description is not None else ""
        return [_Unit(f"ruleset {item.name.text}{desc}", sp.line, sp.end_line)]
    if isinstance(item, cst.ModeDecl):
        if not item.vars:
            return [_Unit("mode {}", sp.line, sp.end_line)]
        first_var = item.vars[0].span.line
        units = [_Unit("mode {", sp.line, max(sp.line, first_var - 1) if first_var > sp.line else sp.line)]
        for v in item.vars:
            text = f"{v.name.text} : {domain_text(v.domain)}"
            units.append(_Unit(text, v.span.line, v.span.end_line, indent="  ", align_group=id(item)))
        units.append(_Unit("}", sp.end_line, sp.end_line))
        if units[-1].first == item.vars[-1].span.end_line:
            units[-1].first = units[-1].last = sp.end_line  # `}` on the last var's line
        return units
    if isinstance(item, cst.ControlDecl):
        return [_Unit(f"{item.role} {item.name.text} : {domain_text(item.domain)}", sp.line, sp.end_line, span=sp)]
    if isinstance(item, cst.LetDecl):
        head = f"let {item.name.text} = "
        return [_Unit(head + pred_text(item.expr), sp.line, sp.end_line, span=sp, layout=_breaking(item.expr, head))]
    if isinstance(item, cst.AssumeDecl):
        return [_Unit(f"assume {pred_text(item.pred)}", sp.line, sp.end_line, span=sp, layout=_breaking(item.pred, "assume "))]
    if isinstance(item, cst.RuleDecl):
        desc = f" {_string(item.description)}" if item.description is not None else ""
        when_line, allow_line = item.when.span.line, item.allow.span.line
        family = ""
        if item.family is not None:  # (v2) `rule band[k in 0..19]`
            family = "[" + ", ".join(f"{i.name.text} in {_number(i.lo)}..{_number(i.hi)}" for i in item.family) + "]"
        return [
            _Unit(f"rule {item.name.text}{family}{desc}:", sp.line, max(sp.line, when_line - 1)),
            _Unit(f"when {pred_text(item.when)}", when_line, max(when_line, min(item.when.span.end_line, allow_line - 1)),
                  indent="  ", span=item.when.span, layout=_breaking(item.when, "when ")),
            _Unit(f"allow {allowed_text(item.allow)}", allow_line, sp.end_line, indent="  ", span=item.allow.span,
                  layout=_listing("allow ", _allowed_items(item.allow))),
        ]
    if isinstance(item, cst.OtherwiseDecl):
        return [_Unit(f"otherwise allow {allowed_text(item.allow)}", sp.line, sp.end_line, span=sp,
                      layout=_listing("otherwise allow ", _allowed_items(item.allow)))]
    if isinstance(item, cst.FallbackDecl):
        values = [(f"{i.name.text} = {_item(i.value)}", i.span) for i in item.items]
        return [_Unit(f"fallback {', '.join(t for t, _ in values)}", sp.line, sp.end_line, span=sp,
                      layout=_listing("fallback ", values))]
    if isinstance(item, cst.RequireDecl):
        head = f"require {item.name.text}: "
        return [_Unit(head + pred_text(item.pred), sp.line, sp.end_line, span=sp, layout=_breaking(item.pred, head))]
    if isinstance(item, cst.ForbidDecl):  # (v2)
        desc = f" {_string(item.description)}" if item.description is not None else ""
        forbidden = ", ".join(pred_text(c, 4) for c in item.constraints)
        when = f" when {pred_text(item.when)}" if item.when is not None else ""
        return [_Unit(f"forbid {item.name.text}{desc}: {forbidden}{when}", sp.line, sp.end_line, span=sp)]
    if isinstance(item, cst.SAFETY_ITEMS):
        return _safety_units(item)
    raise TypeError(item)  # pragma: no cover


# -- the safety model (dynamics, init, hazard, safe, invariant) ---------------------------------


def dyn_text(e: cst.DynExpr) -> str:
    if isinstance(e, cst.DynIf):
        return f"if {pred_text(e.cond)} then {dyn_text(e.then)} else {dyn_text(e.other)}"
    return expr_text(e)


def _dyn_entry_text(e: cst.DynEntry) -> str:
    if isinstance(e, cst.DynInput):
        return f"{e.name.text} : {domain_text(e.domain)}"
    if isinstance(e, cst.DynDef):
        return f"{e.name.text} = {dyn_text(e.expr)}"
    if isinstance(e, cst.DynNext):
        return f"{e.name.text}' = {dyn_text(e.expr)}"
    return f"{e.name.text}' in {set_text(e.items)}"


def _safety_units(item: cst.DynamicsDecl | cst.StateDecl) -> list[_Unit]:
    sp = item.span
    if isinstance(item, cst.StateDecl):
        head = f"invariant {item.name.text}:" if item.name is not None else item.kind
        return [_Unit(f"{head} {pred_text(item.pred)}", sp.line, sp.end_line, span=sp, layout=_breaking(item.pred, f"{head} "))]
    if not item.entries:
        return [_Unit("dynamics {}", sp.line, sp.end_line)]
    first = item.entries[0].span.line
    units = [_Unit("dynamics {", sp.line, max(sp.line, first - 1) if first > sp.line else sp.line)]
    for e in item.entries:
        units.append(_Unit(_dyn_entry_text(e), e.span.line, e.span.end_line, indent="  ", span=e.span))
    units.append(_Unit("}", sp.end_line, sp.end_line))
    if units[-1].first == item.entries[-1].span.end_line:
        units[-1].first = units[-1].last = sp.end_line
    return units


_GROUPED = (cst.ControlDecl, cst.LetDecl, cst.AssumeDecl, cst.RequireDecl, cst.FallbackDecl, cst.ForbidDecl)


def _kind(item: cst.Item) -> type:
    return type(item)


def _emit_broken(u: _Unit, lines: list[_Line], inner: list[cst.Comment], out: list[str]) -> None:
    """A unit laid out over several lines: each comment inside it goes to the line of its source
    line (an end-of-line comment after that line, an own-line comment above the next one)."""
    above: list[list[str]] = [[] for _ in lines]
    after: list[list[str]] = [[] for _ in lines]
    tail: list[str] = []
    for c in u.trailing:
        line = c.span.line
        at = [i for i, l in enumerate(lines) if l.first <= line <= l.last] or [i for i, l in enumerate(lines) if l.first <= line] or [0]
        after[at[-1]].append(c.text)
    for c in inner:  # own-line comments inside the construct
        nxt = next((i for i, l in enumerate(lines) if l.first > c.span.line), None)
        (tail if nxt is None else above[nxt]).append(c.text)
    for i, l in enumerate(lines):
        indent = l.text[: len(l.text) - len(l.text.lstrip())]
        out.extend(indent + c for c in above[i] + after[i][:-1])  # several comments for one line: above it
        out.append(f"{l.text}  {after[i][-1]}" if after[i] else l.text)
    indent = lines[-1].text[: len(lines[-1].text) - len(lines[-1].text.lstrip())]
    out.extend(indent + c for c in tail)


def format_module(module: cst.Module, text: str, line_width: int = 100) -> str:
    """The canonical text of a parsed module (`text` is its source, for blank-line detection)."""
    src_lines = text.split("\n")
    layout = _Layout(line_width, {c.span.line for c in module.comments})

    def blank_between(a: int, b: int) -> bool:  # any blank source line strictly between lines a and b
        return any(not src_lines[i - 1].strip() for i in range(a + 1, b) if 0 < i <= len(src_lines))

    groups = [(item, _units(item)) for item in module.items]
    flat = [u for _, units in groups for u in units]
    tail: list[cst.Comment] = []
    # Attach each comment: own-line -> leading of the next unit; end-of-line -> trailing of the
    # unit covering that line.
    for c in module.comments:
        line = c.span.line
        if not c.own_line:
            owner = None
            for u in flat:
                if u.first <= line <= u.last:
                    owner = u
            if owner is None:  # e.g. after a construct whose unit ends earlier: nearest before
                before = [u for u in flat if u.last <= line]
                owner = before[-1] if before else None
            if owner is not None:
                owner.trailing.append(c)
                continue
        inside = [u for u in flat if u.span is not None and u.span.line < line <= u.span.end_line]
        nxt = inside[-1] if inside else next((u for u in flat if u.first > line), None)
        if nxt is None:
            tail.append(c)
        else:
            nxt.leading.append(c)

    widths: dict[int, int] = {}
    for u in flat:
        if u.align_group is not None and u.trailing:
            widths[u.align_group] = max(widths.get(u.align_group, 0), len(u.text))

    out: list[str] = []
    prev_item: cst.Item | None = None
    prev_last = 0
    for item, units in groups:
        first_line = units[0].leading[0].span.line if units[0].leading else units[0].first
        if prev_item is not None:
            same_group = isinstance(item, _GROUPED) and _kind(item) is _kind(prev_item)
            if not same_group or blank_between(prev_last, first_line):
                out.append("")
        for u in units:
            lines = u.lines(layout)
            inner: list[cst.Comment] = []
            if len(lines) > 1:  # own-line comments inside the construct stay inside it
                inner = [c for c in u.leading if u.span is not None and u.span.line < c.span.line <= u.span.end_line]
                u.leading = [c for c in u.leading if c not in inner]
            prev_c_line = None
            for i, c in enumerate(u.leading):
                if prev_c_line is not None and blank_between(prev_c_line, c.span.line) and u is units[0]:
                    out.append("")
                out.append(u.indent + c.text)
                prev_c_line = c.span.line
            if u.leading and u is units[0] and blank_between(u.leading[-1].span.line, u.first):
                out.append("")
            if len(lines) > 1:
                _emit_broken(u, lines, inner, out)
                continue
            line = lines[0].text
            if u.trailing:
                extra = u.trailing[:-1]
                for c in extra:  # several end-of-line comments for one unit: keep them above it
                    out.append(u.indent + c.text)
                pad = " " * max(0, widths.get(u.align_group, 0) - len(u.text)) if u.align_group is not None else ""
                line = f"{line}{pad}  {u.trailing[-1].text}"
            out.append(line)
        prev_item = item
        prev_last = units[-1].last
    if tail:
        if out:
            out.append("")
        prev = None
        for c in tail:
            if prev is not None and blank_between(prev, c.span.line):
                out.append("")
            out.append(c.text)
            prev = c.span.line
    return "\n".join(out) + "\n" if out else ""


# ---------------------------------------------------------------------------------------------
# Entry point with the meaning check
# ---------------------------------------------------------------------------------------------


def _strip(value: Any) -> Any:
    """An IR dump without what formatting may change: spans, source texts, and the grouping of
    `and` / `or` (the canonical form drops parentheses around nested conjunctions)."""
    if isinstance(value, dict):
        if value.get("kind") in ("and", "or"):
            args: list[Any] = []
            for a in value["args"]:
                a = _strip(a)
                args.extend(a["args"] if isinstance(a, dict) and a.get("kind") == value["kind"] else [a])
            return {"kind": value["kind"], "args": args}
        return {k: _strip(v) for k, v in value.items() if k not in ("span", "text", "source_path")}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def meaning(text: str) -> Any:
    """What formatting must keep: the IR without spans when the text lowers, else the diagnostics' codes."""
    from numerla_dsl.frontend import check_with_safety

    result, safety, diags = check_with_safety(text)
    if result is None:
        return ("errors", sorted(d.code for d in diags))
    kept = _strip(result.model_dump(mode="json"))
    return kept if safety is None else (kept, _strip(safety.model_dump(mode="json")))


def format_text(text: str, path: str | None = None, line_width: int = 100) -> str:
    """The canonical form of `text`, wrapped at `line_width`; FormatError on syntax errors (nothing is guessed)."""
    parsed = parse_module(text, path)
    if parsed.diagnostics:
        raise FormatError("the file has syntax errors; fix them first", parsed.diagnostics)
    out = format_module(parsed.module, text, line_width)
    again = parse_module(out, path)
    if again.diagnostics or sorted(c.text for c in again.module.comments) != sorted(c.text for c in parsed.module.comments):
        raise FormatError("internal error: the formatted text does not parse back the same")
    if meaning(out) != meaning(text):
        raise FormatError("internal error: formatting would change the meaning; the file is left as it is")
    return out
