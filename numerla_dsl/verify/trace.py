"""Counterexample traces of the safety analyses: per step the mode, the deciding rule, the action and
the inputs, read from a Z3 model and checked again with the exact evaluator and interpreter.

A `Trace` is what `numerla verify` prints and writes (json), what `numerla explain --step` replays one
step of, and what the mutation test replays in the environment.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import z3

from numerla_dsl import dynamics_ir as D
from numerla_dsl.interpreter import Interpreter
from numerla_dsl.ir import EnumVar, RealVar, RulesetIR
from numerla_dsl.verify.encode import Unrolling
from numerla_dsl.verify.evaluate import encode_values, evaluate_cond

Exact = dict[str, Fraction | str]


@dataclass
class Step:
    mode: Exact
    rule: str | None = None  # the deciding rule; "otherwise" / "fallback" otherwise; None on the last step
    action: Exact | None = None
    inputs: Exact | None = None
    broken: list[str] = field(default_factory=list)  # what fails at this mode (hazard, invariant names)

    def to_json(self) -> dict[str, Any]:
        return {
            "mode": _floats(self.mode),
            "rule": self.rule,
            "action": _floats(self.action) if self.action is not None else None,
            "inputs": _floats(self.inputs) if self.inputs is not None else None,
            "broken": list(self.broken),
            "exact": {k: str(v) for k, v in self.mode.items() if isinstance(v, Fraction)},
        }


@dataclass
class Trace:
    steps: list[Step]

    def to_json(self) -> list[dict[str, Any]]:
        return [s.to_json() for s in self.steps]

    def lines(self) -> list[str]:
        out = []
        for t, s in enumerate(self.steps):
            mode = ", ".join(f"{k}={_show(v)}" for k, v in s.mode.items())
            line = f"step {t}: {mode}"
            if s.rule is not None:
                action = ", ".join(f"{k}={_show(v)}" for k, v in (s.action or {}).items())
                line += f"  | {s.rule} -> {action}"
                if s.inputs:
                    line += "  | inputs " + ", ".join(f"{k}={_show(v)}" for k, v in s.inputs.items())
            if s.broken:
                line += "  <- " + ", ".join(s.broken)
            out.append(line)
        return out


def deciding_rule(ruleset: RulesetIR, mode: Exact) -> str:
    """The name of what decides at the exact mode: a rule, `otherwise`, or `fallback`."""
    values: dict[str, Any] = {}
    for v in ruleset.mode:
        x = mode[v.name]
        if isinstance(v, RealVar):
            if not v.lo <= Fraction(x) <= v.hi:
                return "fallback"
            values[v.name] = Fraction(x)
        else:
            assert isinstance(v, EnumVar)
            values[v.name] = v.members.index(str(x))
    k = Interpreter(ruleset).deciding_index(values)
    if k is not None:
        return ruleset.rules[k].name
    return "otherwise" if ruleset.otherwise is not None else "fallback"


def broken_at(u: Unrolling, mode: Exact, invariants: bool = True) -> list[str]:
    """The hazards, safe sets, ranges (and invariants) the exact mode violates, by name."""
    env = encode_values(u.ir, mode)
    out: list[str] = []
    for v in u.ir.mode:
        if isinstance(v, RealVar) and not v.lo <= Fraction(mode[v.name]) <= v.hi:
            out.append(f"{v.name} outside [{v.lo}, {v.hi}]")
    out += [f"hazard `{h.text}`" for h in u.model.hazard if evaluate_cond(h.cond, env)]
    out += [f"safe `{s.text}` fails" for s in u.model.safe if not evaluate_cond(s.cond, env)]
    if invariants:
        out += [f"invariant `{i.name}` fails" for i in u.model.invariants if not evaluate_cond(i.cond, env)]
    return out


def read_trace(u: Unrolling, model: z3.ModelRef, first: int, last: int) -> Trace:
    """Steps first..last of a model (the last one without a decision). A hazard met between two
    decisions (`hold` > 1) is listed on the step that ends it."""
    steps: list[Step] = []
    hold = u.dynamics.hold if u.dynamics else 1
    between: list[str] = []
    for t in range(first, last + 1):
        mode = u.values(model, t)
        step = Step(mode, broken=between + broken_at(u, mode))
        between = []
        if t < last:
            step.rule = deciding_rule(u.ir, mode)
            step.action = u.chosen(model, t)
            step.inputs = {}
            for j in range(hold):
                step.inputs.update({(k if j == 0 else f"{k}@{j}"): v for k, v in u.drawn(model, t, j).items()})
            for j in range(1, hold):
                between += [f"{b} (after update {j} of {hold})" for b in broken_at(u, u.values(model, t, j), invariants=False)]
        steps.append(step)
    return Trace(steps)


def _floats(values: Exact) -> dict[str, float | str]:
    return {k: float(v) if isinstance(v, Fraction) else v for k, v in values.items()}


def _show(v: Fraction | str) -> str:
    if isinstance(v, str):
        return v
    f = float(v)
    return str(int(f)) if f.is_integer() else f"{f:.6g}"


def replay_command(path: str, mode: dict[str, Any], action: dict[str, Any], inputs: dict[str, Any]) -> str:
    """The `numerla explain --step` call that replays a transition (reals as exact decimals or p/q);
    `numerla_dsl.verify.step` runs it."""

    def show(v: Any) -> str:
        return str(v) if isinstance(v, (str, Fraction)) else repr(v)

    parts = [f"--mode {shlex.quote(f'{k}={show(v)}')}" for k, v in mode.items()]
    parts += [f"--action {shlex.quote(f'{k}={show(v)}')}" for k, v in action.items()]
    parts += [f"--input {shlex.quote(f'{k}={show(v)}')}" for k, v in inputs.items()]
    return f"numerla explain {shlex.quote(path)} --step " + " ".join(parts)


__all__ = ["Step", "Trace", "deciding_rule", "read_trace", "broken_at", "D", "replay_command"]
