"""The Z3 encoding of one transition against the exact reference semantics (differential, hypothesis).

* the updates: for a random mode, action and inputs, Z3's next mode is exactly the evaluator's
  (and no other);
* the decision: a control value satisfies the encoded first-match decision iff the reference
  interpreter's allowed set contains it (out-of-space modes included, where the fallback decides).
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import z3
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl import dynamics_ir as D
from numerla_dsl.frontend import check_with_safety
from numerla_dsl.interpreter import Interpreter
from numerla_dsl.ir import EnumVar, RealVar
from numerla_dsl.verify.encode import Unrolling, _q
from numerla_dsl.verify.evaluate import evaluate_term

HERE = Path(__file__).parent
RULESET, MODEL, _ = check_with_safety((HERE / "crosswalk_v1.ssc").read_text())
U = Unrolling(RULESET, MODEL)


def rational(lo: Fraction, hi: Fraction, spread: int = 400) -> st.SearchStrategy[Fraction]:
    grid = st.integers(0, spread).map(lambda k: lo + (hi - lo) * Fraction(k, spread))
    special = st.sampled_from([lo, hi, (lo + hi) / 2])
    return st.one_of(grid, special)


@st.composite
def modes(draw, margin: Fraction = Fraction(0)):
    out: dict[str, Fraction | int] = {}
    for v in RULESET.mode:
        if isinstance(v, RealVar):
            out[v.name] = draw(rational(v.lo - margin, v.hi + margin))
        else:
            assert isinstance(v, EnumVar)
            out[v.name] = draw(st.integers(0, len(v.members) - 1))
    # bias towards the modes the model treats specially (waiting, walking, unseen)
    if draw(st.booleans()):
        out["d_ped"], out["v_ped"] = draw(st.sampled_from([(Fraction(10), Fraction(0)), (Fraction(-1), Fraction(-1)), (Fraction(0), Fraction(0))]))
    return out


@st.composite
def inputs(draw):
    out: dict[str, Fraction | int] = {}
    for i in MODEL.dynamics.inputs:
        out[i.name] = draw(rational(i.lo, i.hi)) if isinstance(i, D.RealInput) else draw(st.integers(0, len(i.members) - 1))
    return out


def value_of(x: z3.ExprRef, model: z3.ModelRef) -> Fraction | int:
    val = model.eval(x, model_completion=True)
    return val.as_long() if z3.is_int_value(val) else Fraction(val.numerator_as_long(), val.denominator_as_long())


def pin(symbols: dict[str, z3.ExprRef], values: dict[str, Fraction | int]) -> list[z3.BoolRef]:
    return [symbols[n] == (_q(Fraction(v), U.ctx) if not z3.is_int(symbols[n]) else int(v)) for n, v in values.items()]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mode=modes(), throttle=st.sampled_from(RULESET.controls[0].choices), drawn=st.lists(inputs(), min_size=2, max_size=2))
def test_the_encoded_updates_give_exactly_the_evaluated_next_mode(mode, throttle, drawn) -> None:
    hold = MODEL.dynamics.hold
    solver = z3.Solver(ctx=U.ctx)
    solver.add(*pin(U.mode(0), mode), *pin(U.controls(0), {"throttle": throttle}))
    expected = dict(mode)
    for j in range(hold):
        solver.add(*pin(U.inputs(0, j), drawn[j]), *U.update(0, j))
        env = {**expected, "throttle": throttle, **drawn[j]}
        expected = {**expected, **{u.var: evaluate_term(u.term, env) for u in MODEL.dynamics.updates}}
    assert solver.check() == z3.sat
    got = {n: value_of(x, solver.model()) for n, x in U.mode(1).items()}
    assert got == {n: (int(v) if n == "light" else Fraction(v)) for n, v in expected.items()}
    solver.add(z3.Or([x != (_q(Fraction(expected[n]), U.ctx) if not z3.is_int(x) else int(expected[n])) for n, x in U.mode(1).items()]))
    assert solver.check() == z3.unsat  # and no other next mode


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mode=modes(margin=Fraction(1, 2)), throttle=st.sampled_from(RULESET.controls[0].choices))
def test_the_encoded_decision_allows_what_the_interpreter_allows(mode, throttle) -> None:
    interp = Interpreter(RULESET)
    shown = {v.name: (v.members[mode[v.name]] if isinstance(v, EnumVar) else float(mode[v.name])) for v in RULESET.mode}
    exact_mode = {n: (v if isinstance(v, int) else Fraction(float(v))) for n, v in mode.items()}  # the float's exact value
    decision = interp.decide(shown)
    choice = RULESET.controls[0].choices.index(throttle)
    allowed = bool(decision.masks["throttle"][choice])
    solver = z3.Solver(ctx=U.ctx)
    solver.add(*pin(U.mode(0), exact_mode), *pin(U.controls(0), {"throttle": throttle}), U.decision(0))
    assert (solver.check() == z3.sat) == allowed
