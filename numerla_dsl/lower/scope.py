"""Scope and declarations: the names a rule file declares (mode variables, controls, lets), the
reporting of diagnostics, exact numbers.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

from numerla_dsl import cst, ir
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.nonlinear import Term
from numerla_dsl.rational import rational_text as _q


Context = Literal["when", "let", "assume", "require", "constraint", "bound"]
_NUMBER = re.compile(r"^[+-]?(?P<mant>\d*\.?\d*)(?:[eE](?P<exp>[+-]?\d+))?$")
_COMMENT = re.compile(r"#[^\n]*")
MAX_INSTANCES = 10000  # rules one family may stand for
MAX_DIGITS = 50
MAX_EXPONENT = 50


_Lin = Term  # a lowered expression: an exact polynomial (linear in version-1 files)


@dataclass
class _Decl:
    kind: str  # "real", "enum", "control", "let"
    name: str
    span: cst.Span
    node: object = None  # the IR node (RealVar, EnumVar, Control), the let's Term or its ir.Pred (None if broken)
    order: int = 0  # item index, for "let used before it is defined"
    is_pred: bool = False  # (v2) a named predicate `let p = x > 1 and ...`


class ScopeLowering:
    """Declarations, numbers and diagnostics (a mixin of `Lowerer`, which holds the state)."""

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
        if self.index_values:  # a family instance: its index values (each a number: no name in it)
            pieces = self.index_pieces.get((span.start, span.end))
            if pieces is None:  # the text around the index names, split once per family
                pieces = self.index_pieces[(span.start, span.end)] = self.index_pattern.split(self._raw(span))
            if len(pieces) == 1:
                return pieces[0]
            shown = self.index_texts
            return "".join([piece if k % 2 == 0 else shown[piece] for k, piece in enumerate(pieces)])
        return self._raw(span)

    def _raw(self, span: cst.Span) -> str:
        raw = self.text[span.start : span.end]
        if "\n" in raw or "  " in raw or "\t" in raw:
            raw = " ".join(_COMMENT.sub("", raw).split())
        return raw

    def _suggest(self, name: str, candidates: list[str]) -> list[str]:
        close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
        return [f"did you mean `{close[0]}`?"] if close else []

    # -- numbers ----------------------------------------------------------------------------
    def number(self, text: str, span: cst.Span) -> Fraction | None:
        known = self.numbers.get(text)  # a generated table repeats its numbers; Fraction(text) is slow
        if known is not None:
            return known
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
        value = self.numbers[text] = _decimal(text, mant, exp) if m and mant.strip(".") else Fraction(text)
        return value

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
            return ir.RealVar.trusted(name=var.name.text, lo=bounds[0], hi=bounds[1], span=span)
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
        return ir.EnumVar.trusted(name=var.name.text, members=[str(v) for v, _ in values], span=span)

    def control(self, decl: cst.ControlDecl) -> ir.NumericChoice | ir.SymbolicChoice | ir.Interval | None:
        span = decl.span.to_ir()
        role = decl.role
        if isinstance(decl.domain, cst.RealDomain):
            bounds = self.real_bounds(decl.domain)
            if bounds is None:
                return None
            return ir.Interval.trusted(role=role, name=decl.name.text, lo=bounds[0], hi=bounds[1], span=span)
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
            return ir.SymbolicChoice.trusted(role=role, name=decl.name.text, choices=[str(v) for v, _ in values], span=span)
        return ir.NumericChoice.trusted(role=role, name=decl.name.text, choices=[v for v, _ in values], span=span)



def _decimal(text: str, mant: str, exp: int) -> Fraction:
    """`Fraction(text)` for a decimal literal `[+-]mant[e exp]`, from its digits (Fraction's own
    string parsing is about twice as slow; the two agree: `tests/numerla_dsl/test_lower.py`)."""
    whole, _, frac = mant.partition(".")
    n = int(whole + frac)
    if text[0] == "-":
        n = -n
    scale = len(frac) - exp
    return Fraction(n * 10**-scale) if scale <= 0 else Fraction(n, 10**scale)


def _members(members: list[str]) -> str:
    return "{" + ", ".join(members) + "}"


def _choices(ctl) -> str:
    return "{" + ", ".join(c if isinstance(c, str) else _q(c) for c in ctl.choices) + "}"
