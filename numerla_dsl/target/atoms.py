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
