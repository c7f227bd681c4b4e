"""`numerla conform`: hold a rule file's declared dynamics to the real simulator.

Drives the environment behind the rule file's shield (`runtime.embedding.monitor.Monitor`) with a random and
a full-throttle policy over many seeds, and checks every observed transition (mode, executed
action, next mode; the modes are `info["mode"]`) against the `dynamics` block: there must be
values of the inputs (at every update step between two decisions) and of the modes in between
such that the model's updates give the observed next mode. The check is a Z3 query per
transition on the encoding `numerla verify` proves things about (`numerla_dsl.verify.encode`),
so what conforms here is exactly what the proof assumed.

Tolerance (documented, the only inexact part): `info["mode"]` holds the env's float64 values,
integrated step by step in floating point, while the model is exact; a real next value may differ
from the model's by at most `tolerance` (default 1e-9, absolute). Observed values enter the solver
as their shortest decimal (`repr`), within half an ulp of the float. Enumerated values match
exactly.
A step that ends in a collision stops the simulation at the overlap (`CrosswalkEnv._simulate`), so
its next mode may be the mode after any of the `hold` updates.

Every violation is reported with the policy, the seed, the step and the variables that no input
explains. gymnasium and highway-env are imported inside the functions that need them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Callable, Iterable

POLICIES = ("random", "full-throttle")


@dataclass
class Violation:
    policy: str
    seed: int
    step: int  # the decision step of the episode whose transition broke the model
    mode: dict[str, Any]
    action: dict[str, Any]
    next_mode: dict[str, Any]
    unexplained: list[str]  # variables no input explains (each checked with the others free)

    def to_json(self) -> dict[str, Any]:
        return {"policy": self.policy, "seed": self.seed, "step": self.step, "mode": self.mode, "action": self.action,
                "next_mode": self.next_mode, "unexplained": self.unexplained}


@dataclass
class ConformReport:
    env: str
    transitions: int = 0
    episodes: int = 0
    collisions: int = 0
    violations: list[Violation] = field(default_factory=list)
    per_policy: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"env": self.env, "transitions": self.transitions, "episodes": self.episodes, "collisions": self.collisions,
                "transitions_per_policy": self.per_policy, "violations": [v.to_json() for v in self.violations]}


class TransitionChecker:
    """Checks one observed transition: the updates are evaluated exactly where they do not depend
    on an input (`numerla_dsl.verify.partial`); what is left goes to Z3 with the inputs' ranges."""

    def __init__(self, ruleset, model, tolerance: float = 1e-9):
        import z3

        from numerla_dsl.verify.partial import Partial

        self.z3 = z3
        self.ctx = z3.Context()
        self.partial = Partial(self.ctx)
        self.dynamics = model.dynamics
        self.tol = Fraction(tolerance)
        self.enums = {v.name: list(v.members) for v in ruleset.mode if v.kind == "enum"}
        self.reals = {v.name: v for v in ruleset.mode if v.kind == "real"}
        self.symbolic = {c.name: list(c.choices) for c in ruleset.controls if c.kind == "symbolic_choice"}
        self.solver = z3.Solver(ctx=self.ctx)
        self._fresh = 0

    def _value(self, name: str, v: Any) -> Any:
        members = self.enums.get(name) or self.symbolic.get(name)
        if members is not None and isinstance(v, str):
            return members.index(v)
        return Fraction(repr(float(v)))  # the shortest decimal of the float (see the module doc)

    def _var(self, name: str, integer: bool, lo: Fraction, hi: Fraction, side: list) -> Any:
        z3 = self.z3
        self._fresh += 1
        x = (z3.Int if integer else z3.Real)(f"{name}#{self._fresh}", self.ctx)
        side += [x >= (int(lo) if integer else z3.RealVal(str(lo), self.ctx)), x <= (int(hi) if integer else z3.RealVal(str(hi), self.ctx))]
        return x

    def _states(self, mode: dict[str, Any], action: dict[str, Any], side: list) -> list[dict[str, Any]]:
        """The mode after each update step of one decision (exact values or Z3 terms)."""
        from numerla_dsl import dynamics_ir as D

        state = {n: self._value(n, v) for n, v in mode.items()}
        controls = {n: self._value(n, v) for n, v in action.items()}
        out = []
        for j in range(self.dynamics.hold):
            env = _Inputs(self, side, {**state, **controls})
            self.partial.forget()
            new: dict[str, Any] = {}
            for u in self.dynamics.updates:
                if u.term is not None:
                    new[u.var] = self.partial.term(u.term, env)
                else:
                    x = self._var(u.var, True, Fraction(0), Fraction(len(self.enums[u.var]) - 1), side)
                    side.append(self.z3.Or([x == k for k in u.members or []]))
                    new[u.var] = x
            for name, v in self.reals.items():
                if name not in new:  # free
                    new[name] = self._var(name, False, v.lo, v.hi, side)
            state = {**state, **new}
            out.append(state)
        return out

    def _match(self, state: dict[str, Any], observed: dict[str, Any], only: str | None = None) -> Any:
        """True, False, or a Z3 condition: the state is within the tolerance of the observation."""
        from numerla_dsl.verify.partial import _known, _lift

        parts = []
        for name, obs in observed.items():
            if only is not None and name != only:
                continue
            v, want = state[name], self._value(name, obs)
            if name in self.enums:
                ok = (v == want) if _known(v) else (v == want)
            elif _known(v):
                ok = abs(Fraction(v) - want) <= self.tol
            else:
                x = _lift(v, self.ctx)
                ok = self.z3.And(x >= _lift(want - self.tol, self.ctx), x <= _lift(want + self.tol, self.ctx))
            if ok is False:
                return False
            if ok is not True:
                parts.append(ok)
        return self.z3.And(parts) if parts else True

    def _possible(self, side: list, options: list) -> bool:
        if any(o is True for o in options):
            return True
        rest = [o for o in options if o is not False]
        if not rest:
            return False
        self.solver.push()
        try:
            self.solver.add(*side, self.z3.Or(rest))
            return self.solver.check() == self.z3.sat
        finally:
            self.solver.pop()

    def explains(self, mode: dict[str, Any], action: dict[str, Any], next_mode: dict[str, Any], ended: bool) -> list[str] | None:
        """None if some inputs explain the transition; else the variables none explains."""
        side: list = []
        states = self._states(mode, action, side)
        targets = states if ended else states[-1:]  # a collision stops the simulation after any update
        if self._possible(side, [self._match(s, next_mode) for s in targets]):
            return None
        bad = [n for n in next_mode if not self._possible(side, [self._match(s, next_mode, n) for s in targets])]
        return bad or ["(the variables together)"]


class _Inputs(dict):
    """The values of one update step; an input becomes a Z3 variable (with its range) only when a
    term that is not decided without it reads it."""

    def __init__(self, checker: "TransitionChecker", side: list, known: dict[str, Any]):
        super().__init__(known)
        self.checker, self.side = checker, side
        self.declared = {i.name: i for i in checker.dynamics.inputs}

    def __missing__(self, name: str) -> Any:
        i = self.declared[name]
        if i.kind == "real":
            x = self.checker._var(name, False, i.lo, i.hi, self.side)
        else:
            x = self.checker._var(name, True, Fraction(0), Fraction(len(i.members) - 1), self.side)
        self[name] = x
        return x


def _policy(name: str, n_actions: int, full_index: int, rng) -> Callable[[], int]:
    if name == "random":
        return lambda: int(rng.integers(n_actions))
    return lambda: full_index


def conform(
    path: str,
    env_id: str,
    steps: int,
    seeds: Iterable[int] = range(10),
    policies: Iterable[str] = POLICIES,
    tolerance: float = 1e-9,
    env_config: dict | None = None,
    progress: Callable[[int], None] | None = None,
) -> ConformReport:
    """Run until `steps` transitions are checked, cycling through the policies, seeds and (for the
    crosswalk) the three gaps; `progress(n)` is called with the transitions checked so far."""
    import gymnasium as gym
    import numpy as np

    import runtime  # noqa: F401  (registers the environments)
    from numerla_dsl.frontend import check_with_safety, read_source
    from numerla_dsl.diagnostics import RulesetError
    from runtime.embedding.monitor import Monitor

    text, diags = read_source(path)
    if text is None:
        raise RulesetError(diags)
    ruleset_ir, model, diags = check_with_safety(text, path)
    if ruleset_ir is None:
        raise RulesetError(diags)
    if model is None or model.dynamics is None:
        raise ValueError(f"{path} has no `dynamics` block to check")
    from numerla_dsl.compiled import Ruleset

    monitor = Monitor(Ruleset.from_ir(ruleset_ir))
    control = ruleset_ir.controls[0]
    checker = TransitionChecker(ruleset_ir, model, tolerance)
    report = ConformReport(env_id)
    names = [v.name for v in ruleset_ir.mode]
    gaps = (15.0, 25.0, 35.0) if env_id == "numerla/Crosswalk-v0" else (None,)
    seeds, policies = list(seeds), list(policies)
    full_index = max(range(len(control.choices)), key=lambda i: control.choices[i]) if hasattr(control, "choices") else 0
    episode = 0
    while report.transitions < steps:
        policy = policies[episode % len(policies)]
        seed = seeds[(episode // len(policies)) % len(seeds)] + 1000 * (episode // (len(policies) * len(seeds)))
        gap = gaps[(episode // len(policies)) % len(gaps)]
        config = dict(env_config or {})
        if gap is not None:
            config.setdefault("gap", gap)
        env = gym.make(env_id, config=config) if config else gym.make(env_id)
        rng = np.random.default_rng(seed)
        act = _policy(policy, len(getattr(control, "choices", [0])), full_index, rng)
        _, info = env.reset(seed=seed)
        report.episodes += 1
        t = 0
        while report.transitions < steps:
            mode = {n: info["mode"][n] for n in names}
            applied, _ = monitor.filter(mode, act())
            _, _, terminated, truncated, info = env.step(applied)
            nxt = {n: info["mode"][n] for n in names}
            action = {control.name: control.choices[applied]}
            ended = bool(info.get("collision"))
            report.collisions += ended
            if not all(isinstance(v, str) or math.isfinite(v) for v in nxt.values()):
                bad = ["(non-finite observation)"]
            else:
                bad = checker.explains(mode, action, nxt, ended)
            if bad is not None:
                report.violations.append(Violation(policy, seed, t, mode, {k: float(v) for k, v in action.items()}, nxt, bad))
            report.transitions += 1
            report.per_policy[policy] = report.per_policy.get(policy, 0) + 1
            t += 1
            if progress is not None and report.transitions % 200 == 0:
                progress(report.transitions)
            if terminated or truncated:
                break
        env.close()
        episode += 1
    return report
