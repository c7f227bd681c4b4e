"""A Z3 failure is a diagnostic, never a crash: the value kinds a model can give, and Z3 errors.

Two long runs aborted in Z3's numeral API (`smt.mode_of` from the coverage gap, and the SSCA
guard's `_from_z3`): numbers were read from whatever a model returned. Now only numerals are read
(`smt.rational`): an algebraic number (a root of a v2 polynomial constraint) as a rational within
1e-30, anything else (an expression left unevaluated, a Z3 error) as `ModelValueError`, which the
session turns into an undecided check (SSC107) and the guard into "no half-space".
"""

from __future__ import annotations

from fractions import Fraction

import pytest
import z3

from numerla_dsl.analysis.session import Session
from numerla_dsl.analysis.smt import ModelValueError, SymbolicCompiler, rational
from numerla_dsl.frontend import check

TEXT = 'ruleset t "t"\nmode {\n  x : real [0, 2]\n}\naction u : {0, 1}\nrule r: when x > 1 allow *\nfallback u = 0\n'


def _compiler() -> SymbolicCompiler:
    ir, diags = check(TEXT, "t.ssc")
    assert ir is not None, diags
    return SymbolicCompiler(ir)


def test_each_value_kind_of_a_model_is_a_number_or_a_clean_refusal() -> None:
    ctx = z3.Context()
    x = z3.Real("x", ctx)
    s = z3.Solver(ctx=ctx)
    s.add(x * x == 2, x > 0)
    assert s.check() == z3.sat
    root = s.model().eval(x, model_completion=True)
    assert z3.is_algebraic_value(root)  # the value kind of a v2 polynomial's root
    q = rational(root)
    assert abs(q * q - 2) < Fraction(1, 10**29)
    assert rational(z3.IntVal(7, ctx)) == 7 and rational(z3.RealVal("3/8", ctx)) == Fraction(3, 8)
    assert rational(z3.RealVal(1, ctx) + z3.RealVal("1/2", ctx)) == Fraction(3, 2)  # simplified once
    unevaluated = s.model().eval(z3.Real("y", ctx))  # no model completion: `y` itself
    with pytest.raises(ModelValueError):
        rational(unevaluated)
    with pytest.raises(ModelValueError):
        rational(z3.Bool("b", ctx))


def test_a_z3_error_in_a_check_is_an_undecided_check() -> None:
    c = _compiler()
    session = Session(c, 10.0)
    not_a_bool = z3.Int("i", c.ctx)  # Z3 refuses a non-Boolean assumption: Z3Exception
    out = session.check([not_a_bool], check="SSC101", what="whether something holds")
    assert out.status == "unknown" and "Z3 error" in (out.reason or "")
    assert [x.reason for x in session.inconclusive] == [out.reason]


def test_a_model_without_numbers_is_an_undecided_check_not_a_witness() -> None:
    c = _compiler()
    session = Session(c, 10.0)

    def build(model: z3.ModelRef):
        return rational(model.eval(z3.Real("nowhere", c.ctx)))  # not completed: no number

    status, w = session.find(lambda m: ["(> |x| 1.0)"], build, lambda cex: True, check="SSC101",
                             what="whether a gap exists", rule=None, span=None)
    assert (status, w) == ("unknown", None)
    assert "model is unusable" in session.inconclusive[-1].reason


def test_the_guard_lp_gives_no_halfspace_rather_than_raising() -> None:
    from runtime.synthesis.ssca import guard

    x = z3.Real("x")
    s = z3.Solver()
    s.add(x * x == 3, x > 0)
    assert s.check() == z3.sat
    assert guard._from_z3(s.model().eval(x, model_completion=True)) > 0  # algebraic: a close rational
    with pytest.raises(ModelValueError):
        guard._from_z3(z3.Real("unevaluated"))
