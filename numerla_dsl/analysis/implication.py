"""A cheap, sound test that one guard implies another, with no solver call.

Contract: `implies(a, b)` True means every mode where `a` holds satisfies `b` (over the reals, with
no range or assumption used); False proves nothing. It decides by structure: conjunctions and
disjunctions are decomposed, and two atoms are compared as
* the same node;
* two linear comparisons on proportional left-hand sides (`c.x + k1 < 0` implies `2c.x + k2 <= 0`
  when `k2 / 2 >= k1`), exactly in rationals;
* two tests of one enumeration (`e in S` implies `e in T` when S is a subset of T).

The ordered pass uses it to drop from every later prefix an earlier rule whose guard implies a
later live rule's (its `not when` adds nothing to "rule i decides"): on nested slabs
(`L < c_1`, `L < c_2`, ...) every prefix shrinks to the one rule just above. No library fits: the
test must be exact in rationals and cost microseconds (a Z3 query costs a millisecond).
"""

from __future__ import annotations

from fractions import Fraction

from numerla_dsl.ir import And, Cmp, Const, EnumIn, Linear, Or, Pred

_MAX_ATOM_PAIRS = 4096  # a bound on the atom comparisons of one call (it is a prefilter)


def implies(a: Pred, b: Pred) -> bool:
    budget = [_MAX_ATOM_PAIRS]
    return _implies(a, b, budget)


class Conjunction:
    """A guard that is a conjunction of atoms, indexed for `implies_conj`: per linear direction
    the tightest upper bound, per enumeration the members it allows, and the other atoms."""

    __slots__ = ("upper", "enums", "other")

    def __init__(self, atoms: list[Pred]):
        self.upper: dict[tuple, tuple[Fraction, bool]] = {}  # direction -> (bound, strict)
        self.enums: dict[str, frozenset[str]] = {}
        self.other: list[Pred] = []
        for a in atoms:
            ups = _uppers(a) if isinstance(a, Cmp) and isinstance(a.expr, Linear) else None
            if ups is not None:
                for key, bound, strict in map(_direction, ups):
                    have = self.upper.get(key)
                    if have is None or bound < have[0] or (bound == have[0] and strict):
                        self.upper[key] = (bound, strict)
            elif isinstance(a, EnumIn):
                ms = frozenset(a.members)
                self.enums[a.var] = self.enums.get(a.var, ms) & ms
            else:
                self.other.append(a)

    @staticmethod
    def of(p: Pred) -> "Conjunction | None":
        """The conjunction's index, or None when `p` is not a conjunction of atoms."""
        atoms = p.args if isinstance(p, And) else [p]
        if any(isinstance(a, (And, Or)) for a in atoms):
            return None
        return Conjunction(atoms)


def implies_conj(a: Conjunction, b: Conjunction) -> bool:
    """`implies` for two conjunctions, in time linear in their atoms: each atom of b is implied by
    one atom of a (a tighter bound on the same direction, a subset of members, the same atom)."""
    for key, (bound, strict) in b.upper.items():
        have = a.upper.get(key)
        if have is None or not (have[0] < bound or (have[0] == bound and (have[1] or not strict))):
            return False
    for var, ms in b.enums.items():
        have_ms = a.enums.get(var)
        if have_ms is None or not have_ms <= ms:
            return False
    return all(any(type(x) is type(y) and x == y for x in a.other) for y in b.other)


def _direction(u: "_Upper") -> tuple[tuple, Fraction, bool]:
    """`c.x + k OP 0` as `d.x OP bound` with d = c / |c_first| (one key per direction)."""
    coeffs, k, strict = u
    if not coeffs:
        return ((), -k, strict)  # a constant comparison: 0 OP -k
    names = sorted(coeffs)
    scale = coeffs[names[0]]
    if scale.denominator == 1 and (scale.numerator == 1 or scale.numerator == -1):
        # the common unit first coefficient: the same values without a Fraction division each
        return (tuple((n, coeffs[n]) for n in names), -k, strict)
    scale = abs(scale)
    return (tuple((n, coeffs[n] / scale) for n in names), -k / scale, strict)


def _implies(a: Pred, b: Pred, budget: list[int]) -> bool:
    if isinstance(b, Const) and b.value or isinstance(a, Const) and not a.value:
        return True
    if isinstance(b, And):
        return all(_implies(a, x, budget) for x in b.args)
    if isinstance(a, Or):
        return all(_implies(x, b, budget) for x in a.args)
    if isinstance(a, And):
        return any(_implies(x, b, budget) for x in a.args)
    if isinstance(b, Or):
        return any(_implies(a, x, budget) for x in b.args)
    budget[0] -= 1
    if budget[0] < 0:
        return False
    return _atom(a, b)


def _atom(a: Pred, b: Pred) -> bool:
    if a is b:
        return True
    if isinstance(a, EnumIn) and isinstance(b, EnumIn):
        return a.var == b.var and set(a.members) <= set(b.members)
    if isinstance(a, Cmp) and isinstance(b, Cmp) and isinstance(a.expr, Linear) and isinstance(b.expr, Linear):
        need = _uppers(b)
        have = _uppers(a)
        if need is None or have is None:
            return a == b
        return all(any(_upper_implies(h, n) for h in have) for n in need)
    return type(a) is type(b) and a == b


# An "upper" constraint: sum(coeffs * x) + const < 0 (strict) or <= 0.
_Upper = tuple[dict[str, Fraction], Fraction, bool]


def _uppers(c: Cmp) -> list[_Upper] | None:
    coeffs = {n: q for n, q in c.expr.coeffs.items() if q.numerator != 0}
    k = c.expr.const
    if c.op == "<":
        return [(coeffs, k, True)]
    if c.op == "<=":
        return [(coeffs, k, False)]
    if c.op == "!=":
        return None  # `!=`: only the same node implies it
    neg = {n: -q for n, q in coeffs.items()}
    if c.op == ">":
        return [(neg, -k, True)]
    if c.op == ">=":
        return [(neg, -k, False)]
    if c.op == "==":
        return [(coeffs, k, False), (neg, -k, False)]
    return None


def _upper_implies(a: _Upper, b: _Upper) -> bool:
    """`ca.x + ka OP 0` implies `cb.x + kb OP 0`: cb = lam * ca (lam > 0) and the bound on ca.x
    that `a` gives, -ka, is below the one `b` needs, -kb / lam (strictly, where only b is strict)."""
    ca, ka, sa = a
    cb, kb, sb = b
    if ca.keys() != cb.keys():
        return False
    if not ca:  # two constants: a holds nowhere, or b holds everywhere
        nowhere = ka >= 0 if sa else ka > 0
        everywhere = kb < 0 if sb else kb <= 0
        return nowhere or everywhere
    lam: Fraction | None = None
    for n, q in ca.items():
        r = cb[n] / q
        if lam is None:
            if r <= 0:
                return False
            lam = r
        elif r != lam:
            return False
    assert lam is not None
    upper_a, upper_b = -ka, -kb / lam
    return upper_a < upper_b or (upper_a == upper_b and (sa or not sb))


__all__ = ["implies"]
