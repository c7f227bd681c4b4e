"""Pieces of a box outside a union of boxes: a depth-first box difference on float hulls.

A witness search for "rule i decides somewhere" (SSC102): the box of rule i minus the boxes of the
earlier rules that meet it. In a dense file (random, 10,000 rules) a rule that is not shadowed is
often covered but for a sliver that random points miss, and the solver then spent 70 s finding
those slivers; the difference finds them directly.

The boxes are closed float hulls rounded outwards (`Pass._lo`, `_hi`, `_enum`: one bit per
enumeration member), so a float point of a piece lies strictly outside every subtracted box: no
subtracted rule holds there. The pieces are closed float boxes; a piece is split by the first box
that meets it (the boxes are taken in order, and a piece's parts need only the boxes after the one
that split it), into at most two slabs per real dimension and one part per enumeration, and the
part inside that box is dropped. The search stops after `budget` pieces. It proves nothing by
itself: the caller checks a point of a piece exactly (the rule's guard and the assumptions there).
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

Piece = tuple[np.ndarray, np.ndarray, np.ndarray]  # lo, hi (float), enumeration bit masks


def pieces(lo: np.ndarray, hi: np.ndarray, enum: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray,
           box_enum: np.ndarray, budget: int = 128) -> Iterator[Piece]:
    """The pieces of the box (`lo`, `hi`, `enum`) that meet none of the boxes (rows of `box_lo`,
    `box_hi`, `box_enum`), depth first, at most `budget` pieces examined. Each piece carries the
    boxes that may meet it (those that met its parent, after the one that split it): a part of a
    piece meets no box its piece did not."""
    dims, enums = len(lo), len(enum)
    stack: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = [(lo, hi, enum, np.arange(len(box_lo)))]
    seen = 0
    while stack and seen < budget:
        lo, hi, en, cand = stack.pop()
        seen += 1
        ok = np.all(box_lo[cand] <= hi, axis=1) & np.all(box_hi[cand] >= lo, axis=1)
        if enums:
            ok &= np.all((box_enum[cand] & en) != 0, axis=1)
        meeting = cand[ok]
        if not meeting.size:
            yield lo, hi, en
            continue
        k, rest = meeting[0], meeting[1:]
        b_lo, b_hi, b_en = box_lo[k], box_hi[k], box_enum[k]
        lo, hi = lo.copy(), hi.copy()
        parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for d in range(dims):
            if lo[d] < b_lo[d]:  # the slab below the box in dimension d
                h = hi.copy()
                h[d] = math.nextafter(float(b_lo[d]), -math.inf)
                parts.append((lo.copy(), h, en, rest))
                lo[d] = b_lo[d]
            if hi[d] > b_hi[d]:  # the slab above it
                low = lo.copy()
                low[d] = math.nextafter(float(b_hi[d]), math.inf)
                parts.append((low, hi.copy(), en, rest))
                hi[d] = b_hi[d]
        for e in range(enums):
            outside = int(en[e]) & ~int(b_en[e])
            if outside:  # the members of enumeration e that the box leaves out
                out = en.copy()
                out[e] = outside
                parts.append((lo, hi, out, rest))
                en = en.copy()
                en[e] = int(en[e]) & int(b_en[e])
        stack.extend(reversed(parts))  # (what is left is inside box k: dropped)
