"""Guards: exact float thresholds for rational constants, the linear atoms ("rows"), guards in
negation normal form, and their DNF (see the package doc for the exactness argument).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Sequence


from numerla_dsl import ir as I
from numerla_dsl import nonlinear as NL


_U = 2.0**-53  # unit roundoff of float64
_TINY = 2.0**-1000  # absolute slack for underflow in products


# ----------------------------------------------------------------------------------------------
# Exact comparisons of floats with rationals
# ----------------------------------------------------------------------------------------------


def float_threshold(t: Fraction, op: str) -> tuple[str, float] | bool:
    """(op', f) such that, for every finite float x, `x op t` (exact) equals `x op' f` (float).

    f = float(t) is correctly rounded, so no float lies strictly between f and t; only x == f needs
    the exact comparison of f with t, which is decided here once (on integers: a Fraction comparison
    with a float costs ten times more, and a 1000-rule file has tens of thousands of thresholds).
    A t beyond the float range gives a constant.
    """
    return _threshold(t.numerator, t.denominator, op)


def _threshold(num: int, den: int, op: str) -> tuple[str, float] | bool:
    """`float_threshold` of num / den (den > 0), from the integers."""
    try:
        f = num / den  # correctly rounded, as float(Fraction) is
    except OverflowError:
        return (op in ("<", "<=")) == (num > 0)
    n, d = f.as_integer_ratio()
    a, b = n * den, num * d  # f - t has the sign of a - b
    if op == ">":
        return (">=" if a > b else ">", f)
    if op == ">=":
        return (">=" if a >= b else ">", f)
    if op == "<":
        return ("<=" if a < b else "<", f)
    if op == "<=":
        return ("<=" if a <= b else "<", f)
    raise AssertionError(op)


# ----------------------------------------------------------------------------------------------
# Compilation: atoms ("rows"), guards in negation normal form, DNF
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Row:
    """The atom `sum(coeffs) + const > 0` (strict) or `>= 0`, over real mode positions."""

    coeffs: tuple[tuple[int, Fraction], ...]
    const: Fraction
    strict: bool

    def exact(self, xs: Sequence[float]) -> bool:
        v = self.const + sum(c * Fraction(xs[p]) for p, c in self.coeffs)
        return v > 0 if self.strict else v >= 0


@dataclass(frozen=True)
class _PolyAtom:
    """(v2) The atom `expr > 0` (strict) or `>= 0` for a polynomial / piecewise `expr`: evaluated in
    float with the a-priori error bound `eps` (see `nonlinear`), exactly where |value| <= eps
    (`eps` None: always exactly, the magnitudes are too large for a safe float path)."""

    expr: I.Poly
    strict: bool
    names: tuple[str, ...]  # mode variable names by position (for the exact path)
    eps: float | None

    def exact(self, xs: Sequence[float]) -> bool:
        point = {n: Fraction(x) for n, x in zip(self.names, xs) if n is not None}
        v = NL.exact(self.expr, point)
        return v > 0 if self.strict else v >= 0


_ONE, _MINUS_ONE = Fraction(1), Fraction(-1)
_ORDER_OPS = frozenset(("<", "<=", ">", ">="))

# NNF trees: ("row", id) | ("poly", id) | ("enum", pos, frozenset) | ("const", bool) | ("and", [..]) | ("or", [..])
_Tree = tuple




class _Compiler:
    def __init__(self, ir: I.RulesetIR):
        self.ir = ir
        self.names = [v.name for v in ir.mode]
        self.pos = {v.name: i for i, v in enumerate(ir.mode)}
        self.vars = {v.name: v for v in ir.mode}
        self.rows: list[_Row] = []
        self.row_ids: dict[tuple, int] = {}
        self.polys: list[_PolyAtom] = []
        self.poly_ids: dict[tuple[str, bool], int] = {}
        self.real_names = tuple(v.name if isinstance(v, I.RealVar) else None for v in ir.mode)
        self.real_pos = {v.name: i for i, v in enumerate(ir.mode) if isinstance(v, I.RealVar)}
        # (op, float) of each one-variable row, as `float_threshold` gave it at registration (codegen)
        self.thresholds: dict[int, tuple[str, float]] = {}
        # |x| <= mag[p] for every in-space mode, for the error bounds of multi-variable rows.
        self.mag = [
            float(max(abs(v.lo), abs(v.hi))) * (1 + 4 * _U) if isinstance(v, I.RealVar) else 0.0
            for v in ir.mode
        ]

    # -- linear forms --------------------------------------------------------------------------
    def linear(self, lin: I.Linear, where: str) -> tuple[dict[int, Fraction], Fraction]:
        coeffs: dict[int, Fraction] = {}
        for name, c in lin.coeffs.items():
            var = self.vars.get(name)
            if var is None:
                raise ValueError(f"{where}: unknown mode variable {name!r}")
            if not isinstance(var, I.RealVar):
                raise ValueError(f"{where}: {name!r} is an enumeration, not a real variable")
            if c != 0:
                p = self.pos[name]
                coeffs[p] = coeffs[p] + c if p in coeffs else Fraction(c)
        const = lin.const if type(lin.const) is Fraction else Fraction(lin.const)
        return {p: c for p, c in coeffs.items() if c != 0}, const

    def _one_row(self, p: int, up: bool, const: Fraction, strict: bool) -> _Tree:
        """The row `x_p + const > 0` (`up`) or `-x_p + const > 0` (or >= 0), already canonical."""
        op = (">" if strict else ">=") if up else ("<" if strict else "<=")
        th = float_threshold(-const if up else const, op)
        if isinstance(th, bool):  # beyond the float range: a constant
            return ("const", th)
        key = (((p, 1 if up else -1, 1),), const.numerator, const.denominator, strict)
        rid = self.row_ids.get(key)
        if rid is None:
            rid = self.row_ids[key] = len(self.rows)
            self.rows.append(_Row(((p, _ONE if up else _MINUS_ONE),), const, strict))
            self.thresholds[rid] = th
        return ("row", rid)

    def _one_cmp(self, p: int, c: Fraction, const: Fraction, op: str) -> _Tree:
        """`c x_p + const OP 0` (c != 0, OP an order) as `cmp` gives it, with the row looked up
        before any Fraction is built (most comparisons of a rule file are of this form)."""
        flip = op == "<" or op == "<="
        cn = c.numerator
        k = const if c.denominator == 1 and (cn == 1 or cn == -1) else const / abs(c)
        kn, kd = k.numerator, k.denominator
        rn = -kn if flip else kn  # the row's constant is rn / kd
        up = (cn > 0) != flip
        strict = op == ">" or op == "<"
        key = (((p, 1 if up else -1, 1),), rn, kd, strict)
        rid = self.row_ids.get(key)
        if rid is None:  # `_one_row`, with the threshold from the integers
            th = _threshold(-rn if up else rn, kd, (">" if strict else ">=") if up else ("<" if strict else "<="))
            if isinstance(th, bool):  # beyond the float range: a constant
                return ("const", th)
            rid = self.row_ids[key] = len(self.rows)
            self.rows.append(_Row(((p, _ONE if up else _MINUS_ONE),), -k if flip else k, strict))
            self.thresholds[rid] = th
        return ("row", rid)

    def row(self, coeffs: dict[int, Fraction], const: Fraction, strict: bool) -> _Tree:
        """The atom `coeffs.x + const > 0` (or >= 0), registered once; constant atoms fold."""
        if not coeffs:
            return ("const", const > 0 if strict else const >= 0)
        items = sorted(coeffs.items())
        first = items[0][1]
        if not (first.denominator == 1 and (first.numerator == 1 or first.numerator == -1)):
            scale = abs(first)  # a positive scale keeps the sign: canonical key for sharing
            items = [(p, c / scale) for p, c in items]
            const = const / scale
        items = tuple(items)
        if len(items) == 1:
            up = items[0][1].numerator > 0  # the coefficient is +1 or -1 now
            op = (">" if strict else ">=") if up else ("<" if strict else "<=")
            th = float_threshold(-const if up else const, op)
            if isinstance(th, bool):  # beyond the float range: a constant
                return ("const", th)
        # Keyed on integers: hashing Fractions (a modular inverse each) was a tenth of compiling.
        key = (tuple((p, c.numerator, c.denominator) for p, c in items), const.numerator, const.denominator, strict)
        rid = self.row_ids.get(key)
        if rid is None:
            rid = self.row_ids[key] = len(self.rows)
            self.rows.append(_Row(items, const, strict))
            if len(items) == 1:
                self.thresholds[rid] = th  # type: ignore[assignment]  # (set above: not a bool)
        return ("row", rid)

    def check_poly(self, e: I.Poly, where: str) -> None:
        for n in NL.variables(e):
            var = self.vars.get(n)
            if var is None:
                raise ValueError(f"{where}: unknown mode variable {n!r}")
            if not isinstance(var, I.RealVar):
                raise ValueError(f"{where}: {n!r} is an enumeration, not a real variable")

    def poly_row(self, t: "NL.Term", strict: bool) -> _Tree:
        """The atom `t > 0` (or >= 0) for a non-linear polynomial, registered once."""
        if t.is_linear:  # it cancelled down to a linear form
            lin = t.to_ir()
            coeffs, const = self.linear(lin, "comparison")  # type: ignore[arg-type]
            return self.cmp(coeffs, const, ">" if strict else ">=")
        e = t.to_poly()
        key = (NL.text(e), strict)
        pid = self.poly_ids.get(key)
        if pid is None:
            got = NL.float_error(e, {n: self.mag[i] for i, n in enumerate(self.real_names) if n is not None})
            pid = self.poly_ids[key] = len(self.polys)
            self.polys.append(_PolyAtom(e, strict, self.real_names, None if got is None else got[1]))
        return ("poly", pid)

    def poly_cmp(self, t: "NL.Term", op: str) -> _Tree:
        """`t OP 0` for a polynomial term."""
        neg = t.scaled(_MINUS_ONE)
        if op == ">":
            return self.poly_row(t, True)
        if op == ">=":
            return self.poly_row(t, False)
        if op == "<":
            return self.poly_row(neg, True)
        if op == "<=":
            return self.poly_row(neg, False)
        if op == "==":
            return _and([self.poly_row(t, False), self.poly_row(neg, False)])
        if op == "!=":
            return _or([self.poly_row(t, True), self.poly_row(neg, True)])
        raise ValueError(f"unknown comparison {op!r}")

    def expr_cmp(self, e: I.Expr, op: str, where: str, minus_from: Fraction | None = None) -> _Tree:
        """`e OP 0`, or with `minus_from` v: `v - e OP 0` (a choice against a moving bound)."""
        if isinstance(e, I.Poly):
            self.check_poly(e, where)
            t = NL.term_of(e)
            if minus_from is not None:
                t = NL.Term.number(minus_from).plus(t, -1)
            return self.poly_cmp(t, op)
        coeffs, const = self.linear(e, where)
        if minus_from is not None:
            coeffs, const = {p: -c for p, c in coeffs.items()}, Fraction(minus_from) - const
        return self.cmp(coeffs, const, op)

    def cmp(self, coeffs: dict[int, Fraction], const: Fraction, op: str) -> _Tree:
        if len(coeffs) == 1 and op in _ORDER_OPS:
            # One variable: `c x + const OP 0` as the canonical row `+-x + k > 0` (or >= 0) directly,
            # without the negated copies the general path builds for `<` and `<=`.
            (p, c), = coeffs.items()
            flip = op == "<" or op == "<="
            unit = c.denominator == 1 and (c.numerator == 1 or c.numerator == -1)
            k = const if unit else const / abs(c)
            up = (c.numerator > 0) != flip
            return self._one_row(p, up, -k if flip else k, op == ">" or op == "<")
        if op == ">":
            return self.row(coeffs, const, True)
        if op == ">=":
            return self.row(coeffs, const, False)
        neg = {p: -c for p, c in coeffs.items()}
        if op == "<":
            return self.row(neg, -const, True)
        if op == "<=":
            return self.row(neg, -const, False)
        if op == "==":
            return _and([self.row(coeffs, const, False), self.row(neg, -const, False)])
        if op == "!=":
            return _or([self.row(coeffs, const, True), self.row(neg, -const, True)])
        raise ValueError(f"unknown comparison {op!r}")

    # -- guards --------------------------------------------------------------------------------
    def nnf(self, p: Any, positive: bool = True) -> _Tree:
        t = type(p)
        if t is I.Cmp:  # the common cases first, by exact type (the IR's nodes are not subclassed)
            e, op = p.expr, (p.op if positive else I.NEGATED[p.op])
            if type(e) is I.Linear and len(e.coeffs) == 1 and op in _ORDER_OPS:
                (name, c), = e.coeffs.items()
                pos = self.real_pos.get(name)
                const = e.const
                if pos is not None and c and type(c) is Fraction and type(const) is Fraction:
                    return self._one_cmp(pos, c, const, op)
            return self.expr_cmp(e, op, p.text or "comparison")
        if t is I.And:
            kids = [self.nnf(a, positive) for a in p.args]
            return _and(kids) if positive else _or(kids)
        if isinstance(p, I.Const):
            return ("const", p.value == positive)
        if isinstance(p, I.Cmp):
            return self.expr_cmp(p.expr, p.op if positive else I.NEGATED[p.op], p.text or "comparison")
        if isinstance(p, I.EnumIn):
            var = self.vars.get(p.var)
            if not isinstance(var, I.EnumVar):
                raise ValueError(f"{p.text or 'enum test'}: {p.var!r} is not an enumerated mode variable")
            unknown = [m for m in p.members if m not in var.members]
            if unknown:
                raise ValueError(f"{p.text or 'enum test'}: {unknown[0]!r} is not a member of {p.var!r}")
            idx = frozenset(var.members.index(m) for m in p.members)
            if not positive:
                idx = frozenset(range(len(var.members))) - idx
            if not idx:
                return ("const", False)
            if len(idx) == len(var.members):
                return ("const", True)
            return ("enum", self.pos[p.var], idx)
        if isinstance(p, I.And):
            kids = [self.nnf(a, positive) for a in p.args]
            return _and(kids) if positive else _or(kids)
        if isinstance(p, I.Or):
            kids = [self.nnf(a, positive) for a in p.args]
            return _or(kids) if positive else _and(kids)
        if isinstance(p, I.Not):
            return self.nnf(p.arg, not positive)
        if isinstance(p, (I.CtlCmp, I.CtlIn)):
            raise ValueError(f"{p.text or 'a control test'}: actions and params may not appear in a `when`")
        raise ValueError(f"unknown predicate node {type(p).__name__}")


def _and(kids: list[_Tree]) -> _Tree:
    out: list[_Tree] = []
    for k in kids:
        if k[0] == "const":
            if not k[1]:
                return ("const", False)
            continue
        out.extend(k[1] if k[0] == "and" else [k])
    if not out:
        return ("const", True)
    return out[0] if len(out) == 1 else ("and", out)


def _or(kids: list[_Tree]) -> _Tree:
    out: list[_Tree] = []
    for k in kids:
        if k[0] == "const":
            if k[1]:
                return ("const", True)
            continue
        out.extend(k[1] if k[0] == "or" else [k])
    if not out:
        return ("const", False)
    return out[0] if len(out) == 1 else ("or", out)


_DNF_LIMIT = 512  # conjuncts per guard; beyond this the batch path evaluates the tree instead


def _dnf(tree: _Tree, lit: dict[tuple, int]) -> list[frozenset[int]] | None:
    """The guard as a list of conjunctions of literal ids (None when it would exceed _DNF_LIMIT)."""
    kind = tree[0]
    if kind == "const":
        return [frozenset()] if tree[1] else []
    if kind in ("row", "enum", "poly"):
        return [frozenset([lit[_lit_key(tree)]])]
    parts = [_dnf(k, lit) for k in tree[1]]
    if any(p is None for p in parts):
        return None
    if kind == "or":
        out = list(dict.fromkeys(c for p in parts for c in p))
        return out if len(out) <= _DNF_LIMIT else None
    acc: list[frozenset[int]] = [frozenset()]
    for p in parts:
        acc = list(dict.fromkeys(a | c for a in acc for c in p))
        if len(acc) > _DNF_LIMIT:
            return None
    return acc


def _lit_key(tree: _Tree) -> tuple:
    return (tree[0], tree[1]) if tree[0] in ("row", "poly") else ("enum", tree[1], tree[2])


def _walk_literals(tree: _Tree, out: dict[tuple, int]) -> None:
    if tree[0] in ("row", "enum", "poly"):
        out.setdefault(_lit_key(tree), len(out))
    elif tree[0] in ("and", "or"):
        for k in tree[1]:
            _walk_literals(k, out)
