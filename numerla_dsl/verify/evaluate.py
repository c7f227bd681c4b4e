"""Exact evaluation of the safety model's terms and conditions on concrete values.

The reference semantics of `numerla_dsl.dynamics_ir` (the Z3 encoding in `verify.encode` is tested
against it): reals are `Fraction`s (a float argument is taken at its exact binary value), an
enumerated value is its member index. `step` computes the next mode of one transition for given
inputs; `numerla explain --step` and the counterexample replays use it.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Mapping, Union

from numerla_dsl import dynamics_ir as D
from numerla_dsl.ir import COMPARE, EnumVar, RulesetIR

Value = Union[Fraction, int]


def evaluate_term(t: D.Term, env: Mapping[str, Value]) -> Value:
    """The value of `t`; `env` maps every mode variable, control and input the term uses."""
    if isinstance(t, D.Num):
        return t.value
    if isinstance(t, D.EnumConst):
        return t.index
    if isinstance(t, D.Var):
        value = env[t.name]
        return value if isinstance(value, int) and not isinstance(value, bool) else Fraction(value)
    if isinstance(t, D.Add):
        return sum((Fraction(evaluate_term(a, env)) for a in t.args), Fraction(0))
    if isinstance(t, D.Mul):
        out = Fraction(1)
        for a in t.args:
            out *= Fraction(evaluate_term(a, env))
        return out
    if isinstance(t, D.Ite):
        return evaluate_term(t.then if evaluate_cond(t.cond, env) else t.other, env)
    raise TypeError(f"unknown term {type(t).__name__}")


def evaluate_cond(c: D.Cond, env: Mapping[str, Value]) -> bool:
    if isinstance(c, D.Bool):
        return c.value
    if isinstance(c, D.Compare):
        return COMPARE[c.op](Fraction(evaluate_term(c.left, env)), Fraction(evaluate_term(c.right, env)))
    if isinstance(c, D.EnumIs):
        return int(evaluate_term(c.term, env)) in c.indices
    if isinstance(c, D.All):
        return all(evaluate_cond(a, env) for a in c.args)
    if isinstance(c, D.Any_):
        return any(evaluate_cond(a, env) for a in c.args)
    if isinstance(c, D.Neg):
        return not evaluate_cond(c.arg, env)
    raise TypeError(f"unknown condition {type(c).__name__}")


def encode_values(ruleset: RulesetIR, values: Mapping[str, object]) -> dict[str, Value]:
    """Mode, control and input values by name -> the evaluator's encoding (member names -> indices)."""
    out: dict[str, Value] = {}
    enums = {v.name: v.members for v in ruleset.mode if isinstance(v, EnumVar)}
    symbolic = {c.name: list(c.choices) for c in ruleset.controls if c.kind == "symbolic_choice"}
    for name, value in values.items():
        members = enums.get(name) or symbolic.get(name)
        if members is not None and isinstance(value, str):
            out[name] = members.index(value)
        elif isinstance(value, int) and not isinstance(value, bool) and members is not None:
            out[name] = value
        else:
            out[name] = Fraction(value)  # type: ignore[arg-type]
    return out


def step(dynamics: D.Dynamics, env: Mapping[str, Value]) -> dict[str, Value | None]:
    """The next value of every updated variable (None for `VAR' in {...}`: any of the members)."""
    out: dict[str, Value | None] = {}
    for u in dynamics.updates:
        out[u.var] = None if u.term is None else evaluate_term(u.term, env)
    return out


def holds(preds: list[D.StatePred], env: Mapping[str, Value]) -> bool:
    return all(evaluate_cond(p.cond, env) for p in preds)
