"""Whether a box lies inside a union of boxes, decided exactly on the grid of their bounds.

SSC102 on files whose guards are boxes (one-variable bounds and enumeration tests: a table of
cells, the bench's random and enums files): "the modes of rule i lie inside the union of the
earlier rules' guards" is then a question about boxes, and a depth-first box difference answers it
without the solver. Before, each such rule cost a Z3 check plus a minimal core (enums, 10,000
rules: 7081 shadowed rules, about 55 s).

The grid: per real dimension, the distinct bound values v_0 < v_1 < ... of all boxes; cell 2k is
the point v_k and cell 2k+1 the open interval (v_k, v_{k+1}). Every box is a range of cells per
dimension (a strict end leaves its point cell out), so the difference is integer arithmetic and
exact; an enumeration is a bit mask of its members. (`uncovered` does the same on float hulls,
rounded outwards: enough to find a witness, not to prove a cover.)

Contract of `Grid.cover(i, candidates)`: `Covered(used)` iff box i lies inside the union of the
candidates' boxes, `used` a subset of them whose union already contains it; `Outside(lo, hi, en)`
a non-empty cell range of box i that meets none of them; None when the search ran out of its budget
(proves nothing). `Grid.minimal` shrinks a covering set by deletion, so that no box of it can be
left out. No library fits: the interval-tree and R-tree packages answer overlap queries, not
"is this box covered by the union of those".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Sequence

import numpy as np

from numerla_dsl.analysis.bounds import Box
from numerla_dsl.ir import EnumVar, RealVar

BUDGET = 512  # pieces examined per question before it is left to the solver


@dataclass(frozen=True)
class Covered:
    used: list[int]


@dataclass(frozen=True)
class Outside:
    lo: np.ndarray
    hi: np.ndarray
    en: np.ndarray


@dataclass(frozen=True)
class Grid:
    """The boxes of a file as cell ranges (`lo`, `hi`: (n, reals), inclusive) and member masks."""

    lo: np.ndarray
    hi: np.ndarray
    enum: np.ndarray  # (n, enumerations) int64
    values: list[list[Fraction]]  # per real dimension, the sorted distinct bound values
    reals: list[str]
    enums: list[EnumVar]
    _rows: dict = field(default_factory=dict, compare=False, repr=False)  # `_row`'s cache

    @classmethod
    def of(cls, boxes: Sequence[Box], mode: Sequence[RealVar | EnumVar]) -> "Grid | None":
        """None when an enumeration has more members than a mask holds (63)."""
        reals = [v.name for v in mode if not isinstance(v, EnumVar)]
        enums = [v for v in mode if isinstance(v, EnumVar)]
        if any(len(v.members) > 62 for v in enums):
            return None
        n = len(boxes)
        empty = [b.is_empty() for b in boxes]
        lo, hi = np.zeros((n, len(reals)), np.int64), np.zeros((n, len(reals)), np.int64)
        values: list[list[Fraction]] = []
        for d, name in enumerate(reals):
            spans = [b.reals[name] for b in boxes]
            # sorted by float first: a float comparison is exact when the floats differ (rounding
            # is monotone), and the Fractions are compared only on float ties
            vals = sorted({v for s in spans for v in (s[0], s[2])}, key=lambda v: (float(v), v))
            rank = {v: k for k, v in enumerate(vals)}
            lo[:, d] = [2 * rank[a] + (1 if a_open else 0) for a, a_open, _, _ in spans]
            hi[:, d] = [2 * rank[z] - (1 if z_open else 0) for _, _, z, z_open in spans]
            values.append(vals)
        bits = [{name: 1 << m for m, name in enumerate(v.members)} for v in enums]
        masks = [[sum(bit[name] for name in b.enums[v.name]) for v, bit in zip(enums, bits)] for b in boxes]
        enum = np.array(masks, dtype=np.int64).reshape(n, len(enums))
        for j in np.flatnonzero(empty):  # an empty box meets nothing
            lo[j], hi[j], enum[j] = 1, 0, 0
        return cls(lo, hi, enum, values, reals, enums)

    def cover(self, i: int, candidates: Sequence[int], budget: int = BUDGET,
              within: int | None = None) -> Covered | Outside | None:
        """See the module doc. Each piece is split by the candidate that takes most of it (in cells
        and members: fewer pieces, and smaller covering sets to shrink) into at most two slabs per
        real dimension and one part per enumeration, outside that candidate (none if it contains
        the piece); a part meets only the other candidates its piece met. `within`: the part of box
        i inside that box only."""
        lo, hi, en = self._row(i)
        if within is not None:
            w_lo, w_hi, w_en = self._row(within)
            lo = tuple(map(max, lo, w_lo))
            hi = tuple(map(min, hi, w_hi))
            en = tuple(a & b for a, b in zip(en, w_en))
        if any(a > z for a, z in zip(lo, hi)) or not all(en):
            return Covered([])  # nothing to cover
        stack = [(lo, hi, en, list(candidates))]
        used: set[int] = set()
        seen = 0
        while stack:
            if seen >= budget:
                return None
            lo, hi, en, cand = stack.pop()
            seen += 1
            meeting, share = self._meeting(lo, hi, en, cand)
            if not meeting:
                return Outside(np.array(lo), np.array(hi), np.array(en))
            best = max(range(len(meeting)), key=share.__getitem__)
            k = meeting[best]
            rest = meeting[:best] + meeting[best + 1:]
            used.add(k)
            b_lo, b_hi, b_en = self._row(k)
            lo, hi = list(lo), list(hi)
            for d in range(len(lo)):
                if lo[d] < b_lo[d]:  # the slab below candidate k in dimension d
                    stack.append((tuple(lo), (*hi[:d], b_lo[d] - 1, *hi[d + 1:]), en, rest))
                    lo[d] = b_lo[d]
                if hi[d] > b_hi[d]:  # the slab above it
                    stack.append(((*lo[:d], b_hi[d] + 1, *lo[d + 1:]), tuple(hi), en, rest))
                    hi[d] = b_hi[d]
            lo, hi, en = tuple(lo), tuple(hi), list(en)
            for e in range(len(en)):
                outside = en[e] & ~b_en[e]
                if outside:  # the members of enumeration e that candidate k leaves out
                    stack.append((lo, hi, (*en[:e], outside, *en[e + 1:]), rest))
                    en[e] &= b_en[e]
            # what is left is inside candidate k: dropped
        return Covered(sorted(used))

    def _meeting(self, lo: tuple, hi: tuple, en: tuple, cand: list[int]) -> tuple[list[int], list[float]]:
        """The candidates that meet the piece, and how much of it each takes (cells times members);
        vectorised for many candidates, a plain loop for up to 48 (numpy costs about 60 us a piece
        whatever the count, the loop about 1 us per candidate)."""
        if len(cand) > 48:
            idx = np.asarray(cand, dtype=np.int64)
            L, H, E = self.lo[idx], self.hi[idx], self.enum[idx]
            a_lo, a_hi, a_en = np.array(lo), np.array(hi), np.array(en, dtype=np.int64)
            ok = np.all(L <= a_hi, axis=1) & np.all(H >= a_lo, axis=1) & np.all((E & a_en) != 0, axis=1)
            share = (np.prod(np.minimum(H[ok], a_hi) - np.maximum(L[ok], a_lo) + 1, axis=1, dtype=np.float64)
                     * np.prod(np.bitwise_count(E[ok] & a_en), axis=1, dtype=np.float64))
            return idx[ok].tolist(), share.tolist()
        meeting, share = [], []
        for j in cand:
            b_lo, b_hi, b_en = self._row(j)
            cells = 1.0
            for a, z, c, y in zip(lo, hi, b_lo, b_hi):
                cells *= min(z, y) - max(a, c) + 1
                if cells <= 0:
                    break
            else:
                for a, b in zip(en, b_en):
                    cells *= (a & b).bit_count()
                if cells:
                    meeting.append(j)
                    share.append(cells)
        return meeting, share

    def _row(self, j: int) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
        """Box j's cell ranges and masks as Python ints (built once per box)."""
        row = self._rows.get(j)
        if row is None:
            row = self._rows[j] = (tuple(self.lo[j].tolist()), tuple(self.hi[j].tolist()), tuple(self.enum[j].tolist()))
        return row

    def minimal(self, i: int, used: list[int]) -> list[int] | None:
        """`used` (a covering set of box i) shrunk by deletion: each box is dropped when the rest
        still covers box i. None if a check ran out of its budget. (The rest covers box i iff it
        covers the part of box i inside the dropped box, a smaller question.)"""
        keep = list(used)
        k = 0
        while k < len(keep) and len(keep) > 1:
            trial = keep[:k] + keep[k + 1:]
            out = self.cover(i, trial, within=keep[k])
            if out is None:
                return None
            if isinstance(out, Covered):  # (`out.used` covers only the part inside keep[k])
                keep = trial
                continue  # the same position now holds the next box
            k += 1
        return keep

    def point(self, piece: Outside) -> dict[str, Fraction | str]:
        """A mode in the piece's cell range: the middle cell of each real dimension (a bound value,
        or the midpoint of an open interval between two) and the first member of each mask."""
        point: dict[str, Fraction | str] = {}
        for d, name in enumerate(self.reals):
            c = int(piece.lo[d] + piece.hi[d]) // 2
            vals = self.values[d]
            point[name] = vals[c // 2] if c % 2 == 0 else (vals[c // 2] + vals[c // 2 + 1]) / 2
        for e, v in enumerate(self.enums):
            mask = int(piece.en[e])
            point[v.name] = v.members[(mask & -mask).bit_length() - 1]
        return point


__all__ = ["BUDGET", "Covered", "Grid", "Outside"]
