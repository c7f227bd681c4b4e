"""Explaining a decision: the deciding rule, why earlier rules failed, the allowed set.

`explain(ruleset, mode)` is the evaluation (the compiled decision, plus the first failed conjunct
of each earlier rule from the exact interpreter); `run` is `numerla explain FILE --mode
NAME=VALUE ...`, which reads the command line's pairs against the file's mode space and renders
the answer as text or JSON.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl import strict_json
from numerla_dsl.decision import Decision
from numerla_dsl.rational import rational_text

if TYPE_CHECKING:
    from numerla_dsl.compiled import Ruleset


@dataclass(frozen=True)
class FailedConjunct:
    """Why an earlier rule did not decide: the first conjunct of its `when` that is false."""

    rule: str
    index: int
    text: str | None
    span: I.Span | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "rule": self.rule,
            "index": self.index,
            "text": self.text,
            "span": None if self.span is None else self.span.model_dump(),
        }


@dataclass(frozen=True)
class Explanation:
    decision: Decision
    failed: list[FailedConjunct]  # every rule tried before the deciding one, in order

    def to_dict(self) -> dict[str, Any]:
        return {"decision": self.decision.to_dict(), "failed": [f.to_dict() for f in self.failed]}


def explain(ruleset: "Ruleset", mode: Mapping[str, Any] | Sequence[float] | np.ndarray) -> Explanation:
    """The decision plus, for each rule tried before the deciding one, its first failed conjunct."""
    from numerla_dsl.interpreter import Interpreter

    decision = ruleset.decide(mode)
    failed: list[FailedConjunct] = []
    if not decision.out_of_space:
        ir = ruleset.ir
        interp = Interpreter(ir)
        values = interp.read(mode)
        assert not isinstance(values, Decision)
        stop = decision.index if decision.source == "rule" else len(ir.rules)
        if decision.reason_code == "empty_set":
            stop = interp.deciding_index(values)
        for i, rule in enumerate(ir.rules[:stop]):
            node = interp.first_failed(rule.when, values)
            failed.append(FailedConjunct(rule.name, i, getattr(node, "text", None), getattr(node, "span", None) or rule.span))
    return Explanation(decision, failed)


def parse_mode_args(ruleset_ir: I.RulesetIR, pairs: list[str]) -> tuple[dict[str, Any], list[str]]:
    """`NAME=VALUE` pairs -> a mode mapping, and usage errors (unknown names, non-numbers)."""
    names = {v.name: v for v in ruleset_ir.mode}
    mode: dict[str, Any] = {}
    errors: list[str] = []
    for pair in pairs:
        name, sep, raw = pair.partition("=")
        name, raw = name.strip(), raw.strip()
        if not sep or not name:
            errors.append(f"--mode {pair!r}: expected NAME=VALUE")
            continue
        var = names.get(name)
        if var is None:
            close = difflib.get_close_matches(name, list(names), n=1)
            hint = f"; did you mean `{close[0]}`?" if close else f"; the mode variables are {', '.join(names)}"
            errors.append(f"--mode {pair!r}: `{name}` is not a mode variable{hint}")
            continue
        if name in mode:
            errors.append(f"--mode {pair!r}: `{name}` is given twice")
            continue
        if isinstance(var, I.EnumVar):
            # A member name, or its index (members are names, so digits can only be an index);
            # an unknown member is out of the mode space: the fallback says so.
            mode[name] = int(raw) if raw.isascii() and raw.isdigit() else raw  # not "²": isdigit, yet no int
        else:
            try:
                mode[name] = float(raw)
            except ValueError:
                errors.append(f"--mode {pair!r}: `{raw}` is not a number (`{name}` is real)")
    return mode, errors


def _allowed(ruleset_ir: I.RulesetIR, decision: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for ctl in ruleset_ir.controls:
        if isinstance(ctl, I.Interval):
            lo, hi = decision.intervals[ctl.name]
            lo_open, hi_open = decision.interval_open.get(ctl.name, (False, False))
            out[ctl.name] = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open}
        else:
            mask = decision.masks[ctl.name]
            out[ctl.name] = [c if isinstance(c, str) else float(c) for c, ok in zip(ctl.choices, mask) if ok]
    return out


def _allowed_lines(ruleset_ir: I.RulesetIR, decision: Any) -> list[str]:
    lines: list[str] = []
    for ctl in ruleset_ir.controls:
        if isinstance(ctl, I.Interval):
            lo, hi = decision.intervals[ctl.name]
            lo_open, hi_open = decision.interval_open.get(ctl.name, (False, False))
            if lo > hi or (lo == hi and (lo_open or hi_open)):
                lines.append(f"  {ctl.name}: nothing")
            else:
                lines.append(f"  {ctl.name} in {'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}")
        else:
            mask = decision.masks[ctl.name]
            chosen = [c if isinstance(c, str) else rational_text(c) for c, ok in zip(ctl.choices, mask) if ok]
            lines.append(f"  {ctl.name} in {{{', '.join(chosen)}}}" if chosen else f"  {ctl.name}: nothing")
    return lines


def _num(x: float) -> str:
    if math.isfinite(x) and float(x).is_integer():
        return str(int(x))
    return repr(float(x))


def run(path: str, pairs: list[str], fmt: str = "text") -> tuple[int, str, str]:
    """(exit code, stdout, stderr): 0 explained, 1 the rule file has errors, 2 usage error."""
    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.frontend import check, read_source
    from numerla_dsl.lint import FileResult
    from numerla_dsl.render import render_text

    text, diags = read_source(path)
    if text is None:
        return 2, "", render_text([FileResult(path, None, diags)], summary=False)
    ruleset_ir, diags = check(text, path)
    if ruleset_ir is None:
        code = 2 if any(d.code == "SSC000" for d in diags) else 1
        return code, "", render_text([FileResult(path, text, diags)])
    mode, errors = parse_mode_args(ruleset_ir, pairs)
    if errors:
        return 2, "", "".join(f"error: {e}\n" for e in errors)
    ruleset = Ruleset.from_ir(ruleset_ir)
    explanation = explain(ruleset, mode)
    decision = explanation.decision
    rules = {r.name: r for r in ruleset_ir.rules}
    if fmt == "json":
        doc = {
            "file": path,
            "mode": mode,
            "rule": decision.rule,
            "source": decision.source,
            "reason": decision.reason,
            "reason_code": decision.reason_code,
            "out_of_space": decision.out_of_space,
            "failed": [f.to_dict() for f in explanation.failed],
            "allowed": _allowed(ruleset_ir, decision),
        }
        return 0, strict_json.dumps(doc, indent=2) + "\n", ""
    out: list[str] = []
    def show(name: str, v: Any) -> str:
        var = ruleset_ir.mode_var(name)
        if isinstance(var, I.EnumVar) and isinstance(v, int):
            return f"{var.members[v]} (index {v})" if 0 <= v < len(var.members) else f"index {v}"
        return v if isinstance(v, str) else _num(v)

    shown = ", ".join(f"{k}={show(k, v)}" for k, v in mode.items())
    out.append(f"mode: {shown or '(none given)'}")
    for f in explanation.failed:
        where = f" (line {rules[f.rule].span.line})" if rules[f.rule].span else ""
        why = f"`{f.text}` is false" if f.text else "its condition is false"
        out.append(f"  rule {f.rule}{where} does not apply: {why}")
    if decision.source == "rule":
        r = rules[decision.rule]
        desc = f' "{r.description}"' if r.description else ""
        out.append(f"decided by rule {decision.rule}{desc} (line {r.span.line if r.span else '?'})")
    elif decision.source == "otherwise":
        line = ruleset_ir.otherwise.span.line if ruleset_ir.otherwise and ruleset_ir.otherwise.span else "?"
        out.append(f"decided by otherwise (line {line}): no rule applies")
    else:
        out.append(f"the fallback applies: {decision.reason}")
        if decision.out_of_space:
            out.append("  (the mode is outside the declared mode space: a candidate for a new rule)")
    out.append("allowed:")
    out.extend(_allowed_lines(ruleset_ir, decision))
    return 0, "\n".join(out) + "\n", ""
