"""Exact evaluation of an atom in C99, for the near-ties the float fast path cannot decide.

The compiled function decides an atom `value(x) > 0` in float with an a-priori error bound `eps`
and, inside `|value| <= eps`, exactly (the Python side with `Fraction`). C has no rationals, so the
generated C code computes the exact sign with integers: every node of the atom's tree (see
`numerla_dsl.target.atoms`) is the integer `M = value * D * 2^F`, where the positive integer `D`
(clearing the rule file's denominators) and the shift `F` (1074 per variable factor: a float64 is
an integer times 2^-1074) are fixed at generation time. Sums align their terms by shifts and
constant factors, products multiply, `min` / `max` / `abs` compare; the sign of the root is the
sign of the value. Magnitudes are bounded from the variables' ranges (checked before any atom is
evaluated), which fixes the width of every integer, so the code uses stack arrays only (no malloc,
no recursion). This is a few hundred operations on ~40-word integers, run only on near-ties.

No C library fits: the target must be dependency-free C99 (an ECU has no GMP), and the widths are
known in advance, so the generic routines here are a dozen short loops.
"""

from __future__ import annotations

import math
from fractions import Fraction

from numerla_dsl.target.atoms import Node

_SCALE = 1074  # a finite float64 is m * 2^e with e >= -1074: m << (e + 1074) is an integer

# The runtime: name -> (C text, names it calls). Only what a file uses is emitted (-Wunused-function).
_RUNTIME: dict[str, tuple[str, tuple[str, ...]]] = {
    "nl_zero": ("""\
static void nl_zero(uint32_t *r, int n)
{
    int i;
    for (i = 0; i < n; ++i) r[i] = 0u;
}""", ()),
    "nl_is_zero": ("""\
static int nl_is_zero(const uint32_t *a, int n)
{
    int i;
    for (i = 0; i < n; ++i) if (a[i]) return 0;
    return 1;
}""", ()),
    "nl_copy": ("""\
static void nl_copy(uint32_t *r, const uint32_t *a, int n)
{
    int i;
    for (i = 0; i < n; ++i) r[i] = a[i];
}""", ()),
    "nl_add_shifted": ("""\
/* r += a * 2^shift (magnitudes; r is sized so that nothing is carried out of it) */
static void nl_add_shifted(uint32_t *r, int n, const uint32_t *a, int an, int shift)
{
    int q = shift / 32, b = shift % 32, i;
    uint64_t carry = 0u;
    for (i = 0; i <= an && q + i < n; ++i) {
        uint32_t cur = i < an ? a[i] : 0u;
        uint32_t prev = (i > 0 && b) ? a[i - 1] : 0u;
        uint32_t w = b ? (uint32_t)((uint32_t)(cur << b) | (prev >> (32 - b))) : cur;
        uint64_t s = (uint64_t)r[q + i] + w + carry;
        r[q + i] = (uint32_t)s;
        carry = s >> 32;
    }
    for (i = q + an + 1; carry && i < n; ++i) {
        uint64_t s = (uint64_t)r[i] + carry;
        r[i] = (uint32_t)s;
        carry = s >> 32;
    }
}""", ()),
    "nl_mul": ("""\
/* r = a * b (magnitudes; r does not overlap a or b) */
static void nl_mul(uint32_t *r, int n, const uint32_t *a, int an, const uint32_t *b, int bn)
{
    int i, j;
    nl_zero(r, n);
    for (i = 0; i < an; ++i) {
        uint64_t carry = 0u;
        if (!a[i]) continue;
        for (j = 0; j < bn && i + j < n; ++j) {
            uint64_t t = (uint64_t)a[i] * b[j] + r[i + j] + carry;
            r[i + j] = (uint32_t)t;
            carry = t >> 32;
        }
        for (j = i + bn; carry && j < n; ++j) {
            uint64_t t = (uint64_t)r[j] + carry;
            r[j] = (uint32_t)t;
            carry = t >> 32;
        }
    }
}""", ("nl_zero",)),
    "nl_cmp": ("""\
static int nl_cmp(const uint32_t *a, const uint32_t *b, int n)
{
    int i;
    for (i = n - 1; i >= 0; --i) if (a[i] != b[i]) return a[i] < b[i] ? -1 : 1;
    return 0;
}""", ()),
    "nl_sub": ("""\
/* r = r - a if (rev == 0) else a - r; the result is not negative */
static void nl_sub(uint32_t *r, const uint32_t *a, int n, int rev)
{
    int i;
    int64_t borrow = 0;
    for (i = 0; i < n; ++i) {
        int64_t t = rev ? (int64_t)a[i] - r[i] - borrow : (int64_t)r[i] - a[i] - borrow;
        borrow = t < 0;
        r[i] = (uint32_t)(t + (borrow ? 4294967296LL : 0));
    }
}""", ()),
    "nl_sadd": ("""\
/* signed r += signed a (sign flags: 1 negative) */
static void nl_sadd(uint32_t *r, int *rs, const uint32_t *a, int as, int n)
{
    if (nl_is_zero(a, n)) return;
    if (nl_is_zero(r, n)) {
        nl_copy(r, a, n);
        *rs = as;
    } else if (*rs == as) {
        nl_add_shifted(r, n, a, n, 0);
    } else if (nl_cmp(r, a, n) >= 0) {
        nl_sub(r, a, n, 0);
    } else {
        nl_sub(r, a, n, 1);
        *rs = as;
    }
}""", ("nl_is_zero", "nl_copy", "nl_add_shifted", "nl_cmp", "nl_sub")),
    "nl_sign": ("""\
static int nl_sign(const uint32_t *a, int s, int n)
{
    return nl_is_zero(a, n) ? 0 : (s ? -1 : 1);
}""", ("nl_is_zero",)),
    "nl_scmp": ("""\
/* the order of two signed values */
static int nl_scmp(const uint32_t *a, int as, const uint32_t *b, int bs, int n)
{
    int sa = nl_sign(a, as, n), sb = nl_sign(b, bs, n), c;
    if (sa != sb) return sa < sb ? -1 : 1;
    if (!sa) return 0;
    c = nl_cmp(a, b, n);
    return sa > 0 ? c : -c;
}""", ("nl_sign", "nl_cmp")),
    "nl_from_double": ("""\
/* r = |x| * 2^1074 (an integer for every finite double), *neg = its sign bit */
static void nl_from_double(uint32_t *r, int n, int *neg, double x)
{
    union { double d; uint64_t u; } pun;
    uint64_t m;
    int e;
    uint32_t w[2];
    pun.d = x;
    *neg = (int)(pun.u >> 63);
    e = (int)((pun.u >> 52) & 0x7ffu);
    m = pun.u & 0xfffffffffffffu;
    if (e == 0) e = 1; else m |= (uint64_t)1 << 52;
    w[0] = (uint32_t)m;
    w[1] = (uint32_t)(m >> 32);
    nl_zero(r, n);
    nl_add_shifted(r, n, w, 2, e - 1);
}""", ("nl_zero", "nl_add_shifted")),
}


def runtime(used: set[str]) -> str:
    """The C text of the runtime routines `used` and everything they call, callees first."""
    order: list[str] = []

    def visit(name: str) -> None:
        if name in order:
            return
        for dep in _RUNTIME[name][1]:
            visit(dep)
        order.append(name)

    for name in sorted(used):
        visit(name)
    return "\n\n".join(_RUNTIME[n][0] for n in order)


def _words(bound: int) -> int:
    return bound.bit_length() // 32 + 2


def _limbs(n: int) -> list[int]:
    out = []
    while n:
        out.append(n & 0xFFFFFFFF)
        n >>= 32
    return out or [0]


class _Val:
    """One node's integer: C array `name` of `words` words, sign flag `sign` (a C expression),
    value * D * 2^F = M with |M| <= bound."""

    def __init__(self, name: str, words: int, sign: str, D: int, F: int, bound: int):
        self.name, self.words, self.sign, self.D, self.F, self.bound = name, words, sign, D, F, bound


class ExactC:
    """Generates `static int NAME(const double *x)`: the exact sign (-1, 0, 1) of a tree's value.

    `mags[p]` bounds |x[p]| for every in-space mode (the range check comes first)."""

    def __init__(self, prefix: str, mags: dict[int, Fraction]):
        self.prefix = prefix
        self.mags = mags
        self.used: set[str] = set()
        self.constants: list[str] = []  # file-level constant arrays

    def function(self, name: str, tree: Node) -> str:
        self._lines: list[str] = []
        self._n = 0
        root = self._node(tree)
        self.used.add("nl_sign")
        body = "\n".join("    " + s for s in self._lines)
        return (
            f"static int {name}(const double *x)\n{{\n{body}\n"
            f"    return nl_sign({root.name}, {root.sign}, {root.words});\n}}"
        )

    # -- nodes ---------------------------------------------------------------------------------
    def _temp(self, words: int) -> tuple[str, str]:
        self._n += 1
        t, s = f"t{self._n}", f"s{self._n}"
        self._lines.append(f"uint32_t {t}[{words}]; int {s} = 0;")
        return t, s

    def _const_array(self, n: int) -> str:
        limbs = _limbs(abs(n))
        name = f"{self.prefix}_k{len(self.constants)}"
        self.constants.append(f"static const uint32_t {name}[{len(limbs)}] = {{{', '.join(f'{w}u' for w in limbs)}}};")
        return name

    def _node(self, node: Node) -> _Val:
        kind = node[0]
        if kind == "const":
            q = Fraction(node[1])
            name = self._const_array(q.numerator)
            return _Val(name, len(_limbs(abs(q.numerator))), "1" if q < 0 else "0", q.denominator, 0, abs(q.numerator))
        if kind == "var":
            bound = math.ceil(self.mags[node[1]]) << _SCALE
            w = _words(bound)
            t, s = self._temp(w)
            self.used.add("nl_from_double")
            self._lines.append(f"nl_from_double({t}, {w}, &{s}, x[{node[1]}]);")
            return _Val(t, w, s, 1, _SCALE, bound)
        if kind == "mul":
            acc = self._node(node[1][0])
            for k in node[1][1:]:
                b = self._node(k)
                w = acc.words + b.words
                t, s = self._temp(w)
                self.used.add("nl_mul")
                self._lines.append(f"nl_mul({t}, {w}, {acc.name}, {acc.words}, {b.name}, {b.words});")
                self._lines.append(f"{s} = {acc.sign} ^ {b.sign};")
                acc = _Val(t, w, s, acc.D * b.D, acc.F + b.F, acc.bound * b.bound)
            return acc
        if kind == "abs":
            v = self._node(node[1])
            return _Val(v.name, v.words, "0", v.D, v.F, v.bound)
        if kind in ("add", "min", "max"):
            return self._combine(kind, [self._node(k) for k in node[1]])
        raise ValueError(f"unknown node {kind!r}")

    def _aligned(self, v: _Val, D: int, F: int) -> tuple[_Val, int]:
        """`v` multiplied by the constant D / v.D (a new temporary if that is not 1), and the shift
        F - v.F still to apply."""
        m = D // v.D
        if m == 1:
            return v, F - v.F
        k = self._const_array(m)
        kw = len(_limbs(m))
        w = v.words + kw
        t, s = self._temp(w)
        self.used.add("nl_mul")
        self._lines.append(f"nl_mul({t}, {w}, {v.name}, {v.words}, {k}, {kw});")
        self._lines.append(f"{s} = {v.sign};")
        return _Val(t, w, s, D, v.F, v.bound * m), F - v.F

    def _combine(self, kind: str, vals: list[_Val]) -> _Val:
        D = 1
        for v in vals:
            D = D * v.D // math.gcd(D, v.D)
        F = max(v.F for v in vals)
        parts = [self._aligned(v, D, F) for v in vals]
        bounds = [a.bound << shift for a, shift in parts]
        bound = sum(bounds) if kind == "add" else max(bounds)
        w = _words(bound)
        acc, acc_s = self._temp(w)
        scratch, scratch_s = self._temp(w)
        self.used |= {"nl_zero", "nl_add_shifted"}
        first = True
        for a, shift in parts:
            self._lines.append(f"nl_zero({scratch}, {w}); nl_add_shifted({scratch}, {w}, {a.name}, {a.words}, {shift}); {scratch_s} = {a.sign};")
            if first and kind != "add":
                self.used.add("nl_copy")
                self._lines.append(f"nl_copy({acc}, {scratch}, {w}); {acc_s} = {scratch_s};")
            elif kind == "add":
                if first:
                    self._lines.append(f"nl_zero({acc}, {w});")
                self.used.add("nl_sadd")
                self._lines.append(f"nl_sadd({acc}, &{acc_s}, {scratch}, {scratch_s}, {w});")
            else:
                self.used |= {"nl_scmp", "nl_copy"}
                better = "<" if kind == "min" else ">"
                self._lines.append(
                    f"if (nl_scmp({scratch}, {scratch_s}, {acc}, {acc_s}, {w}) {better} 0) {{ nl_copy({acc}, {scratch}, {w}); {acc_s} = {scratch_s}; }}"
                )
            first = False
        return _Val(acc, w, acc_s, D, F, bound)
