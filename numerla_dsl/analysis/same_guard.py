"""Rules whose guard is the same formula as an earlier rule's: a rule copied further down, a block
of rules pasted twice, a rule file included in another.

Contract: `earlier_twins(rules)[i]` is the first rule j < i whose `when` is structurally equal to
rule i's (the same IR tree, source spans and texts aside), or None. Equal trees denote the same
set of modes, so rule i is vacuous iff rule j is, and when it is not, rule i never decides: rule j,
earlier, holds wherever rule i does. The ordered pass uses this to answer a copy's vacuity
(SSC103) and shadowing (SSC102) from its first occurrence instead of re-deriving both (on the
shipped crosswalk file repeated 20 times, 975 of 1040 rules are copies).

The trees are compared only within groups of equal source text, so a file without repeated guard
texts costs one dictionary insertion per rule; a text alone is not enough (a family's members
share their text, not their constants).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

from pydantic import BaseModel

from numerla_dsl.ir import Rule

_LOCATION = frozenset({"span", "text"})  # where a node came from, not what it means


def structure(node: object) -> Hashable:
    """A hashable image of an IR value that two values share iff they are equal but for their
    source locations and texts."""
    if isinstance(node, BaseModel):
        return (type(node).__name__, *(structure(v) for k, v in node.__dict__.items() if k not in _LOCATION))
    if isinstance(node, (list, tuple)):
        return tuple(structure(v) for v in node)
    if isinstance(node, dict):
        return tuple(sorted((k, structure(v)) for k, v in node.items()))
    return node


def earlier_twins(rules: Sequence[Rule]) -> list[int | None]:
    """For each rule, the first earlier rule with the same guard (see the module doc), or None."""
    by_text: dict[str | None, list[int]] = {}
    for i, r in enumerate(rules):
        by_text.setdefault(r.when.text, []).append(i)
    twins: list[int | None] = [None] * len(rules)
    for group in by_text.values():
        if len(group) < 2:
            continue
        first: dict[Hashable, int] = {}
        for i in group:
            j = first.setdefault(structure(rules[i].when), i)
            if j != i:
                twins[i] = j
    return twins


__all__ = ["earlier_twins", "structure"]
