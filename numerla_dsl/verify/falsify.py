"""Falsification: random runs of the declared model from `init` into the hazard, confirmed exactly.

Bounded model checking (`bmc`) from `init` doubles in cost with about every decision step
(measured on the crosswalk: depth 7 in 9-30 s), and a crosswalk collision lies 15-60 decisions
deep. A rule fault usually shows on a plain run, so before BMC the pipeline simulates the model
itself behind the rules, drawing every choice the model leaves open at random (seeded):

* the initial mode: a model of `init` from Z3, each variable pinned to a random value where
  `init` lets it take one (else pushed to one side of it);
* the action: among the choices the deciding rule allows, the largest ("full throttle") in even
  runs and a random one in odd runs (an interval control: its upper end, or a random point);
* the inputs: drawn once per decision and held over its `hold` updates (a subset of the model's
  runs, where inputs may change at every update). An enumerated input starts at its first member
  and is redrawn with a per-run probability (0.02 to 0.5); a real input is, per run, fixed at its
  low end, its high end or a random value, or redrawn uniformly at every decision;
* a mode variable without an update, or `VAR' in {...}`: a random value of its range / members.

The search evaluates the model in float64 (`_Compiled`, the terms generated as Python code: the
exact evaluators take milliseconds per update) and decides with the compiled ruleset. A run that
meets an unsafe mode is then redone exactly: rationals through `partial.Partial`, every action
checked against the exact interpreter's allowed set, every mode's safety by the exact evaluator;
and the whole trace, every value pinned, is checked once more against the Z3 encoding that BMC
uses (`encode.Unrolling`).

Contract: every trace returned is a run of the model from `init` (under the rules, with inputs in
their ranges) whose last mode is unsafe, confirmed by exact arithmetic and by Z3 (sat). Finding
none proves nothing.
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable

import z3

from numerla_dsl import dynamics_ir as D
from numerla_dsl.interpreter import Interpreter
from numerla_dsl.ir import EnumVar, Interval, SymbolicChoice
from numerla_dsl.verify.encode import Unrolling, _q
from numerla_dsl.verify.encode import pin as _pin
from numerla_dsl.verify.evaluate import encode_values, evaluate_cond
from numerla_dsl.verify.partial import Partial
from numerla_dsl.verify.solver import DeadlineSolver
from numerla_dsl.verify.trace import Step, Trace, broken_at, deciding_rule

Exact = dict[str, Any]
_OPS = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "==", "!=": "!="}


@dataclass
class Found:
    """A search's outcome: the confirmed trace (None: no run met the hazard), which run found it,
    how many runs were tried and how long it took."""

    trace: Trace | None
    run: int  # which run (0-based) met the hazard; -1 without a trace
    runs: int  # runs tried
    seconds: float


class _Compiled:
    """The model's updates and its unsafe test as generated float64 functions. The lowering shares
    a definition's node wherever it is used, so the code names every node once (by identity) and
    computes the DAG, not the tree it unfolds to."""

    def __init__(self, u: Unrolling):
        self._keep: list[object] = []  # the nodes named by identity stay alive
        dyn = u.dynamics
        assert dyn is not None
        self._start()
        outs = [f"{x.var!r}: {self._visit(x.term)}" for x in dyn.updates if x.term is not None]
        updates = self._function("_updates", "{" + ", ".join(outs) + "}")
        self._start()
        unsafe = [self._visit(h.cond) for h in u.model.hazard] + [f"(not {self._visit(s.cond)})" for s in u.model.safe]
        unsafe += [f"(not ({float(v.lo)!r} <= env[{n!r}] <= {float(v.hi)!r}))" for n, v in u.reals.items()]
        src = updates + self._function("_unsafe", " or ".join(unsafe) or "False")
        namespace: dict[str, Any] = {}
        exec(compile(src, "<numerla falsify>", "exec"), namespace)  # noqa: S102: our own generated code
        self.updates: Callable[[dict], dict] = namespace["_updates"]
        self.unsafe: Callable[[dict], bool] = namespace["_unsafe"]

    def _start(self) -> None:
        self._names: dict[int, str] = {}
        self._lines: list[str] = []

    def _function(self, name: str, result: str) -> str:
        body = "".join(f"    {line}\n" for line in self._lines)
        return f"def {name}(env):\n{body}    return {result}\n\n"

    def _visit(self, node: Any) -> str:
        key = id(node)
        if key in self._names:
            return self._names[key]
        expr = self._expr(node)
        name = f"n{len(self._names)}"
        self._names[key] = name
        self._keep.append(node)
        self._lines.append(f"{name} = {expr}")
        return name

    def _expr(self, n: Any) -> str:
        if isinstance(n, D.Num):
            return repr(float(n.value))
        if isinstance(n, D.EnumConst):
            return str(n.index)
        if isinstance(n, D.Var):
            return f"env[{n.name!r}]"
        if isinstance(n, D.Add):
            return "(" + " + ".join(self._visit(a) for a in n.args) + ")" if n.args else "0.0"
        if isinstance(n, D.Mul):
            return "(" + " * ".join(self._visit(a) for a in n.args) + ")" if n.args else "1.0"
        if isinstance(n, D.Ite):
            return f"({self._visit(n.then)} if {self._visit(n.cond)} else {self._visit(n.other)})"
        if isinstance(n, D.Bool):
            return repr(n.value)
        if isinstance(n, D.Compare):
            return f"({self._visit(n.left)} {_OPS[n.op]} {self._visit(n.right)})"
        if isinstance(n, D.EnumIs):
            return f"({self._visit(n.term)} in {tuple(n.indices)!r})"
        if isinstance(n, D.All):
            return "(" + " and ".join(self._visit(a) for a in n.args) + ")" if n.args else "True"
        if isinstance(n, D.Any_):
            return "(" + " or ".join(self._visit(a) for a in n.args) + ")" if n.args else "False"
        if isinstance(n, D.Neg):
            return f"(not {self._visit(n.arg)})"
        raise TypeError(f"unknown node {type(n).__name__}")


def _random_fraction(rng: random.Random, lo: Fraction, hi: Fraction) -> Fraction:
    return lo + (hi - lo) * Fraction(rng.randrange(10001), 10000)


def init_solver(u: Unrolling, deadline: float) -> DeadlineSolver:
    # A linear `init` (the usual case) gets a linear solver: 2x faster than the default one.
    linear = all(_linear(p.cond) for p in u.model.init)
    s = DeadlineSolver(u.ctx, deadline, logic="QF_LIRA" if linear else None)
    s.add([u.holds(u.model.init, 0), u.in_space(0)])
    return s


def _linear(node: Any) -> bool:
    if isinstance(node, D.Mul) and sum(not isinstance(a, D.Num) for a in node.args) > 1:
        return False
    children = [getattr(node, f) for f in ("args", "left", "right", "then", "other", "cond", "term", "arg") if hasattr(node, f)]
    flat = [c for x in children for c in (x if isinstance(x, list) else [x]) if isinstance(c, D._Node)]
    return all(_linear(c) for c in flat)


def initial_mode(u: Unrolling, rng: random.Random, s: DeadlineSolver) -> Exact | None:
    """A random mode of `init` (in the mode space; `s` from `init_solver`), or None if Z3 cannot
    give one in time."""
    s.push()
    try:
        return _pinned_initial(u, rng, s)
    finally:
        s.pop()


def _pinned_initial(u: Unrolling, rng: random.Random, s: DeadlineSolver) -> Exact | None:
    names = [v.name for v in u.ir.mode]
    rng.shuffle(names)
    for name in names:
        x = u.mode(0)[name]
        if name in u.enums:
            options = list(range(len(u.enums[name].members)))
            rng.shuffle(options)
            tries = [x == k for k in options]
        else:
            v = u.reals[name]
            r = _q(_random_fraction(rng, v.lo, v.hi), u.ctx)
            tries = [x == r, *rng.sample([x <= r, x >= r], 2)]
        for pin in tries:
            answer = s.check([pin])
            if answer.status == "sat":
                s.add([pin])
                break
            if answer.status == "unknown":
                return None
    answer = s.check()
    return u.values(answer.model, 0) if answer.status == "sat" and answer.model is not None else None


class _Inputs:
    """One run's way of drawing the inputs (see the module docstring), in floats for the search;
    `exact_inputs` turns them into the rationals the trace records."""

    def __init__(self, u: Unrolling, rng: random.Random):
        self.rng = rng
        self.inputs = u.dynamics.inputs if u.dynamics else []
        self.change = {i.name: rng.choice((0.02, 0.05, 0.1, 0.2, 0.5)) for i in self.inputs if isinstance(i, D.ChoiceInput)}
        self.how = {i.name: rng.choice(("lo", "hi", "fixed", "fresh")) for i in self.inputs if isinstance(i, D.RealInput)}
        self.ranges = {i.name: (float(i.lo), float(i.hi)) for i in self.inputs if isinstance(i, D.RealInput)}
        self.now: dict[str, float | int] = {}
        for i in self.inputs:
            if isinstance(i, D.ChoiceInput):
                self.now[i.name] = 0
            else:
                lo, hi = self.ranges[i.name]
                how = self.how[i.name]
                self.now[i.name] = lo if how == "lo" else hi if how == "hi" else rng.uniform(lo, hi)

    def draw(self) -> dict[str, float | int]:
        for i in self.inputs:
            if isinstance(i, D.ChoiceInput):
                if self.rng.random() < self.change[i.name]:
                    self.now[i.name] = self.rng.randrange(len(i.members))
            elif self.how[i.name] == "fresh":
                self.now[i.name] = self.rng.uniform(*self.ranges[i.name])
        return dict(self.now)


def exact_inputs(u: Unrolling, drawn: dict[str, float | int]) -> dict[str, Fraction | int]:
    """A float input at its exact binary value, inside its declared range (the ends are rationals
    that a float may round past); member indices stay."""
    out: dict[str, Fraction | int] = {}
    for i in u.dynamics.inputs if u.dynamics else []:
        v = drawn[i.name]
        out[i.name] = int(v) if isinstance(i, D.ChoiceInput) else min(max(Fraction(v), i.lo), i.hi)
    return out


def _pick(u: Unrolling, decision: Any, rng: random.Random, full: bool) -> dict[str, Fraction | str] | None:
    """Chosen control values within the decision's allowed sets (None: a set is empty)."""
    out: dict[str, Fraction | str] = {}
    for c in u.ir.controls:
        if isinstance(c, Interval):
            lo, hi = decision.intervals[c.name]
            lo_open, hi_open = decision.interval_open.get(c.name, (False, False))
            if hi < lo or (hi == lo and (lo_open or hi_open)):
                return None
            mid = Fraction(lo) + (Fraction(hi) - Fraction(lo)) / 2
            out[c.name] = (mid if hi_open else Fraction(hi)) if full else (mid if lo_open or hi_open else _random_fraction(rng, Fraction(lo), Fraction(hi)))
            continue
        allowed = [k for k, ok in enumerate(decision.masks[c.name]) if ok]
        if not allowed:
            return None
        if full and not isinstance(c, SymbolicChoice):
            k = max(allowed, key=lambda i: c.choices[i])
        else:
            k = rng.choice(allowed)
        out[c.name] = c.choices[k]
    return out


def _free(u: Unrolling, rng: random.Random) -> dict[str, Fraction | int]:
    """Values for mode variables the model does not update, and `VAR' in {...}` draws."""
    updated = {x.var: x for x in u.dynamics.updates} if u.dynamics else {}
    out: dict[str, Fraction | int] = {}
    for name, v in u.reals.items():
        if name not in updated:
            out[name] = _random_fraction(rng, v.lo, v.hi)
    for name, e in u.enums.items():
        upd = updated.get(name)
        if upd is None:
            out[name] = rng.randrange(len(e.members))
        elif upd.term is None:
            out[name] = rng.choice(upd.members or [0])
    return out


def _float_env(values: dict[str, Any]) -> dict[str, Any]:
    return {k: (v if isinstance(v, int) and not isinstance(v, bool) else float(v)) for k, v in values.items()}


POOL = 32  # distinct initial modes drawn by Z3 per search
SETTLED = 10  # decisions with an unchanged mode that end a run (nothing moves any more)


def search(u: Unrolling, deadline: float, runs: int, horizon: int, seed: int = 0) -> Found:
    """Up to `runs` random runs of at most `horizon` decisions (or until the deadline); the first
    run that meets an unsafe mode and is confirmed exactly and by Z3 is the outcome's trace. A run also ends
    once its mode has not changed for `SETTLED` decisions (a search heuristic, not a claim)."""
    from numerla_dsl.compiled import Ruleset

    start = time.monotonic()
    if u.dynamics is None or not u.model.init:
        return Found(None, -1, 0, 0.0)
    compiled = _Compiled(u)
    ruleset = Ruleset.from_ir(u.ir)
    rng = random.Random(seed)
    members = {n: e.members for n, e in u.enums.items()}
    controls = [(c.name, [float(x) if not isinstance(x, str) else x for x in getattr(c, "choices", [])]) for c in u.ir.controls]
    frees_needed = _has_free(u)
    hold = u.dynamics.hold
    inits = init_solver(u, deadline)
    pool: list[Exact] = []
    for run in range(runs):
        if time.monotonic() >= deadline:
            return Found(None, -1, run, time.monotonic() - start)
        # A fresh initial mode for the first POOL runs, then one of them again (Z3 takes longer
        # to pin one than a run takes).
        init = initial_mode(u, rng, inits) if run < POOL else rng.choice(pool)
        if init is None:
            return Found(None, -1, run, time.monotonic() - start)
        if run < POOL:
            pool.append(init)
        inputs = _Inputs(u, rng)
        fmode = _float_env(encode_values(u.ir, init))
        names = list(fmode)
        choices: list[tuple[dict, list[tuple[dict, dict]]]] = []  # per decision: the action; each update's inputs, free values
        hit, still = False, 0
        for _ in range(horizon):
            shown = {n: (members[n][fmode[n]] if n in members else fmode[n]) for n in names}
            action = _pick(u, ruleset.decide(shown), rng, full=run % 2 == 0)
            if action is None:
                break
            env = dict(fmode)
            for name, floats in controls:
                v = action[name]
                env[name] = floats.index(v) if isinstance(v, str) else float(v)  # a symbolic choice is its index
            held = inputs.draw()
            env.update(held)
            drawn_all = []
            for _j in range(hold):  # all `hold` updates: a hazard inside the step ends the run after it
                frees = _free(u, rng) if frees_needed else {}
                drawn_all.append((held, frees))
                env.update(compiled.updates(env))
                if frees:
                    env.update(_float_env(frees))
                hit = hit or compiled.unsafe(env)
            choices.append((action, drawn_all))
            nxt = {n: env[n] for n in names}
            still = still + 1 if nxt == fmode else 0
            fmode = nxt
            if hit or still >= SETTLED:
                break
        if hit:
            trace = _exact(u, init, choices)
            if trace is not None and confirm(u, trace, deadline):
                return Found(trace, run, run + 1, time.monotonic() - start)
    return Found(None, -1, runs, time.monotonic() - start)


def _has_free(u: Unrolling) -> bool:
    updated = {x.var: x for x in u.dynamics.updates} if u.dynamics else {}
    return any(n not in updated or updated[n].term is None for n in [v.name for v in u.ir.mode])


def _exact(u: Unrolling, init: Exact, choices: list[tuple[dict, list[tuple[dict, dict]]]]) -> Trace | None:
    """The run redone in exact arithmetic, ending at its first unsafe mode (a decision's, or one
    between two decisions, listed on the decision that ends the step, as `read_trace` does); None
    if it is not a run into an unsafe mode there (an action the exact decision does not allow, or
    no unsafe mode: float64 rounding misled the search)."""
    interp = Interpreter(u.ir)
    partial = Partial(u.ctx)
    assert u.dynamics is not None
    hold = u.dynamics.hold
    mode: Exact = dict(init)
    steps: list[Step] = []
    for action, drawn_all in choices:
        if broken_at(u, mode, invariants=False):
            break
        decision = interp.decide(mode)
        for c in u.ir.controls:
            if isinstance(c, Interval):
                if not decision.allows(c.name, float(action[c.name])):
                    return None
            elif not decision.masks[c.name][c.choices.index(action[c.name])]:
                return None
        env = {**encode_values(u.ir, mode), **encode_values(u.ir, action)}
        inputs: Exact = {}
        between: list[str] = []
        for j, (drawn, frees) in enumerate(drawn_all):
            held = exact_inputs(u, drawn)
            env.update(held)
            partial.forget()
            env.update({x.var: partial.term(x.term, env) for x in u.dynamics.updates if x.term is not None})
            env.update(frees)
            for i in u.dynamics.inputs:
                v = held[i.name]
                inputs[i.name if j == 0 else f"{i.name}@{j}"] = i.members[int(v)] if isinstance(i, D.ChoiceInput) else v
            if j < hold - 1:
                between += [f"{b} (after update {j + 1} of {hold})" for b in broken_at(u, _named(u, env), invariants=False)]
        steps.append(Step(mode, rule=deciding_rule(u.ir, mode), action=dict(action), inputs=inputs, broken=broken_at(u, mode)))
        mode = _named(u, env)
        if between:
            steps.append(Step(mode, broken=between + broken_at(u, mode)))
            return Trace(steps)
    if not broken_at(u, mode, invariants=False):
        return None
    return Trace([*steps, Step(mode, broken=broken_at(u, mode))])


def _named(u: Unrolling, env: dict[str, Any]) -> Exact:
    out: Exact = {}
    for v in u.ir.mode:
        x = env[v.name]
        out[v.name] = v.members[int(x)] if isinstance(v, EnumVar) else Fraction(x)
    return out


def confirm(u: Unrolling, trace: Trace, deadline: float) -> bool:
    """Every step of the trace, its mode, action, inputs and next mode pinned, satisfies the Z3
    transition BMC unrolls (built once, checked per step); the first mode satisfies `init`, every
    mode before the last is safe, and the last step ends unsafe (at its end or between)."""
    n = len(trace.steps) - 1
    s = DeadlineSolver(u.ctx, deadline)
    if n == 0:
        return s.check([u.holds(u.model.init, 0), *u.enums_valid(0), *_pins(u, u.mode(0), trace.steps[0].mode),
                        z3.Not(u.safe(0))]).status == "sat"
    s.add([*u.enums_valid(0), u.safe(0), *u.step(0)])
    for t in range(n):
        now, nxt = trace.steps[t], trace.steps[t + 1]
        pins = _pins(u, u.mode(0), now.mode) + _pins(u, u.controls(0), now.action or {}) + _pins(u, u.mode(1), nxt.mode)
        for key, value in (now.inputs or {}).items():
            name, _, j = key.partition("@")
            pins += _pins(u, {name: u.inputs(0, int(j or 0))[name]}, {name: value})
        if t == 0:
            pins.append(u.holds(u.model.init, 0))
        last = z3.Not(z3.And(u.between_safe(0), u.safe(1))) if t == n - 1 else u.between_safe(0)
        if s.check([*pins, last]).status != "sat":
            return False
    return True


def _pins(u: Unrolling, symbols: dict[str, z3.ExprRef], values: Exact) -> list[z3.BoolRef]:
    out = []
    for name, value in values.items():
        if name in u.enums or isinstance(value, str):
            out.append(symbols[name] == _enum_index(u, name, value))
        else:
            out.append(symbols[name] == _pin(u, name, value))
    return out


def _enum_index(u: Unrolling, name: str, value: Any) -> int:
    if name in u.enums:
        return u.enums[name].members.index(value)
    for i in u.dynamics.inputs if u.dynamics else []:
        if i.name == name and isinstance(i, D.ChoiceInput):
            return i.members.index(value)
    c = next(c for c in u.ir.controls if c.name == name)
    return c.choices.index(value)


__all__ = ["Found", "search", "confirm", "initial_mode", "evaluate_cond"]
