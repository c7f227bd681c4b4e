"""Cells of the new partition: the old partitions, integrated with the new mode.

A single allowed set over the whole new partition must be safe in its most demanding state, so it
ends up as the fallback (a runner in the lane wants the brake; a car that can no longer stop wants
to push through). The paper's SSCA names the way out: "integrating the new mode with an existing
earlier mode (solving SSCAP with g_i)". So the new partition is cut by the *old* judgments: cell k
is `chi_{n+1} and chi_i` for the k-th visited old rule i (in the old order, so first-match
semantics makes it `chi_{n+1} and chi_i and not` the cells before it), and each cell solves its
own SSCAP. The cells come from the rule file's author, not from the data, so no confidence is
spent on choosing them; a final cell, `chi_{n+1}` alone, takes the modes no visited rule matches.

A sample belongs to the cell of the first old rule that holds at it, with the old rules
evaluated in the *widened* mode space (the old judgments applied to the new values). Every old rule
whose condition meets the guard is a cell, visited or not: an old rule's judgment holds only where
the rules before it do not, so dropping an unvisited one (say `brake_2`, a car that can still
stop) would hand its states to a later cell whose judgment was never meant for them (say
`walking_committed`, a car that can no longer stop: push through). A cell with fewer than
`min_samples` samples keeps the fallback (the pipeline runs no SSCAP there).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from runtime.synthesis.ssca.guard import Guard

if TYPE_CHECKING:
    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.ir import RulesetIR


@dataclass(frozen=True)
class Cell:
    old_rule: str | None  # None: the final cell (the guard alone)
    old_when: str | None  # that rule's `when`, as written in the old file
    samples: int  # novel samples in the cell


class Cells:
    """The cells of one guard, and fast first-match membership (a compiled ruleset of the visited
    old rules only)."""

    def __init__(self, guard: Guard, cells: list[Cell], index: "Ruleset | None") -> None:
        self.guard = guard
        self.cells = cells
        self._index = index

    def __len__(self) -> int:
        return len(self.cells)

    def cell_of(self, mode: Mapping[str, Any]) -> int | None:
        """The cell that decides `mode`, or None outside the guard."""
        if not self.guard.contains(mode):
            return None
        if self._index is None:
            return len(self.cells) - 1
        d = self._index.decide(mode)
        return d.index if d.source == "rule" and d.index is not None else len(self.cells) - 1

    def old_decision(self, mode: Mapping[str, Any]) -> Any:
        """The visited old rules' decision at `mode` (None without cells of old rules): the old
        judgment a cell integrates with, e.g. for its old allowed set."""
        return None if self._index is None else self._index.decide(mode)

    def contains(self, k: int, mode: Mapping[str, Any]) -> bool:
        return self.cell_of(mode) == k

    def when_source(self, k: int) -> str:
        g = self.guard.to_source()
        when = self.cells[k].old_when
        return g if when is None else f"{g} and ({when})"


def cells_from_old_rules(
    guard: Guard, widened_old: "RulesetIR", modes: Sequence[Mapping[str, Any]], *, min_samples: int = 1
) -> Cells:
    """The visited old rules' cells (in the old order), then the final cell."""
    from numerla_dsl.compiled import Ruleset

    full = Ruleset.from_ir(widened_old)
    counts: dict[int, int] = {}
    inside = [m for m in modes if guard.contains(m)]
    for m in inside:
        d = full.decide(m)
        if d.source == "rule" and d.index is not None:
            counts[d.index] = counts.get(d.index, 0) + 1
    from runtime.synthesis.ssca.regions import satisfiable

    visited = [
        i for i, r in enumerate(widened_old.rules)
        if r.when.text and (counts.get(i, 0) >= min_samples or satisfiable(widened_old, guard.to_pred(), r.when) is not False)
    ]  # fmt: skip
    if not any(counts.get(i, 0) >= min_samples for i in visited):
        return Cells(guard, [Cell(None, None, len(inside))], None)
    sub = widened_old.model_copy(update={"rules": [widened_old.rules[i] for i in visited], "otherwise": None})
    index = Ruleset.from_ir(sub)
    cells = [Cell(widened_old.rules[i].name, widened_old.rules[i].when.text, 0) for i in visited]
    cells.append(Cell(None, None, 0))
    out = Cells(guard, cells, index)
    tally = [0] * len(cells)
    for m in inside:
        k = out.cell_of(m)
        if k is not None:
            tally[k] += 1
    out.cells = [Cell(c.old_rule, c.old_when, n) for c, n in zip(cells, tally)]
    return out
