"""SSC102: a shadowed rule.

Contract: `space and assumes and when_i and not when_j (every earlier rule j that can decide)` is
unsat iff rule i is shadowed (it never decides: earlier rules catch every mode it matches).
Each `not when_j` is an assumption literal, so the unsat core, shrunk by deletion, names a *minimal*
set of earlier rules that together catch rule i. Only earlier rules whose boxes meet rule i's box are
in the query (the others cannot hold where rule i does). Prefilters: rule i deciding at a sample
point or at a random point of its box (`Pass.probe`) disproves shadowing without the solver; an
earlier rule whose guard is exactly its box (one-variable bounds and enumeration tests) and whose box
contains rule i's proves it, and so does an earlier rule whose guard rule i's implies
(`implication`, syntactic and exact: a rule repeated further down); that one rule is a minimal
catching set (rule i is not vacuous). A rule with the same guard as an earlier one
(`same_guard`) is caught by that rule, or, if that one is shadowed, by the rules that catch it.
Then the exact box cover (`box_cover`): if the boxes of the earlier rules whose guards are exactly
their boxes cover rule i's box, a deletion-minimal set of them catches rule i; a cell outside all
of them where rule i decides (checked exactly) disproves it. Last before the solver: a point of
rule i's box outside every earlier overlapping rule's box (`uncovered`, a box difference on float
hulls), where rule i is then checked to decide exactly; it finds the slivers random points miss in
dense files.
The query's prefix grows lazily (`Session.grow`): an earlier rule's literal and formula enter it
only once a model is a mode where that rule holds, so it holds the rules that catch rule i's
modes, not all the hundreds a dense file overlaps; unsat on part of the prefix is unsat on all of
it, and the core names rules of that part.
Called only for a rule that is not vacuous.
"""

from __future__ import annotations

import itertools
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from numerla_dsl.analysis.reporting import diagnostic
from numerla_dsl.diagnostics import Code, Diagnostic

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC102`).
CODE = Code(
    "SSC102",
    "warning",
    "shadowed rule",
    """
What it finds: a rule that never decides, because for every mode it matches an earlier rule
matches too. The message names a minimal set of earlier rules that together catch it (from an
unsat core, shrunk so that no named rule can be left out); it may be one rule or several.

Why it matters: the rule is dead code: its allowed set is never applied, which usually means the
rules are in the wrong order (a general rule above a specific one) or the rule duplicates another.

Example:
    rule left:   when x <= 5 allow *
    rule right:  when x >= 5 allow throttle <= 0
    rule middle: when 4 <= x <= 6 allow throttle == -1.0   # SSC102: `left` and `right` catch it

Fix: move the rule above the rules that catch it (specific before general), narrow those rules,
or delete it if it is redundant.
""",
)


def check(p: "Pass", i: int) -> list[Diagnostic] | None:
    rule = p.ir.rules[i]
    twin = p.twins[i]
    if twin is not None:  # an earlier rule with the same guard (`same_guard`), and rule i is not vacuous
        p.session.stats.decided_by_bounds += 1
        return _report(p, i, p.catchers.get(twin, [twin]))
    prefix = p.prefix(i)
    if not prefix:
        p.session.stats.decided_by_bounds += 1
        return None  # nothing earlier overlaps: it decides wherever it holds
    if p.sample is not None and p.sample.decides_somewhere(i):  # it decides at a sample point
        p.session.stats.decided_by_bounds += 1
        return None
    # Where every earlier rule in question is an exact box, the box cover below decides what the
    # one-rule tests would (a containing box is its first and only piece); they are skipped there.
    boxes_only = p.reduce_prefix and all(p.exact[j] for j in prefix) and p.grid is not None
    j = None if boxes_only else p.container(i, prefix)
    if j is not None:  # one earlier rule holds on all of rule i's box: it alone catches rule i
        p.session.stats.decided_by_bounds += 1
        return _report(p, i, [j])
    j = None if boxes_only else p.implied(i, prefix)
    if j is not None:  # rule i's guard implies an earlier rule's (`implication`): that one catches it
        p.session.stats.decided_by_bounds += 1
        return _report(p, i, [j])
    if p.reduce_prefix:
        found = _box_cover(p, i, prefix)
        if found is True:
            p.session.stats.decided_by_bounds += 1
            return None
        if found:
            p.session.stats.decided_by_bounds += 1
            return _report(p, i, found)
    if p.probe(i) == "decides":  # it decides at a random point of its box
        p.session.stats.decided_by_bounds += 1
        return None
    if p.reduce_prefix and _decides_outside(p, i, prefix):  # at a point outside every earlier box
        p.session.stats.decided_by_bounds += 1
        return None
    what = f"whether rule `{rule.name}` ever decides"
    if p.session.time_left() <= 0:
        p.session.check(check="SSC102", what=what, rule=rule.name, span=rule.span)  # records the time-out
        return None
    guarded = _Guarded(p, i)
    with p.session.scope([p.when_text(i)]):
        # The prefix grows lazily (`Session.grow`); the reference pass asks it whole at once.
        out, added = p.session.grow(guarded, Fraction(0), [] if p.reduce_prefix else prefix,
                                    assumptions=lambda added: [p.fails_literal(j) for j in added],
                                    check="SSC102", what=what, rule=rule.name, span=rule.span)
        if out.status != "unsat":
            return None
        lits = [p.fails_literal(j) for j in added]
        core = out.core
        if len(core) > 1:  # one literal is already minimal: without it, rule i holds (not vacuous)
            core = p.session.minimal_core([], core, check="SSC102", what=what, rule=rule.name, span=rule.span)
    ids = {b.get_id() for b in core}
    return _report(p, i, [j for j, b in zip(added, lits) if b.get_id() in ids])


def _decides_outside(p: "Pass", i: int, prefix: list[int], tries: int = 8) -> bool:
    """Rule i decides at a point of its box outside the boxes of its prefix (`uncovered.pieces`),
    checked exactly there: the assumptions and rule i's guard hold, and no rule of the prefix does."""
    from numerla_dsl.analysis.uncovered import pieces
    from numerla_dsl.interpreter import holds
    from numerla_dsl.ir import EnumVar

    idx = np.asarray(prefix, dtype=np.int64)
    reals = [v.name for v in p.ir.mode if not isinstance(v, EnumVar)]
    enums = [v for v in p.ir.mode if isinstance(v, EnumVar)]
    when = p.ir.rules[i].when
    for lo, hi, en in itertools.islice(pieces(p._lo[i], p._hi[i], p._enum[i], p._lo[idx], p._hi[idx], p._enum[idx]), tries):
        point: dict = {n: Fraction((float(a) + float(b)) / 2) for n, a, b in zip(reals, lo, hi)}
        options = [[m for k, m in enumerate(v.members) if (int(mask) >> k) & 1 or len(v.members) > 62][:4]
                   for v, mask in zip(enums, en)]
        for members in itertools.product(*options):
            point.update({v.name: m for v, m in zip(enums, members)})
            if (holds(when, point) and all(holds(a.pred, point) for a in p.ir.assumes)
                    and p.holding_at(point, prefix) == []):
                return True
    return False


def _box_cover(p: "Pass", i: int, prefix: list[int]) -> list[int] | bool | None:
    """The earlier rules whose guards are exactly their boxes, if those boxes cover rule i's
    (`box_cover`, exact): a minimal set of them catches rule i. True: a point of rule i's box
    outside all of them where rule i decides (checked exactly, against the whole prefix). None:
    neither (the solver is asked)."""
    from numerla_dsl.analysis.box_cover import Covered
    from numerla_dsl.interpreter import holds

    exact = [j for j in prefix if p.exact[j]]
    if not exact:  # (before the grid: a file without exact-box rules never builds it)
        return None
    grid = p.grid
    if grid is None:
        return None
    out = grid.cover(i, exact)
    if isinstance(out, Covered):
        return grid.minimal(i, out.used)
    if out is None:
        return None
    point = grid.point(out)
    decides = (holds(p.ir.rules[i].when, point) and all(holds(a.pred, point) for a in p.ir.assumes)
               and p.holding_at(point, prefix) == [])
    return True if decides else None


class _Guarded:
    """Rule i's prefix for `Session.grow`, each `not when_j` guarded by its literal (the core names
    the catching rules): in a dense file (random, 3000 rules) a rule meets 100-500 earlier ones,
    and a handful catch it."""

    def __init__(self, p: "Pass", i: int):
        self.p = p
        self.region = p.region(i)
        self.prefix = self.region.prefix

    def negation(self, j: int, margin: Fraction) -> str:
        return f"(=> |fails!{j}| {self.p.when_text(j, False)})"

    def holding(self, model, candidates: list[int]) -> list[int] | None:
        return self.region.holding(model, candidates)


def _report(p: "Pass", i: int, catchers: list[int]) -> list[Diagnostic]:
    rule = p.ir.rules[i]
    p.status[i] = "shadowed"
    p.catchers[i] = catchers
    names = ", ".join(f"`{p.ir.rules[j].name}`" for j in catchers)
    notes = [
        f"rule `{p.ir.rules[j].name}` at line {p.ir.rules[j].span.line}"
        for j in catchers
        if p.ir.rules[j].span is not None
    ]
    verb = "catches" if len(catchers) == 1 else "together catch"
    return [
        diagnostic(
            CODE,
            f"rule `{rule.name}` is shadowed: earlier rule{'s' if len(catchers) > 1 else ''} {names} {verb} "
            "every mode it matches, so it never decides",
            rule.span,
            path=p.path,
            rule=rule.name,
            notes=notes,
        )
    ]
