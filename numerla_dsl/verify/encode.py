"""One transition of the closed loop (rules + dynamics) as Z3 formulas, copied per step.

The ruleset's decision is the one `numerla_dsl.analysis.smt.SymbolicCompiler` compiles (guards,
allowed sets, emptiness, the fallback): its SMT-LIB text is parsed once over the base symbols and
renamed for each step with `z3.substitute`, so there is one encoding of guards and allowed sets.
The decision at step t, over the mode s_t and the chosen control values a_t, is the first match::

    allowed(s, a) = ite(in_space(s), ite(g_1, A_1, ite(g_2, A_2, ... O)), F)
    A_i = allows_i(s, a) or (empty_i(s) and F)     # an empty allowed set -> the fallback
    O   = the `otherwise` set (with the same emptiness rule), or F without one
    F   = a is the fallback value

The dynamics' terms (`numerla_dsl.dynamics_ir`) are built with Z3's Python API: they are a few
dozen nodes, and the API keeps them typed (Int for enumerations, Real otherwise). A mode variable
without an update is free in its declared range; an enumerated one stays a member (index range).
Every number is an exact rational.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Mapping

import z3

from numerla_dsl import dynamics_ir as D
from numerla_dsl.analysis.smt import SymbolicCompiler, rational
from numerla_dsl.ir import EnumVar, Interval, RealVar, RulesetIR, SymbolicChoice


def _q(value: Fraction, ctx: z3.Context) -> z3.ArithRef:
    return z3.RealVal(f"{value.numerator}/{value.denominator}", ctx)


class Unrolling:
    """The symbols of every step and the formulas tying them together, for one (ruleset, model)."""

    def __init__(self, ruleset: RulesetIR, model: D.SafetyModel, ctx: z3.Context | None = None):
        self.ir = ruleset
        self.model = model
        self.dynamics = model.dynamics
        self.compiler = SymbolicCompiler(ruleset, ctx)
        self.ctx = self.compiler.ctx
        self.enums = {v.name: v for v in ruleset.mode if isinstance(v, EnumVar)}
        self.reals = {v.name: v for v in ruleset.mode if isinstance(v, RealVar)}
        self._base_mode = {v.name: self._const(v.name, v.name in self.enums) for v in ruleset.mode}
        self._base_controls = {
            c.name: self._const(f"{c.name}!value", isinstance(c, SymbolicChoice)) for c in ruleset.controls
        }
        self._decision = self._parse(self._decision_text())
        self._steps: dict[tuple[int, int], dict[str, z3.ExprRef]] = {}
        self._inputs: dict[tuple[int, int], dict[str, z3.ExprRef]] = {}
        self._controls: dict[int, dict[str, z3.ExprRef]] = {}

    # -- symbols ---------------------------------------------------------------------------------
    def _const(self, name: str, integer: bool) -> z3.ArithRef:
        return z3.Int(name, self.ctx) if integer else z3.Real(name, self.ctx)

    def mode(self, t: int, j: int = 0) -> dict[str, z3.ArithRef]:
        """The mode at decision step t (j = 0), or after j of the `hold` update steps that follow it."""
        if self.dynamics is not None and j == self.dynamics.hold:
            t, j = t + 1, 0
        key = (t, j)
        if key not in self._steps:
            tag = f"{t}" if j == 0 else f"{t}.{j}"
            self._steps[key] = {v.name: self._const(f"{v.name}@{tag}", v.name in self.enums) for v in self.ir.mode}
        return self._steps[key]  # type: ignore[return-value]

    def controls(self, t: int) -> dict[str, z3.ArithRef]:
        if t not in self._controls:
            self._controls[t] = {
                c.name: self._const(f"{c.name}@{t}", isinstance(c, SymbolicChoice)) for c in self.ir.controls
            }
        return self._controls[t]  # type: ignore[return-value]

    def inputs(self, t: int, j: int = 0) -> dict[str, z3.ArithRef]:
        if (t, j) not in self._inputs:
            found = self.dynamics.inputs if self.dynamics else []
            self._inputs[(t, j)] = {i.name: self._const(f"{i.name}@{t}.{j}", isinstance(i, D.ChoiceInput)) for i in found}
        return self._inputs[(t, j)]  # type: ignore[return-value]

    # -- the decision (smt.py's encoding, renamed per step) --------------------------------------
    def _decision_text(self) -> str:
        c = self.compiler
        fallback = c.fallback_allows()

        def guarded(allow) -> str:
            empty = c.empty(allow)
            mine = c.allows(allow)
            return mine if empty == "false" else f"(or {mine} (and {empty} {fallback}))"

        chain = guarded(self.ir.otherwise.allow) if self.ir.otherwise is not None else fallback
        for rule in reversed(self.ir.rules):
            chain = f"(ite {c.pred(rule.when)} {guarded(rule.allow)} {chain})"
        space = " ".join(c.domain) or "true"
        controls = " ".join(c.control_domain) or "true"
        return f"(and (and {controls}) (ite (and {space}) {chain} {fallback}))"

    def _parse(self, formula: str) -> z3.BoolRef:
        parsed = z3.parse_smt2_string(self.compiler.declarations + f"(assert {formula})", ctx=self.ctx)
        return parsed[0] if len(parsed) == 1 else z3.And(*parsed)

    def decision(self, t: int) -> z3.BoolRef:
        """The controls chosen at step t are allowed by the ruleset at the mode of step t."""
        pairs = [(self._base_mode[n], self.mode(t)[n]) for n in self._base_mode]
        pairs += [(self._base_controls[n], self.controls(t)[n]) for n in self._base_controls]
        return z3.substitute(self._decision, *pairs)

    # -- the dynamics ----------------------------------------------------------------------------
    def term(self, t: D.Term, env: Mapping[str, z3.ExprRef], memo: dict | None = None) -> z3.ArithRef:
        """The Z3 term of `t` over `env`. The lowering shares a definition's node wherever it is
        used; `memo` (one per `env`) builds each shared node once, so the cost is the DAG's, not
        the tree's it unfolds to (which grows exponentially with nested definitions)."""
        return self._shared(t, env, memo, self._term)

    def _shared(self, node, env, memo: dict | None, build):
        """`build(node, env, memo)`, once per node (by identity) and `memo`."""
        memo = {} if memo is None else memo
        hit = memo.get(id(node))
        if hit is not None and hit[0] is node:
            return hit[1]
        out = build(node, env, memo)
        memo[id(node)] = (node, out)
        return out

    def _term(self, t: D.Term, env: Mapping[str, z3.ExprRef], memo: dict) -> z3.ArithRef:
        if isinstance(t, D.Num):
            return _q(t.value, self.ctx)
        if isinstance(t, D.EnumConst):
            return z3.IntVal(t.index, self.ctx)
        if isinstance(t, D.Var):
            return env[t.name]  # type: ignore[return-value]
        if isinstance(t, D.Add):
            return z3.Sum([self.term(a, env, memo) for a in t.args])
        if isinstance(t, D.Mul):
            return z3.Product([self.term(a, env, memo) for a in t.args])
        if isinstance(t, D.Ite):
            return z3.If(self.cond(t.cond, env, memo), self.term(t.then, env, memo), self.term(t.other, env, memo))
        raise TypeError(f"unknown term {type(t).__name__}")

    def cond(self, c: D.Cond, env: Mapping[str, z3.ExprRef], memo: dict | None = None) -> z3.BoolRef:
        return self._shared(c, env, memo, self._cond)

    def _cond(self, c: D.Cond, env: Mapping[str, z3.ExprRef], memo: dict) -> z3.BoolRef:
        if isinstance(c, D.Bool):
            return z3.BoolVal(c.value, self.ctx)
        if isinstance(c, D.Compare):
            a, b = self.term(c.left, env, memo), self.term(c.right, env, memo)
            return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b, "==": a == b, "!=": a != b}[c.op]
        if isinstance(c, D.EnumIs):
            x = self.term(c.term, env, memo)
            return z3.Or([x == k for k in c.indices]) if c.indices else z3.BoolVal(False, self.ctx)
        if isinstance(c, D.All):
            return z3.And([self.cond(a, env, memo) for a in c.args]) if c.args else z3.BoolVal(True, self.ctx)
        if isinstance(c, D.Any_):
            return z3.Or([self.cond(a, env, memo) for a in c.args]) if c.args else z3.BoolVal(False, self.ctx)
        if isinstance(c, D.Neg):
            return z3.Not(self.cond(c.arg, env, memo))
        raise TypeError(f"unknown condition {type(c).__name__}")

    def inputs_in_range(self, t: int, j: int = 0) -> list[z3.BoolRef]:
        out: list[z3.BoolRef] = []
        for i in self.dynamics.inputs if self.dynamics else []:
            x = self.inputs(t, j)[i.name]
            if isinstance(i, D.RealInput):
                out += [x >= _q(i.lo, self.ctx), x <= _q(i.hi, self.ctx)]
            else:
                out += [x >= 0, x < len(i.members)]
        return out

    def enums_valid(self, t: int, j: int = 0) -> list[z3.BoolRef]:
        """Every enumerated variable holds a member index (a free real stays free)."""
        s = self.mode(t, j)
        return [z3.And(s[n] >= 0, s[n] < len(v.members)) for n, v in self.enums.items()]

    def in_space(self, t: int, j: int = 0) -> z3.BoolRef:
        """The mode is in the mode space (every real in its range)."""
        s = self.mode(t, j)
        parts = [z3.And(s[n] >= _q(v.lo, self.ctx), s[n] <= _q(v.hi, self.ctx)) for n, v in self.reals.items()]
        parts += self.enums_valid(t, j)
        return z3.And(parts) if parts else z3.BoolVal(True, self.ctx)

    def update(self, t: int, j: int) -> list[z3.BoolRef]:
        """One update step: the mode after j+1 steps from the mode after j, under the action of t."""
        assert self.dynamics is not None
        env = {**self.mode(t, j), **self.controls(t), **self.inputs(t, j)}
        nxt = self.mode(t, j + 1)
        out = [*self.inputs_in_range(t, j), *self.enums_valid(t, j + 1)]
        updated = set()
        memo: dict = {}
        for u in self.dynamics.updates:
            updated.add(u.var)
            if u.term is not None:
                out.append(nxt[u.var] == self.term(u.term, env, memo))
            else:
                out.append(z3.Or([nxt[u.var] == k for k in u.members or []]))
        for name, v in self.reals.items():
            if name not in updated:  # free: any value in its range
                out += [nxt[name] >= _q(v.lo, self.ctx), nxt[name] <= _q(v.hi, self.ctx)]
        return out

    def step(self, t: int) -> list[z3.BoolRef]:
        """Decision step t to t+1: the ruleset's decision at t, then `hold` updates under it."""
        assert self.dynamics is not None
        out = [self.decision(t)]
        for j in range(self.dynamics.hold):
            out += self.update(t, j)
        return out

    def between_safe(self, t: int) -> z3.BoolRef:
        """The modes between decision steps t and t+1 (after each update but the last) are safe."""
        hold = self.dynamics.hold if self.dynamics else 1
        return z3.And([self.safe(t, j) for j in range(1, hold)]) if hold > 1 else z3.BoolVal(True, self.ctx)

    # -- state predicates ------------------------------------------------------------------------
    def holds(self, preds: list[D.StatePred], t: int, j: int = 0) -> z3.BoolRef:
        s = self.mode(t, j)
        return z3.And([self.cond(p.cond, s) for p in preds]) if preds else z3.BoolVal(True, self.ctx)

    def safe(self, t: int, j: int = 0) -> z3.BoolRef:
        """In the mode space, every `safe` holds and no `hazard` does."""
        s = self.mode(t, j)
        parts = [self.in_space(t, j), self.holds(self.model.safe, t, j)]
        parts += [z3.Not(self.cond(h.cond, s)) for h in self.model.hazard]
        return z3.And(parts)

    def invariant(self, t: int) -> z3.BoolRef:
        return z3.And(self.in_space(t), self.holds(self.model.invariants, t))

    # -- models ----------------------------------------------------------------------------------
    def values(self, model: z3.ModelRef, t: int, j: int = 0) -> dict[str, Fraction | str]:
        """The mode of step t (after j updates) in a model: exact rationals and member names."""
        out: dict[str, Fraction | str] = {}
        for name, x in self.mode(t, j).items():
            val = model.eval(x, model_completion=True)
            out[name] = self.enums[name].members[val.as_long()] if name in self.enums else _exact(val)
        return out

    def chosen(self, model: z3.ModelRef, t: int) -> dict[str, Fraction | str]:
        out: dict[str, Fraction | str] = {}
        for c in self.ir.controls:
            val = model.eval(self.controls(t)[c.name], model_completion=True)
            if isinstance(c, SymbolicChoice):
                out[c.name] = c.choices[val.as_long()]
            else:
                out[c.name] = _exact(val) if isinstance(c, Interval) else _nearest_choice(c.choices, _exact(val))
        return out

    def drawn(self, model: z3.ModelRef, t: int, j: int = 0) -> dict[str, Fraction | str]:
        out: dict[str, Fraction | str] = {}
        for i in self.dynamics.inputs if self.dynamics else []:
            val = model.eval(self.inputs(t, j)[i.name], model_completion=True)
            out[i.name] = i.members[val.as_long()] if isinstance(i, D.ChoiceInput) else _exact(val)
        return out


def _exact(val: z3.ExprRef) -> Fraction:
    if z3.is_algebraic_value(val):  # an irrational root (nonlinear arithmetic): its rational bracket
        return Fraction(str(val.approx(20).as_decimal(30)).rstrip("?"))
    return rational(val)


def _nearest_choice(choices: list[Fraction], value: Fraction) -> Fraction:
    return min(choices, key=lambda c: abs(c - value))


def pin(u: "Unrolling", name: str, value):  # noqa: ANN001, ANN201
    """The Z3 value of a mode variable or control of `u` (a member's or symbolic choice's index, or
    the exact rational): what a counterexample's value is pinned to in a query."""
    if name in u.enums:
        return u.enums[name].members.index(value)
    c = next((c for c in u.ir.controls if c.name == name), None)
    if c is not None and c.kind == "symbolic_choice":
        return c.choices.index(value)
    return _q(value, u.ctx)
