"""The linear-time ordered pass (issue 20) against the straightforward one and a Z3 oracle.

The pass drops from every later prefix an earlier rule whose guard implies a later live rule's
(`implication`, `Pass.covered_by`), and bounds its sample. The verdicts must not change:
* `implies` is sound: where it says a implies b, no point (thresholds, either side of them, a grid)
  has a true and b false;
* on random files of nested rules (half-spaces over shared directions, enumeration tests, the shape
  where the reduction applies), the codes and rules reported equal those of the pass without the
  reduction (`reduce_prefix=False`) and, for SSC101/SSC102/SSC103/SSC106, those of a fresh-solver
  oracle that reads the contracts literally (every earlier rule in every query, no prefilter);
* a sample cut short by its budget changes no verdict.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import z3
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl.analysis import ordered_pass, sampling
from numerla_dsl.interpreter import holds
from numerla_dsl.analysis.implication import Conjunction, implies, implies_conj
from numerla_dsl.analysis.smt import SymbolicCompiler
from numerla_dsl.frontend import check
from tests.strategies import NESTED_HEAD, nested_files, nested_guards

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

def _ir(text: str):
    ir, diags = check(text, "nested.ssc")
    assert ir is not None, [d.message for d in diags]
    return ir


def _verdicts(diags) -> list[tuple[str, str | None]]:
    return sorted((d.code, d.rule) for d in diags)


def _grid(ir) -> list[dict]:
    values = sorted({Fraction(k, 4) for k in range(0, 41)} | {Fraction(k, 2) + e for k in range(-4, 31)
                                                             for e in (Fraction(0), Fraction(1, 1000), Fraction(-1, 1000))})
    values = [v for v in values if 0 <= v <= 10]
    step = values[::3]
    return [{"x": x, "y": y, "c": c} for x in step for y in step for c in ("a", "b", "d")]


@SETTINGS
@given(a=nested_guards(), b=nested_guards())
def test_implies_is_sound(a: str, b: str) -> None:
    ir = _ir(NESTED_HEAD + f"rule p: when {a} allow *\nrule q: when {b} allow *\notherwise allow *\nfallback u = 0\n")
    pa, pb = ir.rules[0].when, ir.rules[1].when
    ca, cb = Conjunction.of(pa), Conjunction.of(pb)
    claims = [implies(pa, pb)] + ([implies_conj(ca, cb)] if ca is not None and cb is not None else [])
    if not any(claims):
        return
    for point in _grid(ir):
        assert not (holds(pa, point) and not holds(pb, point)), (a, b, point, claims)


def test_implies_on_slabs_and_members() -> None:
    ir = _ir(NESTED_HEAD + "rule p: when x + 2 * y < 3 and c == a allow *\nrule q: when 2 * x + 4 * y <= 6 and c in {a, b} allow *\n"
             "rule s: when x + 2 * y <= 3 allow *\notherwise allow *\nfallback u = 0\n")
    p, q, s = (r.when for r in ir.rules)
    assert implies(p, q) and implies_conj(Conjunction.of(p), Conjunction.of(q))
    assert not implies(q, p)
    assert implies(p, s) and not implies(s, p)


def _oracle(ir) -> list[tuple[str, str | None]]:
    """SSC101/102/103/106 read off the contracts with a fresh solver per query, every earlier rule
    in every shadowing query (no boxes, no sample, no implication)."""
    c = SymbolicCompiler(ir)
    base = [*c.domain, *c.control_domain, *(c.pred(a.pred) for a in ir.assumes)]

    def sat(*extra: str) -> bool:
        s = z3.Solver(ctx=c.ctx)
        s.from_string(c.script([*base, *extra]))
        out = s.check()
        assert out != z3.unknown
        return out == z3.sat

    if not sat():
        return []  # SSC108: nothing else is checked
    out: list[tuple[str, str | None]] = []
    negs = [c.pred(r.when, False) for r in ir.rules]
    for i, r in enumerate(ir.rules):
        when = c.pred(r.when)
        if not sat(when):
            out.append(("SSC103", r.name))
        elif not sat(when, *negs[:i]):
            out.append(("SSC102", r.name))
    gap = sat(*negs)
    if ir.otherwise is None and gap:
        out.append(("SSC101", None))
    if ir.otherwise is not None and not gap:
        out.append(("SSC106", None))
    return sorted(out)


ORACLE_CODES = {"SSC101", "SSC102", "SSC103", "SSC106"}


@SETTINGS
@given(text=nested_files())
def test_reduced_pass_gives_the_verdicts_of_the_straightforward_one(text: str) -> None:
    ir = _ir(text)
    fast = ordered_pass.run(ir, 30.0)
    plain = ordered_pass.run(ir, 30.0, reduce_prefix=False)
    assert not any(d.code == "SSC107" for d in fast + plain), text
    assert _verdicts(fast) == _verdicts(plain), text
    assert [v for v in _verdicts(fast) if v[0] in ORACLE_CODES] == _oracle(ir), text


def test_slabs_keep_one_rule_per_prefix() -> None:
    """On nested half-spaces every prefix shrinks to the rule just above (that is what makes the
    pass linear), and the file stays clean."""
    from numerla_dsl.random_rules import slabs

    ir = _ir(slabs(60))
    p = ordered_pass.new_pass(ir, None, 30.0)
    found = ordered_pass.run(ir, 30.0)
    assert found == []
    p2 = ordered_pass.new_pass(ir, None, 30.0)
    p2.build_boxes(p2.space)
    p2.status = ["live"] * len(ir.rules)
    for i in range(len(ir.rules)):
        assert p2.prefix(i) == ([i - 1] if i else [])
        p2.go_live(i)
    assert p.reduce_prefix and p2.frontier() == [len(ir.rules) - 1]


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=nested_files())
def test_a_sample_cut_short_changes_no_verdict(text: str) -> None:
    ir = _ir(text)
    full = ordered_pass.run(ir, 30.0)
    saved = sampling.BUDGET_PER_RULE
    sampling.BUDGET_PER_RULE = 1  # the sample stops after the first rule or two
    try:
        cut = ordered_pass.run(ir, 30.0)
    finally:
        sampling.BUDGET_PER_RULE = saved
    assert _verdicts(cut) == _verdicts(full), text


def _reference_prefix(p: ordered_pass.Pass, i: int) -> list[int]:
    """The prefix by its definition: live rules before i whose boxes meet rule i's (the overlap
    row) and that no live rule before i covers."""
    ok = p._live_before(i) & p._overlap_rows(slice(i, i + 1), i)[0]
    if p.covered_by is not None:
        ok &= p.covered_by[:i] >= i
    return [int(j) for j in np.flatnonzero(ok)]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=nested_files(), matrix=st.booleans())
def test_the_prefix_from_the_open_rules_is_the_defined_one(text: str, matrix: bool) -> None:
    # every prefix the pass computes (with the overlap matrix, or row by row as beyond
    # `_OVERLAP_MATRIX_MAX` rules) against the definition
    ir = _ir(text)
    original = ordered_pass.Pass.prefix

    def checked(self, i):
        got = original(self, i)
        assert got == _reference_prefix(self, i), (i, got)
        return got

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ordered_pass.Pass, "prefix", checked)
        if not matrix:
            mp.setattr(ordered_pass.Pass, "_OVERLAP_MATRIX_MAX", 0)
        ordered_pass.run(ir, 10.0)
