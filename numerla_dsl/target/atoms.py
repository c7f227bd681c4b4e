"""The atoms of a compiled rule file as expression trees, the one input every target's exact
evaluation works from.

A row of `Ruleset.lowered()` is `value(x) > 0` (or `>= 0`); `row_tree` gives `value` as a tree:

    ("const", Fraction) | ("var", column) | ("add", [node, ...]) | ("mul", [node, ...])
    | ("min", [node, ...]) | ("max", [node, ...]) | ("abs", node)
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

Node = tuple


def row_tree(row: Any) -> Node:
    """The value of a compiled row as a tree (a linear row: a sum of `c * x[p]` and a constant)."""
    terms: list[Node] = []
    for p, c in row.coeffs:
        c = Fraction(c)
        terms.append(("var", p) if c == 1 else ("mul", [("const", c), ("var", p)]))
    if row.const != 0 or not terms:
        terms.append(("const", Fraction(row.const)))
    return terms[0] if len(terms) == 1 else ("add", terms)


def columns(node: Node) -> set[int]:
    """The mode columns a tree reads."""
    kind = node[0]
    if kind == "var":
        return {node[1]}
    if kind == "const":
        return set()
    if kind == "abs":
        return columns(node[1])
    return set().union(*(columns(k) for k in node[1]))


def poly_tree(expr: Any, pos: dict[str, int]) -> Node:
    """(v2) The tree of an `ir.Poly`: monomials `coeff * f1 * f2 ...` (a factor is a variable or a
    `min` / `max` / `abs` call of polynomials) plus the constant."""
    terms: list[Node] = []
    for m in expr.terms:
        factors = [("const", Fraction(m.coeff))]
        factors += [("var", pos[f]) if isinstance(f, str) else _call_tree(f, pos) for f in m.factors]
        terms.append(("mul", factors))
    terms.append(("const", Fraction(expr.const)))
    return ("add", terms)


def _call_tree(call: Any, pos: dict[str, int]) -> Node:
    args = [poly_tree(a, pos) for a in call.args]
    return ("abs", args[0]) if call.fn == "abs" else (call.fn, args)


def c_float(expr: Any, var: Any, const: Any) -> str:
    """A C double expression for an `ir.Poly` in the operation order of `nonlinear.py_code` (products
    left to right from the coefficient, then the sum left to right, then the constant); `var(name)`
    and `const(float)` give the C text of a variable and a constant. Calls use `nl_min` / `nl_max`
    / `nl_abs`."""
    parts = []
    for m in expr.terms:
        code = const(float(Fraction(m.coeff)))
        for f in m.factors:
            if isinstance(f, str):
                code = f"({code} * {var(f)})"
            else:
                args = [c_float(a, var, const) for a in f.args]
                call = f"nl_abs({args[0]})" if f.fn == "abs" else args[0]
                for a in args[1:]:
                    call = f"nl_{f.fn}({call}, {a})"
                code = f"({code} * {call})"
        parts.append(code)
    parts.append(const(float(Fraction(expr.const))))
    out = parts[0]
    for p in parts[1:]:
        out = f"({out} + {p})"
    return out
