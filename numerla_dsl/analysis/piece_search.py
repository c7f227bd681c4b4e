"""A witness point where a rule decides, searched in the pieces of its box outside its prefix.

In a dense file (random, 3000 rules) a rule that decides often does so only in slivers of its box
that the earlier rules leave open: random points of the box (`Pass.find_point`) miss them, and the
solver was asked for a witness of SSC105 about 50 times (14 ms each). The box difference of
`uncovered.pieces` (float hulls, rounded outwards) finds those slivers directly: no rule of the
prefix holds at a float point of a piece, so a point of a piece where the rule's guard, the
assumptions and the check's own predicate certainly hold is one where the rule decides and the
predicate holds. The caller replays the point as usual; None proves nothing (the solver is asked).
"""

from __future__ import annotations

import itertools
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from numerla_dsl.analysis import bounds
from numerla_dsl.ir import EnumVar, Pred

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

TRIES = 8  # pieces searched (each one `Pass.search`)


def find_in_pieces(p: "Pass", i: int, extra: Pred, box: bounds.Box, choices: dict[str, list] | None = None,
                   tries: int = TRIES) -> dict | None:
    """An exact point of `box` (the mode dimensions of rule i's box, and maybe lifted controls)
    where rule i decides and `extra` holds, found in the pieces of rule i's box outside the boxes
    of its prefix (`Pass.prefix`), or None."""
    from numerla_dsl.analysis.uncovered import pieces

    if box.is_empty():
        return None
    prefix = p.prefix(i)
    idx = np.asarray(prefix, dtype=np.int64)
    reals = [v.name for v in p.ir.mode if not isinstance(v, EnumVar)]
    enums = [v for v in p.ir.mode if isinstance(v, EnumVar)]
    # The difference starts from rule i's hull cut to `box`'s (a requirement's premise, an empty
    # set's region: often a small part of the rule's box, which most pieces of the whole box miss).
    b_lo, b_hi, b_en = p._float_row(box, reals, enums)
    lo0 = np.maximum(p._lo[i], np.asarray(b_lo, float))
    hi0 = np.minimum(p._hi[i], np.asarray(b_hi, float))
    en0 = p._enum[i] & np.asarray(b_en, np.int64)
    if np.any(lo0 > hi0) or np.any(en0 == 0):
        return None
    for lo, hi, en in itertools.islice(pieces(lo0, hi0, en0, p._lo[idx], p._hi[idx], p._enum[idx]), tries):
        piece = _within(box, reals, lo, hi, enums, en)
        if piece.is_empty():
            continue
        point = p.search(i, [extra], piece, choices, prefix=False)  # (no prefix rule holds in a piece)
        if point is not None:
            return point
    return None


def _within(box: bounds.Box, reals: list[str], lo: np.ndarray, hi: np.ndarray, enums: list[EnumVar],
            en: np.ndarray) -> bounds.Box:
    """`box` cut to a piece (closed float bounds per real of the mode, a member mask per enumeration)."""
    spans = dict(box.reals)
    for n, a, b in zip(reals, lo.tolist(), hi.tolist()):
        x, xs, y, ys = spans[n]
        qa, qb = Fraction(a), Fraction(b)
        if qa > x:
            x, xs = qa, False
        if qb < y:
            y, ys = qb, False
        spans[n] = (x, xs, y, ys)
    sets = dict(box.enums)
    for v, mask in zip(enums, en.tolist()):
        if len(v.members) <= 62:
            sets[v.name] = frozenset(m for k, m in enumerate(v.members) if (int(mask) >> k) & 1) & sets[v.name]
    return bounds.Box(spans, sets, box.void)
