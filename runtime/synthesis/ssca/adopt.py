"""Verify-then-adopt: write the new rule into the source, check the whole file, swap it in.

1. **Widen** the declared ranges of the mode space to take in the observed values (the edit is a
   visible comment above each widened declaration).
2. **Place** the new rule before the first rule whose `when` meets the new guard (Z3 decides,
   under the ranges and the `assume`s) and before any catch-all rule and `otherwise`; every rule
   above it is disjoint from the guard, so the new partition is exactly
   `g_{n+1} = chi_{n+1} and not chi_1 ... and not chi_{i-1}` with nothing taken from them. When the
   guard does not cover every widened mode, a second rule right after it keeps the fallback on the
   rest of the widened region, so a mode that was out-of-space before still gets exactly the fallback.
3. **Render** the candidate as source text (edits on the user's own text, so comments survive),
   then format it with the project's formatter when it is available.
4. **Verify** with the full lint (front end, every Z3 analysis, every `require`): a candidate with
   an error, an inconclusive analysis (SSC107, never a pass), or a new rule that is shadowed or
   vacuous is rejected with its diagnostics.
5. **Adopt** into a running monitor with `Monitor.swap` (one reference assignment, so between two
   steps); a rejected candidate leaves the monitor's ruleset untouched.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.ir import (
    Cmp,
    Const,
    Linear,
    NumericChoice,
    Or,
    Pred,
    RealVar,
    RulesetIR,
)
from numerla_dsl.rational import rational_text
from runtime.synthesis.ssca.regions import satisfiable

if TYPE_CHECKING:
    from numerla_dsl.compiled import Ruleset
    from runtime.embedding.monitor import Monitor

#: warnings that make a candidate useless when they are about one of the new rules
_REJECT_WARNINGS_ON_NEW = {"SSC102", "SSC103"}
#: an inconclusive analysis is never a pass
_REJECT_ALWAYS = {"SSC107"}


@dataclass(frozen=True)
class Widening:
    var: str
    old: tuple[Fraction, Fraction]
    new: tuple[Fraction, Fraction]
    observed: tuple[float, float]

    def comment(self) -> str:
        lo, hi = self.observed
        return (
            f"SSCA widened {self.var} from [{rational_text(self.old[0], source=True)}, {rational_text(self.old[1], source=True)}] "
            f"to [{rational_text(self.new[0], source=True)}, {rational_text(self.new[1], source=True)}]: observed {lo:.4g} .. {hi:.4g}"
        )


@dataclass(frozen=True)
class NewRule:
    name: str
    description: str
    when: str  # SSC source of the judgment
    allow: str  # SSC source of the allowed set
    provenance: tuple[str, ...] = ()  # comment lines written above the rule


@dataclass
class Candidate:
    """A proposed rule file: the base text with the widening and the new rules in it."""

    base_text: str
    text: str
    path: str | None
    rules: list[NewRule]
    widenings: list[Widening]
    index: int  # position of the first new rule in the new file's rules
    placement: str  # why there

    def diff(self) -> str:
        return unified_diff(self.base_text, self.text, self.path or "<ruleset>")


@dataclass
class Verification:
    ok: bool
    diagnostics: list[Diagnostic] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)  # why rejected, one line each
    ir: RulesetIR | None = None
    ruleset: "Ruleset | None" = None

    def errors(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity == "error"]


# ---------------------------------------------------------------------------------- widening


def plan_widening(
    ir: RulesetIR, samples: Sequence[Mapping[str, Any]], *, decimals: int = 0
) -> list[Widening]:
    """For each real variable whose observed values leave its declared range: the range widened to
    take them in, rounded outward (to whole numbers by default)."""
    out: list[Widening] = []
    for var in ir.mode:
        if not isinstance(var, RealVar):
            continue
        xs = [float(s[var.name]) for s in samples if var.name in s and _finite(s[var.name])]
        if not xs:
            continue
        lo, hi = min(xs), max(xs)
        new_lo = min(var.lo, _outward(Fraction(lo), decimals, down=True))
        new_hi = max(var.hi, _outward(Fraction(hi), decimals, down=False))
        if (new_lo, new_hi) != (var.lo, var.hi):
            out.append(Widening(var.name, (var.lo, var.hi), (new_lo, new_hi), (lo, hi)))
    return out


def widened_ir(ir: RulesetIR, widenings: Sequence[Widening]) -> RulesetIR:
    by_name = {w.var: w for w in widenings}
    mode = [
        v.model_copy(update={"lo": by_name[v.name].new[0], "hi": by_name[v.name].new[1]})
        if isinstance(v, RealVar) and v.name in by_name
        else v
        for v in ir.mode
    ]
    return ir.model_copy(update={"mode": mode})


def outside_old_pred(widenings: Sequence[Widening]) -> Pred:
    """The widened region: some widened variable beyond its old range."""
    atoms: list[Pred] = []
    for w in widenings:
        if w.new[1] > w.old[1]:
            atoms.append(Cmp(expr=Linear(coeffs={w.var: Fraction(1)}, const=-w.old[1]), op=">"))
        if w.new[0] < w.old[0]:
            atoms.append(Cmp(expr=Linear(coeffs={w.var: Fraction(1)}, const=-w.old[0]), op="<"))
    if not atoms:
        return Const(value=False)
    return atoms[0] if len(atoms) == 1 else Or(args=atoms)


def outside_old_source(widenings: Sequence[Widening]) -> str:
    atoms: list[str] = []
    for w in widenings:
        if w.new[1] > w.old[1]:
            atoms.append(f"{w.var} > {rational_text(w.old[1], source=True)}")
        if w.new[0] < w.old[0]:
            atoms.append(f"{w.var} < {rational_text(w.old[0], source=True)}")
    return " or ".join(atoms) if atoms else "false"


def fallback_allow_source(ir: RulesetIR) -> str:
    """An allowed set that is exactly the fallback value of every control."""
    parts = []
    for c in ir.controls:
        v = ir.fallback.values[c.name]
        parts.append(f"{c.name} == {v if isinstance(v, str) else rational_text(Fraction(v), source=True)}")
    return ", ".join(parts)


# ---------------------------------------------------------------------------------- placement


def place(ir: RulesetIR, region: Pred) -> tuple[int, str]:
    """Index for a rule over `region`: before the first rule that meets it or is a catch-all."""
    from numerla_dsl.ir import Not

    for i, rule in enumerate(ir.rules):
        meets = satisfiable(ir, rule.when, region)
        if meets is None or meets:
            why = "may meet" if meets is None else "meets"
            return i, f"before rule {rule.name!r}, the first rule whose condition {why} the new guard"
        if satisfiable(ir, Not(arg=rule.when)) is False:
            return i, f"before rule {rule.name!r}, a catch-all"
    where = "before `otherwise`" if ir.otherwise is not None else "after the last rule"
    return len(ir.rules), f"{where}: no rule meets the new guard"


# ---------------------------------------------------------------------------------- rendering


def render_candidate(
    base_text: str,
    ir: RulesetIR,
    widenings: Sequence[Widening],
    rules: Sequence[NewRule],
    index: int,
    tightened: Sequence[tuple[int, str, Sequence[str]]] = (),
) -> str:
    """The base text with the ranges widened and `rules` inserted before rule `index`;
    `tightened` replaces old rules' allowed sets: (rule index, new allow source, comment lines)."""
    lines = base_text.splitlines()
    edits: list[tuple[int, int, list[str]]] = []  # (line index, lines replaced, new lines)
    by_name = {w.var: w for w in widenings}
    for var in ir.mode:
        w = by_name.get(var.name)
        if w is None:
            continue
        if var.span is None:
            raise ValueError(f"mode variable {var.name!r} has no source span; cannot edit its range")
        li = var.span.line - 1
        line = lines[li]
        indent = line[: len(line) - len(line.lstrip())]
        start, end = var.span.column - 1, var.span.end_column - 1 if var.span.end_line == var.span.line else len(line)
        decl = line[start:end]
        new_decl, n = re.subn(
            r"\[[^\]]*\]", f"[{rational_text(w.new[0], source=True)}, {rational_text(w.new[1], source=True)}]", decl, count=1
        )
        if n != 1:
            raise ValueError(f"cannot find the range of {var.name!r} in {decl!r}")
        edits.append((li, 1, [f"{indent}# {w.comment()}", line[:start] + new_decl + line[end:]]))
    for i, allow, comments in tightened:
        rule = ir.rules[i]
        a = rule.allow.span
        if rule.span is None or a is None or a.line != a.end_line:
            raise ValueError(f"rule {rule.name!r}: cannot edit an allowed set without a one-line span")
        head = rule.span.line - 1
        if a.line - 1 == head:
            raise ValueError(f"rule {rule.name!r}: `allow` on the rule's first line is not supported")
        line = lines[a.line - 1]
        edits.append((a.line - 1, 1, [line[: a.column - 1] + allow + line[a.end_column - 1 :]]))
        edits.append((head, 1, [f"# {c}" if c else "#" for c in comments] + [lines[head]]))
    edits.append((_insertion_line(lines, ir, index), 0, _rule_block(rules)))
    # bottom-up, and at one line a replacement before an insertion, so line numbers stay valid
    for li, n, new in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        lines[li : li + n] = new
    text = "\n".join(lines) + "\n"
    return _formatted(text)


def _insertion_line(lines: list[str], ir: RulesetIR, index: int) -> int:
    if index < len(ir.rules):
        span = ir.rules[index].span
    elif ir.otherwise is not None:
        span = ir.otherwise.span
    else:
        span = None
    if span is not None:
        li = span.line - 1
        while li > 0 and lines[li - 1].lstrip().startswith("#"):  # the comment above belongs to it
            li -= 1
        return li
    last = ir.rules[-1].span if ir.rules else None
    if last is not None:
        return last.end_line  # the line after the last rule
    if ir.fallback.span is not None:
        return ir.fallback.span.line - 1
    return len(lines)


def _rule_block(rules: Sequence[NewRule]) -> list[str]:
    out: list[str] = []
    for r in rules:
        out += [f"# {p}" if p else "#" for p in r.provenance]
        desc = r.description.replace("\\", "\\\\").replace('"', '\\"')
        out += [f'rule {r.name} "{desc}":', f"  when {r.when}", f"  allow {r.allow}", ""]
    return out


def _formatted(text: str) -> str:
    """The project's canonical formatting, when the formatter exists and accepts the text."""
    try:
        from numerla_dsl import formatter
    except ImportError:
        return text
    fmt = getattr(formatter, "format_text", None) or getattr(formatter, "format_source", None)
    if fmt is None:
        return text
    try:
        out = fmt(text)
    except Exception:  # an unformattable candidate is caught by verification, with positions
        return text
    return out if isinstance(out, str) else text


def unified_diff(old: str, new: str, path: str, new_path: str | None = None) -> str:
    return "".join(
        difflib.unified_diff(
            old.splitlines(keepends=True), new.splitlines(keepends=True), f"a/{path}", f"b/{new_path or path}"
        )
    )


# ---------------------------------------------------------------------------------- verification


def verify(text: str, path: str | None, new_rule_names: Sequence[str] = (), *, timeout: float = 20.0) -> Verification:
    """The full lint on the candidate; ok only with no errors, nothing inconclusive, and every new
    rule live (not shadowed, not vacuous)."""
    from numerla_dsl import frontend
    from numerla_dsl.lint import LintOptions, lint_text

    # the standard analyses, always: a candidate is verified by Z3 or not at all
    diagnostics = list(lint_text(text, path, LintOptions(timeout=timeout)))
    reasons: list[str] = []
    for d in diagnostics:
        if d.severity == "error":
            reasons.append(f"{d.code} {d.message}")
        elif d.code in _REJECT_ALWAYS:
            reasons.append(f"{d.code} {d.message} (inconclusive is never a pass)")
        elif d.code in _REJECT_WARNINGS_ON_NEW and d.rule in new_rule_names:
            reasons.append(f"{d.code} {d.message} (a new rule must decide somewhere)")
    ir_, front = frontend.check(text, path)
    if ir_ is None and not reasons:
        reasons.append("the front end rejected the candidate")
        diagnostics += front
    if reasons:
        return Verification(False, diagnostics, reasons, ir_)
    from numerla_dsl.compiled import Ruleset

    return Verification(True, diagnostics, [], ir_, Ruleset.from_ir(ir_))


def adopt(monitor: "Monitor", verification: Verification) -> bool:
    """Swap a verified ruleset into the running monitor (atomic between two steps); a rejected
    one changes nothing. Returns whether the swap happened."""
    if not verification.ok or verification.ruleset is None:
        return False
    monitor.swap(verification.ruleset)
    return True


# ---------------------------------------------------------------------------------- helpers


def _finite(x: Any) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def _outward(q: Fraction, decimals: int, *, down: bool) -> Fraction:
    step = Fraction(1, 10**decimals)
    k = q / step
    return (math.floor(k) if down else math.ceil(k)) * step


def control_allow_source(ir: RulesetIR, control: str, values: Sequence[Fraction]) -> str:
    """`control in {...}` in declaration order, or `control <= c` / `>= c` when the set is a
    threshold set of a numeric choice (easier to review)."""
    c = ir.control(control)
    if not isinstance(c, NumericChoice):
        raise ValueError(f"{control!r} is not a discrete numeric action")
    chosen = {Fraction(v) for v in values}
    if not chosen:
        raise ValueError("an allowed set is never empty")
    all_values = set(c.choices)
    if chosen == all_values:
        return "*"
    top, bottom = max(chosen), min(chosen)
    if chosen == {v for v in all_values if v <= top}:
        return f"{control} <= {rational_text(top, source=True)}"
    if chosen == {v for v in all_values if v >= bottom}:
        return f"{control} >= {rational_text(bottom, source=True)}"
    ordered = [v for v in c.choices if v in chosen]
    return f"{control} in {{{', '.join(rational_text(v, source=True) for v in ordered)}}}"


__all__ = [
    "Candidate",
    "NewRule",
    "Verification",
    "Widening",
    "adopt",
    "control_allow_source",
    "fallback_allow_source",
    "outside_old_pred",
    "outside_old_source",
    "place",
    "plan_widening",
    "render_candidate",
    "unified_diff",
    "verify",
    "widened_ir",
]
