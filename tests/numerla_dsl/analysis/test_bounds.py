"""The interval prefilters (`numerla_dsl.analysis.bounds`): every box they give must contain every
point of the predicate (soundness), and the shortcuts must agree with the general code.

Points are drawn on a grid of quarters that includes every threshold, so boundaries (strict or not)
are hit often.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl.analysis import bounds
from numerla_dsl.interpreter import holds
from numerla_dsl.ir import And, Cmp, EnumIn, Linear, Not, Or
from tests.strategies import rulesets

Q = Fraction
OPS = ["<", "<=", ">", ">=", "==", "!="]
GRID = [Q(n, 4) for n in range(-24, 25)]  # -6 .. 6 in quarters


def inside(box: bounds.Box, point: dict) -> bool:
    for n, (lo, ls, hi, hs) in box.reals.items():
        x = point[n]
        if x < lo or x > hi or (x == lo and ls) or (x == hi and hs):
            return False
    return not box.void and all(point[n] in s for n, s in box.enums.items())


spans = st.tuples(st.sampled_from(GRID), st.booleans(), st.sampled_from(GRID), st.booleans()).map(
    lambda t: (min(t[0], t[2]), t[1], max(t[0], t[2]), t[3])
)
boxes = st.builds(lambda x, y: bounds.Box({"x": x, "y": y}, {}), spans, spans)
one_var = st.builds(
    lambda c, k, op: Cmp(expr=Linear(coeffs={"x": c}, const=k), op=op),
    st.sampled_from([Q(1), Q(-1), Q(2), Q(-3, 2)]),
    st.sampled_from(GRID),
    st.sampled_from(OPS),
)


def points(box: bounds.Box):
    for x, y in itertools.product(GRID, GRID):
        p = {"x": x, "y": y}
        if inside(box, p):
            yield p


@settings(max_examples=200, deadline=None)
@given(box=boxes, args=st.lists(one_var, min_size=2, max_size=4), positive=st.booleans())
def test_one_variable_disjunction_is_a_sound_hull_equal_to_the_general_one(box, args, positive):
    # `Or` when positive, and the same shortcut for a negated `And` (a disjunction of negations).
    pred = Or(args=args) if positive else And(args=args)
    fast = bounds.pred_box(pred, box, positive)
    general = None
    for a in args:
        b = bounds.pred_box(a, box, positive)
        if not b.is_empty():
            general = b if general is None else general.hull(b)
    assert fast.is_empty() == (general is None)
    if general is not None:
        assert fast.reals == general.reals
    for p in points(box):
        if holds(pred, p) == positive:
            assert inside(fast, p), (p, fast)


@settings(max_examples=200, deadline=None)
@given(a=boxes, b=boxes)
def test_within_means_every_point_is_inside(a, b):
    if a.is_empty():
        return
    if a.within(b):
        assert all(inside(b, p) for p in points(a))
    assert a.within(a)


@given(c=st.sampled_from([Q(1), Q(-1), Q(2), Q(-1, 3), Q(7, 2)]), k=st.sampled_from(GRID))
def test_solve_one_is_the_root(c, k):
    assert bounds.solve_one(c, k) == -k / c


@settings(max_examples=60, deadline=None)
@given(gen=rulesets(max_rules=6))
def test_an_exact_guard_is_exactly_its_box(gen):
    """`is_exact` promises pred_box(when, space) holds exactly the points where `when` holds."""
    ir = gen.ir
    space = bounds.space_box(ir)
    reals = [v for v in ir.mode if v.kind == "real"]
    enums = [v for v in ir.mode if v.kind != "real"]
    grids = [sorted({v.lo, v.hi, (v.lo + v.hi) / 2, *[t for t in gen.thresholds.get(v.name, []) if v.lo <= t <= v.hi]})
             for v in reals]
    for rule in ir.rules:
        if not bounds.is_exact(rule.when):
            continue
        box = bounds.pred_box(rule.when, space)
        for combo in itertools.islice(itertools.product(*grids, *[v.members for v in enums]), 400):
            p = {v.name: x for v, x in zip([*reals, *enums], combo)}
            assert holds(rule.when, p) == inside(box, p), (rule.name, p)


def test_is_exact_on_the_shapes_it_names():
    x = Cmp(expr=Linear(coeffs={"x": Q(1)}, const=Q(-1)), op="<")
    xy = Cmp(expr=Linear(coeffs={"x": Q(1), "y": Q(1)}, const=Q(0)), op="<")
    ne = Cmp(expr=Linear(coeffs={"x": Q(1)}, const=Q(0)), op="!=")
    light = EnumIn(var="light", members=["red"])
    assert bounds.is_exact(And(args=[x, light]))
    assert bounds.is_exact(Not(arg=Or(args=[x, light])))  # a conjunction of negations
    assert not bounds.is_exact(Or(args=[x, light]))
    assert not bounds.is_exact(And(args=[x, xy]))
    assert not bounds.is_exact(ne)


atoms = st.one_of(
    one_var,
    st.builds(lambda c, k, op: Cmp(expr=Linear(coeffs={"y": c}, const=k), op=op),
              st.sampled_from([Q(1), Q(-2)]), st.sampled_from(GRID), st.sampled_from(OPS)),
    st.builds(lambda k, op: Cmp(expr=Linear(coeffs={}, const=k), op=op), st.sampled_from(GRID), st.sampled_from(OPS)),
    st.builds(lambda ms: EnumIn(var="e", members=ms), st.lists(st.sampled_from(["a", "b", "c"]), unique=True)),
)


@settings(max_examples=300, deadline=None)
@given(x=spans, y=spans, e=st.frozensets(st.sampled_from(["a", "b", "c"])), args=st.lists(atoms, min_size=1, max_size=5),
       positive=st.booleans())
def test_a_conjunction_of_atoms_equals_the_atom_by_atom_sweep(x, y, e, args, positive):
    box = bounds.Box({"x": x, "y": y}, {"e": e})
    pred = And(args=args) if positive else Or(args=args)  # a negated Or is a conjunction too
    fast = bounds.pred_box(pred, box, positive)
    swept = box
    for a in args:
        swept = bounds.pred_box(a, swept, positive)
    assert fast.is_empty() == swept.is_empty()
    if not fast.is_empty():
        assert (fast.reals, fast.enums) == (swept.reals, swept.enums)


def _linear_range_reference(lin: Linear, box: bounds.Box) -> tuple[Q, Q]:
    """Interval arithmetic term by term in Fractions (what `linear_range` computes in integers)."""
    lo = hi = lin.const
    for n, c in lin.coeffs.items():
        a, _, b, _ = box.reals[n]
        if c >= 0:
            lo, hi = lo + c * a, hi + c * b
        else:
            lo, hi = lo + c * b, hi + c * a
    return lo, hi


def _propagate_reference(coeffs: dict, const: Q, op: str, box: bounds.Box) -> bounds.Box:
    """The straightforward propagation `_propagate` replaces: the rest's range recomputed from
    scratch (a `Linear` and a `linear_range`) for every variable, O(n^2)."""
    out = box
    for n, c in coeffs.items():
        rest = Linear(coeffs={m: d for m, d in coeffs.items() if m != n}, const=const)
        rlo, rhi = _linear_range_reference(rest, box)
        if op in ("<", "<="):
            out = bounds._restrict(out, n, "<=" if c > 0 else ">=", -rlo / c)
        elif op in (">", ">="):
            out = bounds._restrict(out, n, ">=" if c > 0 else "<=", -rhi / c)
        else:
            a, b = sorted((-rlo / c, -rhi / c))
            out = bounds._restrict(bounds._restrict(out, n, ">=", a), n, "<=", b)
    return out


COEFFS = [Q(1), Q(-1), Q(2), Q(-3, 2), Q(1, 3), Q(5)]


@settings(max_examples=400, deadline=None)
@given(ss=st.lists(spans, min_size=5, max_size=5), cs=st.lists(st.sampled_from(COEFFS), min_size=2, max_size=5),
       k=st.sampled_from(GRID), op=st.sampled_from(["<", "<=", ">", ">=", "=="]))
def test_multi_variable_propagation_equals_the_quadratic_reference(ss, cs, k, op):
    names = ["a", "b", "c", "d", "e"]
    box = bounds.Box(dict(zip(names, ss)), {})
    coeffs = dict(zip(names, cs))
    fast = bounds.pred_box(Cmp(expr=Linear(coeffs=coeffs, const=k), op=op), box)
    slow = _propagate_reference(coeffs, k, op, box)
    assert (fast.reals, fast.void) == (slow.reals, slow.void)


# rationals of any denominator (a guard's decimal constants are k / 10^m; thirds, sevenths...)
rationals = st.fractions(min_value=-1000, max_value=1000, max_denominator=10**6)
wide_spans = st.tuples(rationals, st.booleans(), rationals, st.booleans()).map(
    lambda t: (min(t[0], t[2]), t[1], max(t[0], t[2]), t[3])
)


@settings(max_examples=400, deadline=None)
@given(ss=st.lists(wide_spans, min_size=4, max_size=4), cs=st.lists(rationals, min_size=1, max_size=4),
       k=rationals)
def test_the_integer_linear_range_is_the_fraction_one(ss, cs, k):
    # `linear_range` works on integers over a common denominator: exactly the Fraction values
    names = ["a", "b", "c", "d"]
    box = bounds.Box(dict(zip(names, ss)), {})
    lin = Linear(coeffs=dict(zip(names, cs)), const=k)
    assert bounds.linear_range(lin, box) == _linear_range_reference(lin, box)


@settings(max_examples=400, deadline=None)
@given(ss=st.lists(wide_spans, min_size=4, max_size=4),
       cs=st.lists(rationals.filter(lambda q: q != 0), min_size=2, max_size=4),
       k=rationals, op=st.sampled_from(["<", "<=", ">", ">=", "=="]))
def test_propagation_over_any_denominators_equals_the_fraction_reference(ss, cs, k, op):
    names = ["a", "b", "c", "d"]
    box = bounds.Box(dict(zip(names, ss)), {})
    coeffs = dict(zip(names, cs))
    fast = bounds._propagate(coeffs, k, op, box)
    slow = _propagate_reference(coeffs, k, op, box)
    assert (fast.reals, fast.void) == (slow.reals, slow.void)
