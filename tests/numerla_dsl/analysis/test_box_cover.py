"""The exact box cover (`box_cover`, issue 20) against brute force, and SSC102 with it against the
reference pass.

The oracle evaluates the boxes' own Fraction bounds (with their strictness) at every bound value,
at the midpoints between neighbouring values and beyond the ends, for every member: these points
meet every region the boxes can tell apart, and none of it goes through the grid's cell numbering.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl.analysis import ordered_pass
from numerla_dsl.analysis.bounds import Box
from numerla_dsl.analysis.box_cover import Covered, Grid, Outside
from numerla_dsl.frontend import check
from numerla_dsl.interpreter import holds
from numerla_dsl.ir import EnumVar, RealVar

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
MODE = [RealVar(name="x", lo=Fraction(0), hi=Fraction(4)), RealVar(name="y", lo=Fraction(0), hi=Fraction(4)),
        EnumVar(name="c", members=["a", "b", "d"])]
HALVES = st.integers(0, 8).map(lambda k: Fraction(k, 2))


@st.composite
def boxes(draw) -> Box:
    reals = {}
    for name in ("x", "y"):
        a, z = sorted((draw(HALVES), draw(HALVES)))
        reals[name] = (a, draw(st.booleans()), z, draw(st.booleans()))
    members = draw(st.sets(st.sampled_from(["a", "b", "d"]), min_size=1))
    return Box(reals, {"c": frozenset(members)})


def _inside(b: Box, point: dict) -> bool:
    if b.is_empty():
        return False
    for name, (a, a_open, z, z_open) in b.reals.items():
        v = point[name]
        if v < a or v > z or (v == a and a_open) or (v == z and z_open):
            return False
    return point["c"] in b.enums["c"]


def _points(all_boxes: list[Box]):
    per_dim = []
    for name in ("x", "y"):
        vals = sorted({v for b in all_boxes for v in (b.reals[name][0], b.reals[name][2])})
        mids = [(a + z) / 2 for a, z in zip(vals, vals[1:])]
        per_dim.append(vals + mids + [vals[0] - 1, vals[-1] + 1])
    for x, y, c in itertools.product(*per_dim, ["a", "b", "d"]):
        yield {"x": x, "y": y, "c": c}


def _covers(all_boxes: list[Box], target: int, used: list[int]) -> bool:
    return all(any(_inside(all_boxes[j], q) for j in used)
               for q in _points(all_boxes) if _inside(all_boxes[target], q))


def _sides(draw, cuts: list[Fraction]) -> list[tuple[Fraction, bool, Fraction, bool]]:
    """[0, 4] cut at `cuts`, each cut point going to the piece below or above it."""
    ends = [Fraction(0), *cuts, Fraction(4)]
    above = [draw(st.booleans()) for _ in cuts]  # the cut point belongs to the piece above it
    return [(a, k > 0 and not above[k - 1], z, k < len(cuts) and above[k])
            for k, (a, z) in enumerate(zip(ends, ends[1:]))]


@st.composite
def tilings(draw) -> list[Box]:
    """Target first, then a tiling of the space (so the target is covered, and covered only
    with the tiles' strict and closed ends right), less maybe one tile, and a few random boxes."""
    cuts = [sorted(draw(st.sets(HALVES.filter(lambda v: 0 < v < 4), max_size=3))) for _ in range(2)]
    groups = draw(st.sampled_from([[{"a", "b", "d"}], [{"a"}, {"b", "d"}], [{"a", "b"}, {"d"}], [{"a"}, {"b"}, {"d"}]]))
    tiles = [Box({"x": sx, "y": sy}, {"c": frozenset(g)})
             for sx in _sides(draw, cuts[0]) for sy in _sides(draw, cuts[1]) for g in groups]
    if draw(st.booleans()):
        tiles.pop(draw(st.integers(0, len(tiles) - 1)))
    extra = draw(st.lists(boxes(), max_size=3))
    order = draw(st.permutations(tiles + extra))
    return [draw(boxes()), *order]


@SETTINGS
@given(st.one_of(st.lists(boxes(), min_size=2, max_size=12), tilings()))
def test_cover_answers_as_brute_force(all_boxes: list[Box]) -> None:
    grid = Grid.of(all_boxes, MODE)
    target, candidates = 0, list(range(1, len(all_boxes)))
    out = grid.cover(target, candidates)
    truth = _covers(all_boxes, target, candidates)
    assert isinstance(out, Covered) == truth
    if isinstance(out, Covered):
        assert set(out.used) <= set(candidates) and _covers(all_boxes, target, out.used)
        for covering in (out.used, candidates):
            keep = grid.minimal(target, covering)
            assert set(keep) <= set(covering) and _covers(all_boxes, target, keep)
            for k in keep:  # minimal: none of them can be left out
                assert len(keep) == 1 or not _covers(all_boxes, target, [j for j in keep if j != k])
    else:
        assert isinstance(out, Outside)
        point = grid.point(out)
        assert _inside(all_boxes[target], point)
        assert not any(_inside(all_boxes[j], point) for j in candidates)


def _x(a: int, a_open: bool, z: int, z_open: bool) -> Box:
    return Box({"x": (Fraction(a), a_open, Fraction(z), z_open), "y": (Fraction(0), False, Fraction(4), False)},
               {"c": frozenset("abd")})


WHOLE = _x(0, False, 4, False)


@pytest.mark.parametrize("parts,covered", [
    ([_x(0, False, 2, False), _x(2, False, 4, False)], True),
    ([_x(0, False, 2, False), _x(2, True, 4, False)], True),   # the point 2 in the left one
    ([_x(0, False, 2, True), _x(2, False, 4, False)], True),   # and in the right one
    ([_x(0, False, 2, True), _x(2, True, 4, False)], False),   # in neither
    ([_x(0, False, 2, False), _x(4, False, 4, False)], False),  # the open gap (2, 4)
    ([_x(0, True, 4, False)], False),                          # the end point 0
])
def test_strict_and_closed_ends(parts: list[Box], covered: bool) -> None:
    grid = Grid.of([WHOLE, *parts], MODE)
    out = grid.cover(0, list(range(1, len(parts) + 1)))
    assert isinstance(out, Covered) == covered
    if not covered:
        point = grid.point(out)
        assert not any(_inside(b, point) for b in parts)


def test_minimal_drops_only_what_the_rest_covers() -> None:
    """[0, 2], [2, 4] and [4, 4] cover [0, 4]; [1, 3] is then redundant, and dropping it must not
    drop [4, 4], which the part inside [1, 3] does not need."""
    boxes_ = [WHOLE, _x(0, False, 2, False), _x(2, False, 4, True), _x(4, False, 4, False), _x(1, False, 3, False)]
    assert Grid.of(boxes_, MODE).minimal(0, [4, 1, 2, 3]) == [1, 2, 3]


@st.composite
def cell_files(draw) -> str:
    """A table of box rules over two reals and an enumeration, dense enough that unions of earlier
    rules catch later ones."""
    lines = ["ruleset cells", "mode {", "  x : real [0, 4]", "  y : real [0, 4]", "  c : {a, b, d}", "}",
             "action u : {0, 1}"]
    for k in range(draw(st.integers(3, 14))):
        parts = []
        for name in ("x", "y"):
            a, z = sorted((draw(HALVES), draw(HALVES)))
            if a == z:
                z += Fraction(1, 2)
            low = draw(st.sampled_from(["<=", "<"]))
            high = draw(st.sampled_from(["<=", "<"]))
            parts.append(f"{float(a)} {low} {name} {high} {float(z)}")
        members = sorted(draw(st.sets(st.sampled_from(["a", "b", "d"]), min_size=1)))
        if len(members) < 3:
            parts.append(f"c in {{{', '.join(members)}}}")
        lines.append(f"rule r{k}: when {' and '.join(parts)} allow {draw(st.sampled_from(['*', 'u == 0']))}")
    lines.append("fallback u = 0")
    return "\n".join(lines) + "\n"


@SETTINGS
@given(text=cell_files())
def test_ssc102_with_the_cover_gives_the_verdicts_of_the_reference_pass(text: str) -> None:
    ir, diags = check(text, "cells.ssc")
    assert ir is not None, [d.message for d in diags]
    fast = ordered_pass.run(ir, 60.0)
    reference = ordered_pass.run(ir, 60.0, reduce_prefix=False)
    assert not any(d.code == "SSC107" for d in fast + reference)
    assert sorted((d.code, d.rule) for d in fast) == sorted((d.code, d.rule) for d in reference)
    # each named catching set catches: wherever the shadowed rule holds, one of them does (the
    # bounds are halves, so the quarters meet every region: the bounds and the gaps between them)
    names = {r.name: r for r in ir.rules}
    quarters = [Fraction(k, 4) for k in range(17)]
    for d in fast:
        if d.code != "SSC102":
            continue
        catchers = [names[n.split("`")[1]] for n in d.notes]
        for x, y, c in itertools.product(quarters, quarters, ["a", "b", "d"]):
            q = {"x": x, "y": y, "c": c}
            if holds(names[d.rule].when, q):
                assert any(holds(r.when, q) for r in catchers), (d.message, q)
