"""Expressions over the mode (`ir.Expr = Linear | Poly`): their algebra and every way to evaluate them.

Grammar version 2 allows products of mode variables (`v * v`, `v^2`) and the piecewise-linear
calls `min`, `max`, `abs`. The IR keeps a linear expression a `Linear` (version-1 files lower to
the IR they always did) and writes anything else as a `Poly`: monomials whose factors are real
mode variables or calls. This module is the one place that knows that structure:

* `Term`: the exact polynomial the front end builds while lowering (sum, product, power, call),
  turned into IR by `Term.to_ir()`;
* `exact(e, point)`: the exact rational value at a point (the interpreter, witness replays);
* `py_code` / `np_value`: float64 evaluation (generated single-mode code, vectorised batches),
  with the same operation order, so the two agree bit for bit;
* `float_error(e, mag)`: an a-priori bound on |float value - exact value| for every mode whose
  variables satisfy |x| <= mag[x] (the compiled function re-evaluates exactly inside that band);
* `value_range(e, reals)`: the exact closed hull of the values on a box (interval arithmetic);
* `smt(e, sym)`: SMT-LIB text (nonlinear real arithmetic; calls as `ite`).

The error model (standard floating-point analysis, round to nearest, |delta| <= u = 2^-53): for
a node with exact value v, float value v', |v| <= M and |v' - v| <= E,
  constant c:     M = |c|,  E = u |c| (0 when the float is c);  variable x: M = mag[x], E = 0;
  a * b:          M = Ma Mb,  E = Ma Eb + Mb Ea + Ea Eb + u (Ma + Ea)(Mb + Eb) + tiny;
  a + b:          M = Ma + Mb,  E = Ea + Eb + u (Ma + Ea + Mb + Eb);
  min, max, abs:  M = max Mi,  E = max Ei (they are 1-Lipschitz and exact in float);
`tiny` covers underflow (an absolute error below 2^-1074 per product). The bound is doubled
before use, which absorbs the rounding of its own computation. No library does this for a
symbolic expression with exact fallback, hence the hand-written version.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

from numerla_dsl.ir import Call, Expr, Linear, Monomial, Poly

if TYPE_CHECKING:  # numpy is imported by the vectorised evaluation only: the front end needs none
    import numpy as np

_U = 2.0**-53
_TINY = 2.0**-1000
_HUGE = 1e300  # a magnitude bound above this: no float fast path (products could overflow)
MAX_DEGREE = 8
MAX_TERMS = 256


# ----------------------------------------------------------------------------------------------
# Lowering-time polynomials
# ----------------------------------------------------------------------------------------------


def factor_key(f: "str | Call") -> str:
    """A canonical text for a factor: the variable's name, or the call as it would be written."""
    if isinstance(f, str):
        return f
    return f"{f.fn}(" + ", ".join(text(a) for a in f.args) + ")"


def _sort_key(key: str) -> tuple[bool, str]:
    return ("(" in key, key)


_ZERO = Fraction(0)
_ONE = Fraction(1)
_MINUS_ONE = Fraction(-1)


@dataclass(frozen=True)
class Term:
    """An exact polynomial: monomial (sorted factor keys, with repeats) -> coefficient; the empty
    monomial is the constant. `factors` maps each key to its factor. Immutable: operations build
    new dicts (and may share an operand's `factors`)."""

    coeffs: dict[tuple[str, ...], Fraction] = field(default_factory=dict)
    factors: dict[str, "str | Call"] = field(default_factory=dict)

    @staticmethod
    def number(q: Fraction) -> "Term":
        if type(q) is not Fraction:
            q = Fraction(q)
        return Term({(): q} if q else {}, {})

    @staticmethod
    def var(name: str) -> "Term":
        return Term({(name,): _ONE}, {name: name})

    @staticmethod
    def call(fn: str, args: Sequence["Term"]) -> "Term":
        c = Call.trusted(fn=fn, args=[a.to_poly() for a in args])
        k = factor_key(c)
        return Term({(k,): _ONE}, {k: c})

    @property
    def is_const(self) -> bool:
        coeffs = self.coeffs
        return not coeffs or (len(coeffs) == 1 and () in coeffs)

    @property
    def const(self) -> Fraction:
        return self.coeffs.get((), _ZERO)

    @property
    def degree(self) -> int:
        return max(map(len, self.coeffs), default=0)

    @property
    def is_linear(self) -> bool:
        for m in self.coeffs:
            if len(m) > 1 or (m and "(" in m[0]):
                return False
        return True

    def scaled(self, k: Fraction) -> "Term":
        if k == 1:
            return self
        if k == 0:
            return Term()
        if k == -1:
            return Term({m: -c for m, c in self.coeffs.items()}, self.factors)
        return Term({m: c * k for m, c in self.coeffs.items()}, self.factors)

    def plus(self, other: "Term", sign: int = 1) -> "Term":
        coeffs = dict(self.coeffs)
        get = coeffs.get
        for m, c in other.coeffs.items():
            old = get(m)
            if old is None:
                if c:
                    coeffs[m] = c if sign == 1 else -c
                continue
            total = old + c if sign == 1 else old - c
            if total:
                coeffs[m] = total
            else:
                del coeffs[m]
        if not other.factors:
            factors = self.factors
        elif not self.factors:
            factors = other.factors
        else:
            factors = {**self.factors, **other.factors}
        return Term(coeffs, factors)

    def times(self, other: "Term") -> "Term":
        coeffs: dict[tuple[str, ...], Fraction] = {}
        for m1, c1 in self.coeffs.items():
            for m2, c2 in other.coeffs.items():
                m = tuple(sorted(m1 + m2, key=_sort_key))
                total = coeffs.get(m, _ZERO) + c1 * c2
                if total == 0:
                    coeffs.pop(m, None)
                else:
                    coeffs[m] = total
        return Term(coeffs, {**self.factors, **other.factors})

    def power(self, n: int) -> "Term":
        out = Term.number(_ONE)
        for _ in range(n):
            out = out.times(self)
        return out

    def variables(self) -> set[str]:
        """The real mode variables the polynomial mentions (inside calls too)."""
        out: set[str] = set()
        for k, f in self.factors.items():
            if any(k in m for m in self.coeffs):
                out |= {f} if isinstance(f, str) else set().union(*(variables(a) for a in f.args))
        return out

    def to_poly(self) -> Poly:
        terms = [
            Monomial.trusted(coeff=c, factors=[self.factors[k] for k in m])
            for m, c in sorted(self.coeffs.items(), key=lambda mc: (len(mc[0]), [_sort_key(k) for k in mc[0]]))
            if m
        ]
        return Poly.trusted(terms=terms, const=self.const)

    def minus_ir(self, other: "Term") -> Expr:
        """`self.plus(other, -1).to_ir()` (a comparison's `left - right`), built directly when
        both are linear."""
        if not (self.is_linear and other.is_linear):
            return self.plus(other, -1).to_ir()
        const = _ZERO
        coeffs: dict[str, Fraction] = {}
        for m, c in self.coeffs.items():
            if m:
                coeffs[m[0]] = c
            else:
                const = c
        for m, c in other.coeffs.items():
            if not m:
                const = -c if const is _ZERO else const - c
                continue
            name = m[0]
            old = coeffs.get(name)
            if old is None:
                coeffs[name] = _MINUS_ONE if c is _ONE else -c  # (`x` on the right: one shared -1)
            else:
                total = old - c
                if total:
                    coeffs[name] = total
                else:
                    del coeffs[name]
        if len(coeffs) > 1:
            coeffs = dict(sorted(coeffs.items()))
        return Linear.trusted(coeffs=coeffs, const=const)

    def to_ir(self) -> Expr:
        """A `Linear` when the polynomial is linear (so v1 files keep their IR), else a `Poly`."""
        if self.is_linear:
            coeffs = self.coeffs
            const = coeffs.get((), _ZERO)
            if len(coeffs) == 1 and () in coeffs:
                return Linear.trusted(coeffs={}, const=const)
            return Linear.trusted(coeffs=dict(sorted((m[0], c) for m, c in coeffs.items() if m)), const=const)
        return self.to_poly()


def term_of(e: Expr) -> Term:
    """The lowering-time polynomial of an IR expression (the inverse of `Term.to_ir`)."""
    if isinstance(e, Linear):
        out = Term.number(Fraction(e.const))
        for n, c in e.coeffs.items():
            out = out.plus(Term.var(n).scaled(Fraction(c)))
        return out
    coeffs: dict[tuple[str, ...], Fraction] = {(): Fraction(e.const)} if e.const else {}
    factors: dict[str, "str | Call"] = {}
    for m in e.terms:
        keys = []
        for f in m.factors:
            k = factor_key(f)
            factors[k] = f
            keys.append(k)
        mk = tuple(sorted(keys, key=_sort_key))
        coeffs[mk] = coeffs.get(mk, Fraction(0)) + Fraction(m.coeff)
    return Term({m: c for m, c in coeffs.items() if c != 0}, factors)


# ----------------------------------------------------------------------------------------------
# Structure
# ----------------------------------------------------------------------------------------------


def is_linear(e: Expr) -> bool:
    return isinstance(e, Linear)


def variables(e: Expr) -> set[str]:
    if isinstance(e, Linear):
        return {n for n, c in e.coeffs.items() if c != 0}
    out: set[str] = set()
    for m in e.terms:
        for f in m.factors:
            out |= {f} if isinstance(f, str) else set().union(*(variables(a) for a in f.args))
    return out


def constant_value(e: Expr) -> Fraction | None:
    """The value of an expression that does not depend on the mode, else None."""
    if isinstance(e, Linear):
        return None if any(e.coeffs.values()) else Fraction(e.const)
    return None if e.terms else Fraction(e.const)


def sub(a: Expr, b: Expr) -> Expr:
    """a - b (a `Linear` when both are)."""
    if isinstance(a, Linear) and isinstance(b, Linear):
        names = list(dict.fromkeys([*a.coeffs, *b.coeffs]))
        coeffs = {n: a.coeffs.get(n, Fraction(0)) - b.coeffs.get(n, Fraction(0)) for n in names}
        return Linear(coeffs={n: c for n, c in coeffs.items() if c != 0}, const=a.const - b.const)
    return term_of(a).plus(term_of(b), -1).to_ir()


def plus_variable(e: Expr, name: str, coeff: Fraction, sign: int = 1) -> Expr:
    """coeff * name + sign * e, where `name` is one more variable (a control lifted to a variable)."""
    return term_of(e).scaled(Fraction(sign)).plus(Term.var(name).scaled(coeff)).to_ir()


def text(e: Expr) -> str:
    """A readable, canonical text (for keys and messages)."""
    parts: list[str] = []
    if isinstance(e, Linear):
        items = [(c, [n]) for n, c in e.coeffs.items() if c != 0]
    else:
        items = [(m.coeff, [factor_key(f) for f in m.factors]) for m in e.terms]
    for c, fs in items:
        parts.append(f"{c}*{'*'.join(fs)}")
    if e.const or not parts:
        parts.append(str(e.const))
    return " + ".join(parts)


# ----------------------------------------------------------------------------------------------
# Exact evaluation
# ----------------------------------------------------------------------------------------------


def exact(e: Expr, point: Mapping[str, Fraction]) -> Fraction:
    """The exact value at a point (real variables as Fractions)."""
    if isinstance(e, Linear):
        total = Fraction(e.const)
        for n, c in e.coeffs.items():
            total += c * point[n]
        return total
    total = Fraction(e.const)
    for m in e.terms:
        v = Fraction(m.coeff)
        for f in m.factors:
            v *= point[f] if isinstance(f, str) else _exact_call(f, point)
        total += v
    return total


def _exact_call(c: Call, point: Mapping[str, Fraction]) -> Fraction:
    vals = [exact(a, point) for a in c.args]
    if c.fn == "min":
        return min(vals)
    if c.fn == "max":
        return max(vals)
    return abs(vals[0])


# ----------------------------------------------------------------------------------------------
# Float evaluation (one operation order for both: bit-identical results)
# ----------------------------------------------------------------------------------------------


def _float(q: Fraction) -> float:
    return float(q)


def py_code(e: Expr, var: Callable[[str], str]) -> str:
    """A Python float expression; `var(name)` is the code of a variable (e.g. a local `x3`)."""
    if isinstance(e, Linear):
        e = term_of(e).to_poly()
    parts = []
    for m in e.terms:
        code = repr(_float(Fraction(m.coeff)))
        for f in m.factors:
            code += " * " + (var(f) if isinstance(f, str) else _call_code(f, var))
        parts.append(code)
    parts.append(repr(_float(Fraction(e.const))))
    return "(" + " + ".join(parts) + ")"


def _call_code(c: Call, var: Callable[[str], str]) -> str:
    args = ", ".join(py_code(a, var) for a in c.args)
    return f"{c.fn}({args})"


def np_value(e: Expr, col: Callable[[str], np.ndarray], n: int) -> np.ndarray:
    """The float value for n points at once (`col(name)` is a variable's column), in the order of
    `py_code`."""
    import numpy as np

    if isinstance(e, Linear):
        e = term_of(e).to_poly()
    total: np.ndarray | None = None
    for m in e.terms:
        v = np.full(n, _float(Fraction(m.coeff)))
        for f in m.factors:
            v = v * (col(f) if isinstance(f, str) else _np_call(f, col, n))
        total = v if total is None else total + v
    const = np.full(n, _float(Fraction(e.const)))
    return const if total is None else total + const


def _np_call(c: Call, col: Callable[[str], np.ndarray], n: int) -> np.ndarray:
    import numpy as np

    vals = [np_value(a, col, n) for a in c.args]
    if c.fn == "abs":
        return np.abs(vals[0])
    out = vals[0]
    for v in vals[1:]:
        out = np.minimum(out, v) if c.fn == "min" else np.maximum(out, v)
    return out


def float_error(e: Expr, mag: Mapping[str, float]) -> tuple[float, float] | None:
    """(M, E): |exact value| <= M and |float value - exact value| <= E (already doubled) for every
    point with |x| <= mag[x]; None when the magnitudes are too large for a safe float path."""
    got = _err(e if isinstance(e, Poly) else term_of(e).to_poly(), mag)
    if got is None:
        return None
    m, err = got
    if not (m + err < _HUGE):
        return None
    return m, 2.0 * err + _TINY


def _err_const(q: Fraction) -> tuple[float, float] | None:
    try:
        f = float(q)
    except OverflowError:
        return None
    mag = abs(f) * (1 + 2 * _U)
    return mag, 0.0 if Fraction(f) == q else _U * abs(f) * (1 + 2 * _U)


def _err(e: Poly, mag: Mapping[str, float]) -> tuple[float, float] | None:
    total_m, total_e = 0.0, 0.0
    first = True
    for m in e.terms:
        got = _err_const(Fraction(m.coeff))
        if got is None:
            return None
        pm, pe = got
        for f in m.factors:
            if isinstance(f, str):
                fm, fe = mag[f], 0.0
            else:
                sub_ = [_err(a, mag) for a in f.args]
                if any(s is None for s in sub_):
                    return None
                fm, fe = max(s[0] for s in sub_), max(s[1] for s in sub_)  # type: ignore[index]
            pm, pe = pm * fm, pm * fe + fm * pe + pe * fe + _U * (pm + pe) * (fm + fe) + _TINY
            if not (pm < _HUGE and pe < _HUGE):
                return None
        if first:
            total_m, total_e, first = pm, pe, False
        else:
            total_m, total_e = total_m + pm, total_e + pe + _U * (total_m + total_e + pm + pe)
    got = _err_const(Fraction(e.const))
    if got is None:
        return None
    cm, ce = got
    if first:
        return cm, ce
    return total_m + cm, total_e + ce + _U * (total_m + total_e + cm + ce)


# ----------------------------------------------------------------------------------------------
# Interval arithmetic (exact)
# ----------------------------------------------------------------------------------------------

Range = tuple[Fraction, Fraction]


def value_range(e: Expr, reals: Mapping[str, tuple]) -> Range:
    """The closed hull of the values on a box (`reals[name]` = (lo, lo_strict, hi, hi_strict))."""
    if isinstance(e, Linear):
        lo = hi = Fraction(e.const)
        for n, c in e.coeffs.items():
            a, _, b, _ = reals[n]
            if c >= 0:
                lo, hi = lo + c * a, hi + c * b
            else:
                lo, hi = lo + c * b, hi + c * a
        return lo, hi
    lo = hi = Fraction(e.const)
    for m in e.terms:
        counts: dict[str, int] = {}
        table: dict[str, "str | Call"] = {}
        for f in m.factors:
            k = factor_key(f)
            counts[k] = counts.get(k, 0) + 1
            table[k] = f
        r: Range = (Fraction(m.coeff), Fraction(m.coeff))
        for k, n in counts.items():
            f = table[k]
            base = (reals[f][0], reals[f][2]) if isinstance(f, str) else _call_range(f, reals)
            r = _mul(r, _pow(base, n))
        lo, hi = lo + r[0], hi + r[1]
    return lo, hi


def _mul(a: Range, b: Range) -> Range:
    ps = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
    return min(ps), max(ps)


def _pow(r: Range, n: int) -> Range:
    lo, hi = r
    if n % 2 == 1 or lo >= 0:
        return lo**n, hi**n
    if hi <= 0:
        return hi**n, lo**n
    return Fraction(0), max(lo**n, hi**n)


def _call_range(c: Call, reals: Mapping[str, tuple]) -> Range:
    rs = [value_range(a, reals) for a in c.args]
    if c.fn == "min":
        return min(r[0] for r in rs), min(r[1] for r in rs)
    if c.fn == "max":
        return max(r[0] for r in rs), max(r[1] for r in rs)
    lo, hi = rs[0]
    if lo >= 0:
        return lo, hi
    if hi <= 0:
        return -hi, -lo
    return Fraction(0), max(-lo, hi)


# ----------------------------------------------------------------------------------------------
# SMT-LIB
# ----------------------------------------------------------------------------------------------


def smt(e: Poly, sym: Callable[[str], str], num: Callable[[Fraction], str]) -> str:
    """SMT-LIB text of a `Poly` (a `Linear` has its own, faster translation in `analysis.smt`)."""
    terms: list[str] = []
    for m in e.terms:
        fs = [sym(f) if isinstance(f, str) else _smt_call(f, sym, num) for f in m.factors]
        if m.coeff != 1:
            fs.insert(0, num(Fraction(m.coeff)))
        terms.append(fs[0] if len(fs) == 1 else f"(* {' '.join(fs)})")
    if e.const != 0 or not terms:
        terms.append(num(Fraction(e.const)))
    return terms[0] if len(terms) == 1 else f"(+ {' '.join(terms)})"


def _smt_call(c: Call, sym: Callable[[str], str], num: Callable[[Fraction], str]) -> str:
    args = [smt(a, sym, num) for a in c.args]
    if c.fn == "abs":
        a = args[0]
        return f"(ite (>= {a} 0.0) {a} (- {a}))"
    out = args[0]
    for a in args[1:]:
        cmp = "<=" if c.fn == "min" else ">="
        out = f"(ite ({cmp} {out} {a}) {out} {a})"
    return out


def to_z3(e: Expr, var: Callable[[str], object], q: Callable[[Fraction], object]) -> object:
    """The expression as a Z3 term built through the Python API (`var(name)` a variable's term,
    `q(value)` a rational constant's), for callers that build formulas as objects."""
    import z3

    if isinstance(e, Linear):
        e = term_of(e).to_poly()
    terms = []
    for m in e.terms:
        t = q(Fraction(m.coeff))
        for f in m.factors:
            t = t * (var(f) if isinstance(f, str) else _z3_call(f, var, q))  # type: ignore[operator]
        terms.append(t)
    return z3.Sum(terms + [q(Fraction(e.const))])


def _z3_call(c: Call, var: Callable[[str], object], q: Callable[[Fraction], object]) -> object:
    import z3

    args = [to_z3(a, var, q) for a in c.args]
    if c.fn == "abs":
        return z3.If(args[0] >= 0, args[0], -args[0])  # type: ignore[operator]
    out = args[0]
    for a in args[1:]:
        out = z3.If(out <= a if c.fn == "min" else out >= a, out, a)  # type: ignore[operator]
    return out


def norm(e: Expr) -> Fraction:
    """The sum of |coefficients| (for the solver's interior margins)."""
    if isinstance(e, Linear):
        return sum((abs(c) for c in e.coeffs.values()), Fraction(0)) + abs(e.const)
    return sum((abs(Fraction(m.coeff)) for m in e.terms), Fraction(0)) + abs(Fraction(e.const))


__all__ = [
    "MAX_DEGREE",
    "MAX_TERMS",
    "Term",
    "constant_value",
    "exact",
    "float_error",
    "is_linear",
    "np_value",
    "norm",
    "plus_variable",
    "py_code",
    "smt",
    "sub",
    "term_of",
    "text",
    "to_z3",
    "value_range",
    "variables",
]
