"""`numerla explain FILE --step`: replay one transition of the safety model exactly.

Given a mode, an action (`--action NAME=VALUE`) and the inputs (`--input NAME=VALUE`, the same
value at every update step, or `NAME@J=VALUE` for update J of a held decision), it prints the rule
that decides, whether it allows the action, the next mode (the model's updates evaluated with exact
rationals, `verify.evaluate`) and which of `hazard`, `safe` and the invariants hold before and
after. It is how an SSC109 counterexample is checked by hand (the diagnostic prints the command).
A mode variable without an update is free: it is shown as `free`.
"""

from __future__ import annotations

import json
from fractions import Fraction
from typing import Any

from numerla_dsl import dynamics_ir as D
from numerla_dsl.verify.evaluate import encode_values, evaluate_cond, evaluate_term


def _pairs(pairs: list[str], what: str) -> tuple[dict[str, str], list[str]]:
    out, errors = {}, []
    for p in pairs:
        if "=" not in p:
            errors.append(f"--{what} {p!r}: write NAME=VALUE")
            continue
        k, v = p.split("=", 1)
        out[k.strip()] = v.strip()
    return out, errors


def _number(text: str) -> Fraction:
    return Fraction(text)


def run(path: str, mode_pairs: list[str], action_pairs: list[str], input_pairs: list[str], fmt: str = "text") -> tuple[int, str, str]:
    """(exit code, stdout, stderr): 0 replayed, 1 the file has errors, 2 usage error."""
    from numerla_dsl.frontend import check_with_safety, read_source
    from numerla_dsl.ir import EnumVar, SymbolicChoice
    from numerla_dsl.lint import FileResult
    from numerla_dsl.render import render_text
    from numerla_dsl.verify.trace import deciding_rule

    text, diags = read_source(path)
    if text is None:
        return 2, "", render_text([FileResult(path, None, diags)], summary=False)
    ruleset, model, diags = check_with_safety(text, path)
    if ruleset is None:
        return (2 if any(d.code == "SSC000" for d in diags) else 1), "", render_text([FileResult(path, text, diags)])
    if model is None or model.dynamics is None:
        return 2, "", f"error: {path} has no `dynamics` block to step\n"
    dyn = model.dynamics
    raw_mode, e1 = _pairs(mode_pairs, "mode")
    raw_action, e2 = _pairs(action_pairs, "action")
    raw_inputs, e3 = _pairs(input_pairs, "input")
    errors = e1 + e2 + e3
    values: dict[str, Any] = {}
    try:
        for v in ruleset.mode:
            if v.name not in raw_mode:
                errors.append(f"--mode {v.name}=... is missing")
                continue
            values[v.name] = raw_mode[v.name] if isinstance(v, EnumVar) else _number(raw_mode[v.name])
        action: dict[str, Any] = {}
        for c in ruleset.controls:
            if c.name not in raw_action:
                errors.append(f"--action {c.name}=... is missing")
                continue
            action[c.name] = raw_action[c.name] if isinstance(c, SymbolicChoice) else _number(raw_action[c.name])
        per_step: list[dict[str, Any]] = []
        for j in range(dyn.hold):
            drawn: dict[str, Any] = {}
            for i in dyn.inputs:
                raw = raw_inputs.get(f"{i.name}@{j}" if j else i.name, raw_inputs.get(i.name))
                if raw is None:
                    errors.append(f"--input {i.name}=... is missing")
                    continue
                if isinstance(i, D.ChoiceInput):
                    if raw not in i.members:
                        errors.append(f"--input {i.name}: {raw!r} is not one of {', '.join(i.members)}")
                        continue
                    drawn[i.name] = i.members.index(raw)
                else:
                    drawn[i.name] = _number(raw)
            per_step.append(drawn)
    except (ValueError, ZeroDivisionError) as e:
        errors.append(f"not a number: {e}")
    if errors:
        return 2, "", "".join(f"error: {e}\n" for e in sorted(set(errors)))
    for v in ruleset.mode:
        if isinstance(v, EnumVar) and values[v.name] not in v.members:
            return 2, "", f"error: {v.name}={values[v.name]!r} is not one of {', '.join(v.members)}\n"
    from numerla_dsl.interpreter import Interpreter

    shown = {k: (v if isinstance(v, str) else float(v)) for k, v in values.items()}
    decision = Interpreter(ruleset).decide(shown)
    rule = deciding_rule(ruleset, values)
    allowed = True
    for c in ruleset.controls:
        if hasattr(c, "choices"):
            choices = list(c.choices)
            value = action[c.name]
            if value not in choices:
                return 2, "", f"error: {c.name}={value} is not one of its choices\n"
            allowed &= bool(decision.masks[c.name][choices.index(value)])
        else:
            lo, hi = decision.intervals[c.name]
            allowed &= lo <= float(action[c.name]) <= hi
    env = encode_values(ruleset, values)
    env.update(encode_values(ruleset, action))
    free: set[str] = set()
    for j in range(dyn.hold):
        env.update(per_step[j])
        new = {}
        for u in dyn.updates:
            if u.term is not None:
                new[u.var] = evaluate_term(u.term, env)
        env.update(new)
    updated = {u.var for u in dyn.updates if u.term is not None}
    free = {v.name for v in ruleset.mode} - updated
    nxt: dict[str, Any] = {}
    for v in ruleset.mode:
        if v.name in free:
            nxt[v.name] = "free"
        elif isinstance(v, EnumVar):
            nxt[v.name] = v.members[int(env[v.name])]
        else:
            nxt[v.name] = Fraction(env[v.name])
    before = _status(model, ruleset, values)
    after = _status(model, ruleset, nxt) if not free else {}
    if fmt == "json":
        doc = {"file": path, "rule": rule, "allowed": allowed, "next_mode": {k: (float(v) if isinstance(v, Fraction) else v) for k, v in nxt.items()},
               "exact": {k: str(v) for k, v in nxt.items() if isinstance(v, Fraction)}, "before": before, "after": after}
        return 0, json.dumps(doc, indent=2) + "\n", ""
    out = [f"mode: {_line(values)}", f"decided by {rule}; action {_line(action)} is {'allowed' if allowed else 'NOT allowed'}",
           f"next mode: {_line(nxt)}"]
    for label, status in (("before", before), ("after", after)):
        if status:
            out.append(f"{label}: " + ", ".join(f"{k} {'holds' if ok else 'fails'}" for k, ok in status.items()))
    return 0, "\n".join(out) + "\n", ""


def _status(model: D.SafetyModel, ruleset, mode: dict[str, Any]) -> dict[str, bool]:
    env = encode_values(ruleset, mode)
    out = {f"hazard `{h.text}`": evaluate_cond(h.cond, env) for h in model.hazard}
    out |= {f"safe `{s.text}`": evaluate_cond(s.cond, env) for s in model.safe}
    out |= {f"invariant `{i.name}`": evaluate_cond(i.cond, env) for i in model.invariants}
    return out


def _line(values: dict[str, Any]) -> str:
    from numerla_dsl.verify.trace import _show

    return ", ".join(f"{k}={v if isinstance(v, str) else _show(v)}" for k, v in values.items())
