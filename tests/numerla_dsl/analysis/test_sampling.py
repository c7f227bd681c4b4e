"""The float prefilters (`numerla_dsl.analysis.sampling`) against exact evaluation.

Every verdict they call certain is used as a proof (a rule decides here, no rule holds there), so a
certain verdict must be the exact one at that float point: checked for the three-valued evaluator,
the box table of exact-box rules, the witness search and the sample's deciders, on random rule files
and on points biased to the guards' thresholds (and one ulp either side) and to the zero sets of
their multi-variable comparisons.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl import ir as I
from numerla_dsl.analysis import bounds, ordered_pass, sampling
from numerla_dsl.interpreter import holds
from tests.strategies import rulesets

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def points(gen, seed: int, n: int = 400) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """Float points in the mode space, a third of their coordinates on thresholds or next to them."""
    ir = gen.ir
    rng = np.random.default_rng(seed)
    reals = [v for v in ir.mode if isinstance(v, I.RealVar)]
    enums = [v for v in ir.mode if isinstance(v, I.EnumVar)]
    X = np.empty((n, len(reals)))
    for k, v in enumerate(reals):
        # the floats inside the exact range (float(0.44) lies above 11/25)
        lo, hi = sampling._float_up(v.lo), sampling._float_down(v.hi)
        col = rng.uniform(lo, hi, n)
        special = [float(t) for t in gen.thresholds.get(v.name, [])] + [lo, hi]
        special += [math.nextafter(t, math.inf) for t in special] + [math.nextafter(t, -math.inf) for t in special]
        special = [t for t in special if v.lo <= Fraction(t) <= v.hi]
        pick = rng.random(n) < 0.35
        col[pick] = rng.choice(special, pick.sum())
        X[:, k] = col
    # Near ties of multi-variable comparisons: one variable solved for `form == 0` (in floats, so the
    # value lands within rounding of the zero set, where the evaluator must say "unsure").
    names = [v.name for v in reals]
    for m in range(0, n, 3):
        if not gen.forms:
            break
        form = gen.forms[int(rng.integers(len(gen.forms)))]
        var, c = next(iter(form.coeffs.items()))
        k = names.index(var)
        rest = float(form.const) + sum(float(d) * X[m, names.index(u)] for u, d in form.coeffs.items() if u != var)
        x = -rest / float(c)
        v = reals[k]
        if v.lo <= Fraction(x) <= v.hi:
            X[m, k] = x
    E = np.stack([rng.integers(0, len(v.members), n) for v in enums], axis=1) if enums else np.zeros((n, 0), np.int64)
    return names, [v.name for v in enums], X, E


def exact_point(ir, reals, enums, X, E, m: int) -> dict:
    p = {n: Fraction(float(X[m, k])) for k, n in enumerate(reals)}
    for k, n in enumerate(enums):
        p[n] = ir.mode[[v.name for v in ir.mode].index(n)].members[int(E[m, k])]
    return p


def built_pass(ir):
    p = ordered_pass.new_pass(ir, None, 10.0)
    assumed = bounds.pred_box(I.And(args=[a.pred for a in ir.assumes]), p.space) if ir.assumes else p.space
    p.build_boxes(assumed)
    return p, assumed


@SETTINGS
@given(gen=rulesets(max_rules=6), seed=st.integers(0, 2**16))
def test_certain_verdicts_of_the_evaluator_are_exact(gen, seed):
    ir = gen.ir
    reals, enums, X, E = points(gen, seed)
    members = {v.name: list(v.members) for v in ir.mode if isinstance(v, I.EnumVar)}
    ev = sampling._Evaluator(reals, enums, X, E, members)
    for pred in [r.when for r in ir.rules] + [a.pred for a in ir.assumes]:
        for positive in (True, False):
            v, c = ev.eval(pred, positive)
            certain = np.ones(len(X), bool) if c is None else c
            for m in np.flatnonzero(certain)[:80]:
                assert bool(v[m]) == (holds(pred, exact_point(ir, reals, enums, X, E, m)) == positive)


@SETTINGS
@given(gen=rulesets(max_rules=6), seed=st.integers(0, 2**16))
def test_the_box_table_agrees_with_the_guards_where_the_assumptions_hold(gen, seed):
    ir = gen.ir
    p, _ = built_pass(ir)
    reals, enums, X, E = points(gen, seed)
    for j, rule in enumerate(ir.rules):
        if not p.box_table.listed[j]:
            continue
        fast = p.box_table.holds([j], X, E)[0]
        for m in range(len(X)):
            point = exact_point(ir, reals, enums, X, E, m)
            if all(holds(a.pred, point) for a in ir.assumes):
                assert bool(fast[m]) == holds(rule.when, point), (rule.name, point)


@SETTINGS
@given(gen=rulesets(max_rules=6), seed=st.integers(0, 2**16))
def test_a_search_hit_satisfies_its_predicates_exactly(gen, seed):
    ir = gen.ir
    p, _ = built_pass(ir)
    p.live = list(range(len(ir.rules)))
    for i in range(len(ir.rules)):
        point = p.search(i, [], p.boxes[i])
        if point is not None:
            assert p.decides_at(i, point), (ir.rules[i].name, point)
        # count=1: the random round is the box's center only, so most hits come from the
        # crossing segments
        true = [a.pred for a in ir.assumes] + [ir.rules[i].when]
        false = [ir.rules[j].when for j in p.prefix(i)]
        point = sampling.search(p.boxes[i], true, false, p.dimension_members, count=1,
                                rng=np.random.default_rng(seed))
        if point is not None:
            assert p.decides_at(i, point), (ir.rules[i].name, point)
    point = p.search(None, [], p.space)
    if point is not None:
        assert p.decides_at(None, point)


@SETTINGS
@given(gen=rulesets(max_rules=6), seed=st.integers(0, 2**16))
def test_sample_deciders_are_exact_and_the_overlap_filter_changes_nothing(gen, seed):
    ir = gen.ir
    p, assumed = built_pass(ir)
    plain = sampling.sample(ir, p.boxes, assumed, seed=seed, table=p.box_table)
    filtered = sampling.sample(ir, p.boxes, assumed, seed=seed, table=p.box_table, overlap=p.overlap_matrix())
    assert (plain.decider == filtered.decider).all()
    by_row = sampling.sample(ir, p.boxes, assumed, seed=seed, table=p.box_table, overlap=p.overlap_row)
    assert (plain.decider == by_row.decider).all()
    members = {v.name: list(v.members) for v in ir.mode if isinstance(v, I.EnumVar)}
    for m in np.flatnonzero(plain.decider != -1)[:150]:
        point = plain.point(int(m), members)
        if not all(holds(a.pred, point) for a in ir.assumes):
            raise AssertionError(f"a decided sample point breaks the assumptions: {point}")
        first = next((k for k, r in enumerate(ir.rules) if holds(r.when, point)), -2)
        assert first == plain.decider[m], (point, first, plain.decider[m])


def _slabs(n: int) -> I.RulesetIR:
    """The bench's nested slabs (`random_rules.slabs`): `1*x0 + 2*x1 + 3*x2 + 1*x3 + 2*x4 < c_k`,
    c_k rising."""
    from numerla_dsl.frontend import check
    from numerla_dsl.random_rules import slabs

    ir, diags = check(slabs(n), "slabs.ssc")
    assert ir is not None, diags
    return ir


def test_the_crossing_segments_find_where_each_nested_slab_decides():
    # `L < c_k`, c_k rising: rule k decides on a slab a hundredth of the box's range of L, which
    # random points of its (bounding) box almost never meet; the segments meet every slab
    ir = _slabs(100)
    p, _ = built_pass(ir)
    for k in range(1, 100):
        true, false = [ir.rules[k].when], [ir.rules[k - 1].when]
        point = sampling.search(p.boxes[k], true, false, p.dimension_members, count=1)
        assert point is not None and holds(ir.rules[k].when, point) and not holds(ir.rules[k - 1].when, point)


@SETTINGS
@given(gen=rulesets(max_rules=6))
def test_the_scalar_crossing_points_are_the_array_ones(gen):
    # the two implementations of `_crossing_points` (plain floats for small problems): the same
    # points, up to rounding
    ir = gen.ir
    p, _ = built_pass(ir)
    p.live = list(range(len(ir.rules)))
    for i in range(len(ir.rules)):
        box = p.boxes[i]
        if box.is_empty():
            continue
        lo, hi = sampling._inside(box)
        if np.any(lo > hi):
            continue
        reals = list(box.reals)
        center = np.clip((lo + hi) / 2, lo, hi)
        true = [a.pred for a in ir.assumes] + [ir.rules[i].when]
        false = [ir.rules[j].when for j in p.prefix(i)]
        args = (reals, lo, hi, center, [False] * len(reals), true, false, p.atoms)
        fast, arrays = sampling._crossing_points(*args, scalar=True), sampling._crossing_points(*args, scalar=False)
        assert (fast is None) == (arrays is None)
        if fast is not None:
            scale = np.maximum(np.abs(lo), np.abs(hi)) + 1
            assert fast.shape == arrays.shape and np.all(np.abs(fast - arrays) <= 1e-9 * scale), (fast, arrays)


def _bands(n: int) -> I.RulesetIR:
    """`k <= v < k + 1 and room >= f(k) * v - g(k) and light != red`: narrow boxes in `v`."""
    from numerla_dsl.frontend import check

    rules = "\n".join(f"rule b{k}:\n  when {k} <= v < {k + 1} and room >= {0.25 + 0.125 * k} * v - {0.0625 * k * (k + 1)}"
                      f" and light != red\n  allow a <= 1\n" for k in range(n))
    text = (f"ruleset b\nmode {{\n  v : real [0, {n}]\n  room : real [0, {n * n}]\n  light : {{red, yellow, green}}\n}}\n"
            "action a : {0, 1}\n" + rules + "otherwise allow *\nfallback a = 0\n")
    ir, diags = check(text, "bands.ssc")
    assert ir is not None, diags
    return ir


def test_the_sorted_column_gives_every_band_the_deciders_of_the_overlap_matrix():
    # beyond the overlap matrix (`overlap` a row function) a rule's candidates are the points
    # inside its box's bounds in one sorted column: the same deciders, and each band decides
    ir = _bands(80)
    p, assumed = built_pass(ir)
    filtered = sampling.sample(ir, p.boxes, assumed, table=p.box_table, overlap=p.overlap_matrix())
    by_row = sampling.sample(ir, p.boxes, assumed, table=p.box_table, overlap=p.overlap_row)
    assert (filtered.decider == by_row.decider).all()
    assert all(by_row.decides_somewhere(k) for k in range(len(ir.rules)))


@SETTINGS
@given(gen=rulesets(max_rules=6), seed=st.integers(0, 2**16))
def test_the_sorted_column_slice_holds_every_point_of_a_box(gen, seed):
    # `_UniformRows.inside(k)`: a superset of the rows whose point lies in slot k's float bounds
    ir = gen.ir
    p, _ = built_pass(ir)
    spans = [sampling._inside(b) for b in p.boxes if not b.is_empty()]
    spans = [sp for sp in spans if not np.any(sp[0] > sp[1])]
    if len(spans) < 2:
        return
    reals, _, X, _ = points(gen, seed)
    rows = np.arange(X.shape[0])
    index = sampling._UniformRows(X, np.zeros(0, np.int64), np.zeros(0, np.int64), None, spans, rows=rows)
    for k, (lo, hi) in enumerate(spans):
        inside = np.flatnonzero(np.all((X >= lo) & (X <= hi), axis=1))
        assert set(inside.tolist()) <= set(index.inside(k).tolist())


@settings(max_examples=200, deadline=None)
@given(deciders=st.lists(st.integers(-2, 7), max_size=40), rules=st.lists(st.integers(-2, 8), max_size=6))
def test_rows_of_any_is_rows_of_each_rule_in_turn(deciders: list[int], rules: list[int]) -> None:
    m = len(deciders)
    s = sampling.Sample([], [], np.zeros((m, 0)), np.zeros((m, 0), np.int64), np.asarray(deciders, np.int64))
    want = [r for i in rules for r in s.rows_of(i).tolist()]
    assert s.rows_of_any(np.asarray(rules, np.int64)).tolist() == want


@SETTINGS
@given(gen=rulesets(max_rules=6), seed=st.integers(0, 2**16))
def test_the_scalar_first_hit_is_the_array_one(gen, seed):
    # `_first_hit` evaluates up to `_SCALAR_POINTS` points in plain floats: the same point, the
    # same partial point, on points biased to thresholds and to the zero sets of comparisons
    import pytest

    ir = gen.ir
    reals, enums, X, E = points(gen, seed, n=64)
    members = {v.name: list(v.members) for v in ir.mode if isinstance(v, I.EnumVar)}
    atoms: dict = {}
    guards = [r.when for r in ir.rules]
    for start in range(0, 64, 8):
        Xs, Es = X[start:start + 8], E[start:start + 8]
        for k in range(len(guards)):
            true = [a.pred for a in ir.assumes] + [guards[k]]
            false = guards[:k]
            got = []
            for limit in (8, 0):
                with pytest.MonkeyPatch.context() as mp:
                    mp.setattr(sampling, "_SCALAR_POINTS", limit)
                    partial: list = []
                    hit = sampling._first_hit(reals, enums, Xs, Es, members, atoms, true, false, partial, None)
                    got.append((hit, partial))
            assert got[0] == got[1], (k, got)
