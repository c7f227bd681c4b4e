"""`uncovered.pieces`: the parts of a box outside a union of boxes (float hulls).

Sound: every piece lies inside the box and meets none of the subtracted boxes, so a point of it is
outside them all (the SSC102 witness search relies on that). Complete with a large budget: where a
grid point of the box lies outside every subtracted box, some piece holds it.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl.analysis.uncovered import pieces

GRID = np.arange(0, 10.5, 0.5)


@st.composite
def boxes(draw, n: int):
    rows = []
    for _ in range(n):
        a, b = sorted(draw(st.lists(st.sampled_from(list(GRID)), min_size=2, max_size=2)))
        c, d = sorted(draw(st.lists(st.sampled_from(list(GRID)), min_size=2, max_size=2)))
        rows.append(([a, c], [b, d], [draw(st.integers(1, 7))]))
    lo, hi, en = (np.array([r[k] for r in rows], dtype=float if k < 2 else np.int64) for k in range(3))
    return lo, hi, en.reshape(n, 1)


def _inside(x: np.ndarray, e: int, lo, hi, en) -> np.ndarray:
    return np.all(lo <= x, axis=1) & np.all(hi >= x, axis=1) & ((en[:, 0] >> e) & 1 == 1)


@settings(max_examples=200, deadline=None)
@given(data=st.data(), n=st.integers(0, 12))
def test_pieces_are_inside_the_box_and_outside_every_subtracted_one(data, n: int) -> None:
    lo, hi, en = data.draw(boxes(n)) if n else (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 1), np.int64))
    box = (np.array([1.0, 1.0]), np.array([9.0, 9.0]), np.array([7], dtype=np.int64))
    found = list(pieces(*box, lo, hi, en, budget=100_000))
    for p_lo, p_hi, p_en in found:
        assert np.all(p_lo <= p_hi) and np.all(p_lo >= box[0]) and np.all(p_hi <= box[1])
        assert p_en[0] != 0 and p_en[0] & ~box[2][0] == 0
        for e in range(3):
            if (p_en[0] >> e) & 1:
                for x in (p_lo, p_hi, (p_lo + p_hi) / 2):  # corners and middle of the piece
                    assert not _inside(x, e, lo, hi, en).any()
    # complete: a grid point of the box outside every subtracted box lies in some piece
    for x in GRID[(GRID >= 1) & (GRID <= 9)]:
        for y in GRID[(GRID >= 1) & (GRID <= 9)]:
            for e in range(3):
                pt = np.array([x, y])
                if not _inside(pt, e, lo, hi, en).any():
                    assert any(np.all(a <= pt) and np.all(b >= pt) and (m[0] >> e) & 1 for a, b, m in found)


def test_a_covered_box_has_no_piece() -> None:
    box = (np.array([0.0]), np.array([4.0]), np.zeros(0, np.int64))
    lo, hi = np.array([[0.0], [2.0]]), np.array([[2.0], [4.0]])
    assert list(pieces(*box, lo, hi, np.zeros((2, 0), np.int64))) == []
    assert len(list(pieces(*box, lo[:1], hi[:1], np.zeros((1, 0), np.int64)))) == 1
