"""Exact satisfiability of mode-space regions, for placing a new rule.

A few queries per synthesis (one or two per existing rule), so the plain Z3 Python API is enough;
this keeps SSCA independent of the analysis package's internal compiler, which is tuned for the
lint's many queries. Reals are Z3 `Real`s in their declared ranges, enumerations bounded `Int`s
(member index), every number an exact rational.
"""

from __future__ import annotations

from fractions import Fraction

from numerla_dsl.ir import And, Cmp, Const, EnumIn, Linear, Not, Or, Pred, RealVar, RulesetIR
from numerla_dsl.nonlinear import to_z3


def satisfiable(ir: RulesetIR, *preds: Pred, timeout_ms: int = 10_000) -> bool | None:
    """Is there a mode in `ir`'s space (ranges and assumes) where every pred holds? None: unknown."""
    import z3

    ctx = z3.Context()
    reals: dict[str, z3.ArithRef] = {}
    enums: dict[str, tuple[z3.ArithRef, list[str]]] = {}
    solver = z3.Solver(ctx=ctx)
    solver.set("timeout", timeout_ms)
    for v in ir.mode:
        if isinstance(v, RealVar):
            x = z3.Real(v.name, ctx)
            reals[v.name] = x
            solver.add(x >= _q(v.lo, ctx), x <= _q(v.hi, ctx))
        else:
            e = z3.Int(v.name, ctx)
            enums[v.name] = (e, list(v.members))
            solver.add(e >= 0, e < len(v.members))

    def linear(lin: Linear) -> z3.ArithRef:
        if not isinstance(lin, Linear):  # grammar v2: a polynomial / min / max / abs
            return to_z3(lin, lambda n: reals[n], lambda c: _q(c, ctx))
        terms = [_q(c, ctx) * reals[n] for n, c in lin.coeffs.items() if c != 0]
        return z3.Sum(terms + [_q(lin.const, ctx)])

    def pred(p: Pred) -> z3.BoolRef:
        if isinstance(p, Const):
            return z3.BoolVal(p.value, ctx)
        if isinstance(p, Cmp):
            e, zero = linear(p.expr), _q(Fraction(0), ctx)
            return {
                "<": e < zero, "<=": e <= zero, ">": e > zero,
                ">=": e >= zero, "==": e == zero, "!=": e != zero,
            }[p.op]  # fmt: skip
        if isinstance(p, EnumIn):
            e, members = enums[p.var]
            return z3.Or([e == members.index(m) for m in p.members if m in members] + [z3.BoolVal(False, ctx)])
        if isinstance(p, And):
            return z3.And([pred(a) for a in p.args] + [z3.BoolVal(True, ctx)])
        if isinstance(p, Or):
            return z3.Or([pred(a) for a in p.args] + [z3.BoolVal(False, ctx)])
        if isinstance(p, Not):
            return z3.Not(pred(p.arg))
        raise TypeError(f"{type(p).__name__} is not a mode predicate")

    for a in ir.assumes:
        solver.add(pred(a.pred))
    for p in preds:
        solver.add(pred(p))
    r = solver.check()
    return True if r == z3.sat else False if r == z3.unsat else None


def _q(q: Fraction, ctx: object) -> object:
    import z3

    q = Fraction(q)
    return z3.RealVal(f"{q.numerator}/{q.denominator}", ctx)
