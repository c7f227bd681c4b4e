"""SSC110's fixed sets are planned once per distinct allowed set (`first_match_trap._fixed_sets`):
the same sets, rule by rule, as planning every rule's set on its own."""

from __future__ import annotations

import numpy as np
import pytest

from numerla_dsl.analysis.first_match_trap import _fixed, _fixed_sets
from numerla_dsl.compiled.guards import _Compiler
from numerla_dsl.compiled.plans import _plan_allow
from numerla_dsl.frontend import check
from runtime.applications.bench.lint_shapes import SHAPES


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k] for k in a)


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_fixed_sets_equal_one_plan_per_rule(shape: str) -> None:
    ir, _ = check(SHAPES[shape](150), f"{shape}.ssc")
    comp = _Compiler(ir)
    each = [_fixed(_plan_allow(comp, r.allow, r.name)) for r in ir.rules]
    shared = _fixed_sets(ir, lambda: 1.0)
    assert len(shared) == len(each) and all(_same(a, b) for a, b in zip(shared, each))
    assert any(s is not None for s in shared)


# ------------------------------------------------------------ which pairs of fixed sets are disjoint

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl.analysis.first_match_trap import _SetTable

_ENDS = [Fraction(k, 2) for k in range(-2, 5)]


@st.composite
def fixed_sets(draw) -> dict:
    """A fixed set over a discrete control `a` (5 choices) and an interval control `p`, keyed in
    either order (the plans' order is the compiler's)."""
    mask = np.array(draw(st.lists(st.booleans(), min_size=5, max_size=5)))
    lo, hi = sorted(draw(st.lists(st.sampled_from(_ENDS), min_size=2, max_size=2)))
    flags = (draw(st.booleans()), draw(st.booleans()))
    items = [("a", mask), ("p", (lo, hi, flags))]
    return dict(items if draw(st.booleans()) else items[::-1])


def _inside(x: Fraction, iv: tuple) -> bool:
    lo, hi, (lo_open, hi_open) = iv
    return (lo < x or (x == lo and not lo_open)) and (x < hi or (x == hi and not hi_open))


def _share(a: dict, b: dict) -> bool:
    """An action in both: a common choice, and a point of both intervals among their ends and the
    midpoints of any two ends (a non-empty intersection holds its midpoint or its closed end)."""
    ends = [a["p"][0], a["p"][1], b["p"][0], b["p"][1]]
    points = ends + [(x + y) / 2 for x in ends for y in ends]
    return bool((a["a"] & b["a"]).any()) and any(_inside(x, a["p"]) and _inside(x, b["p"]) for x in points)


@settings(max_examples=300, deadline=None)
@given(sets=st.lists(st.one_of(st.none(), fixed_sets()), min_size=2, max_size=8), j=st.integers(0, 7))
def test_disjoint_from_says_which_fixed_sets_share_no_action(sets: list, j: int) -> None:
    j %= len(sets)
    table = _SetTable(sets)
    earlier = np.arange(len(sets))
    got = table.disjoint_from(j, earlier) if sets[j] is not None else None
    if got is None:
        return
    want = [s is not None and not _share(s, sets[j]) for s in sets]
    assert got.tolist() == want
    assert table.disjoint_from(j, earlier).tolist() == want  # (the row, once filled, is reused)
