"""SSC110: the first-match trap (v2): an earlier rule decides where a later rule also holds, and
allows none of what the later rule allows there.

Moving a rule above an emergency-braking rule silently drops the braking: first match gives the
earlier rule's set, and SSC102 (full shadowing) stays quiet while the later rule still decides
elsewhere. This check makes it visible; a restriction that no order may drop is a `forbid`.

Contract, for rules i < j: `space and assumes and (i decides) and when_j and (i's set is not
empty) and (j's set is not empty) and (the intersection of the two sets is empty)` is unsat iff no
mode exists where j holds, i decides, and every action i allows is one j rules out. (Sets are
products over the controls, so the intersection is empty iff one control's is: the quantifier-free
predicate of `empty_predicate.empty_pred` on both sets' constraints.) A model gives the mode and an
action i allows. Each later rule is reported once (its first trapping rule), and the instances of
a rule family trapped by the same declaration once. Only the earlier rules that may decide and
whose boxes meet rule j's are queried (`Pass.overlapping_live`), and a pair is sat without the
solver when a sample point, or a random point of the two boxes, shows the trap with certainty
(most traps: 244 of 246 on the 1000-rule `random` bench file). Limitation: only pairs of rules whose
allowed sets do not move with the mode (and files without `forbid`) are checked, so the query is
the overlap alone (two fixed sets that share an action need none); a set with a moving bound is
not checked for the trap. An `unknown` or the time limit is SSC107, never a pass. Runs in the
ordered pass.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from numerla_dsl.analysis.empty_predicate import empty_pred
from numerla_dsl.analysis.reporting import action_text, diagnostic, mode_text, replay_note
from numerla_dsl.analysis.session import MARGINS
from numerla_dsl.analysis.witness import counterexample
from numerla_dsl.diagnostics import Code, Diagnostic
from numerla_dsl.ir import AllowSet, RulesetIR

if TYPE_CHECKING:
    from numerla_dsl.analysis.ordered_pass import Pass

# The code this check reports and its doc (`numerla lint --explain SSC110`).
CODE = Code(
    "SSC110",
    "warning",
    "first-match trap: an earlier rule drops a later rule's restriction",
    """
What it finds: (v2) a rule that holds at a mode where an earlier rule decides (first match) and
allows none of what the later rule allows there; the counterexample gives the mode and an action
the earlier rule allows. Instances of one rule family trapped by the same rule are one warning.

Why it matters: moving a rule above an emergency-braking rule silently drops the braking where
both hold; SSC102 only reports a rule that never decides at all.

Example:
    rule cruise: when v < 30 allow throttle >= 0
    rule emergency: when gap < 5 allow throttle == -1.0     # SSC110: cruise decides first

Fix: if the later rule must always apply, move it above, or write its restriction as a `forbid`
(`forbid emergency: throttle > -1.0 when gap < 5`), which no rule order can drop. If the earlier
rule is meant to win there (a deliberate override), the warning documents it.
""",
)


def check_rule(p: "Pass", j: int) -> list[Diagnostic]:
    """SSC110 for rule j (it decides somewhere) against the earlier live rules whose boxes meet its."""
    ir = p.ir
    rj = ir.rules[j]
    if p.trap_sets is None:
        p.trap_sets = _SetTable(_fixed_sets(ir, p.session.time_left))
    table = p.trap_sets
    sc = p.compiler
    if table.sets[j] is None:
        return []  # a set that moves with the mode: not checked (see the module doc)
    # Moving sets (not checked) and fixed sets that share an action with j's (no trap) are dropped
    # at once: each distinct set has an id, and the disjoint pairs of ids form a small table.
    earlier = p.overlapping_live(j)
    candidates = earlier[table.disjoint_from(j, earlier)].tolist()
    # The reference pass (`reduce_prefix=False`) asks the solver every query.
    sampled = _sampled_traps(p, j, candidates) if p.reduce_prefix else None
    for i in candidates:
        ri = ir.rules[i]
        # A point where rule i certainly decides and rule j certainly holds is a model of the query
        # below (the sets are fixed and disjoint): it is sat, with a replayed witness, no solver.
        cex = _sampled_witness(p, i, j, sampled.get(i)) if sampled is not None else None
        replayed = cex is not None
        added: list[int] | None = None  # the prefix rules the lazily grown exact query needed
        if cex is None:
            both = AllowSet.model_construct(constraints=[*ri.allow.constraints, *rj.allow.constraints])
            rest = [p.when_text(j), sc.pred(empty_pred(ir, ri.allow), False),  # (with "rule i decides")
                    sc.pred(empty_pred(ir, rj.allow), False), sc.pred(empty_pred(ir, both)), sc.allows(ri.allow)]
            where = dict(check="SSC110", what=f"whether rule `{ri.name}` drops rule `{rj.name}`'s restriction",
                         rule=rj.name, span=rj.span)
            if p.reduce_prefix and p.session.time_left() > 0:  # rule i's prefix grown lazily (`Session.grow`)
                region = p.region(i).plus(lambda m, rest=rest: rest)
                with p.session.scope(region.base(Fraction(0))):
                    out, added = p.session.grow(region, Fraction(0), [], **where)
            else:
                out = p.session.query([*p.decides(i), *rest], want_model=True, **where)
            if out.status != "sat":
                if out.status == "unknown":
                    return []  # recorded as inconclusive (SSC107)
                continue
        key = (rj.span.line if rj.span else j, ri.span.line if ri.span else i)
        if key in p.traps:  # another instance of the same family, trapped by the same declaration
            first, names = p.traps[key]
            names.append(rj.name)
            n = len(names)
            note = f"so are {n} more instance(s) of this family: {', '.join(names[:3])}" + (", ..." if n > 3 else "")
            first.notes[:] = [x for x in first.notes if not x.startswith("so are ")] + [note]
            return []
        controls = [c.name for c in ir.controls]
        if cex is None:
            cex = counterexample(sc.mode_of(out.model), sc.action_of(out.model, controls))
            replayed = _replays(p, i, j, cex)
        for margin in MARGINS if not replayed else ():  # an interior witness, whose floats show it
            interior = dict(check="SSC110", what=f"an interior witness for rule `{rj.name}`", rule=rj.name, span=rj.span)
            if added is not None:  # grown lazily too, from the rules the exact query needed
                strong = p.region(i).plus(lambda m, rest=rest: [p.when_text(j, True, m), *rest[1:]])
                with p.session.scope(strong.base(margin)):
                    again, _ = p.session.grow(strong, margin, added, **interior)
            else:
                again = p.session.query([*p.decides_region(i, margin), p.when_text(j, True, margin), *rest[1:]],
                                        want_model=True, **interior)
            if again.status == "sat":
                c2 = counterexample(sc.mode_of(again.model), sc.action_of(again.model, controls))
                if _replays(p, i, j, c2):
                    cex, replayed = c2, True
                    break
        d = diagnostic(
            CODE,
            f"rule `{rj.name}` holds at mode {mode_text(cex)}, but the earlier rule `{ri.name}` decides there "
            f"and allows {action_text(cex)}, none of what `{rj.name}` allows: first match drops its restriction",
            rj.span, path=p.path, rule=rj.name, counterexample=cex,
            notes=[f"rule `{ri.name}` is at line {ri.span.line if ri.span else '?'}",
                   f"if `{rj.name}` must always apply, move it above `{ri.name}` or write its restriction as a `forbid`",
                   *replay_note(replayed, None)],
        )
        p.traps[key] = (d, [])
        return [d]
    return []


def _sampled_traps(p: "Pass", j: int, candidates: list[int]) -> dict[int, int]:
    """Candidate i -> a sample point where rule i certainly decides and rule j certainly holds."""
    s = p.sample
    if s is None or not candidates:
        return {}
    rows = s.rows_of_any(np.asarray(candidates, dtype=np.int64))
    if not rows.size:
        return {}
    rows = rows[s.certainly_holds(p.ir.rules[j].when, rows, p.members, p.atoms)]
    out: dict[int, int] = {}
    for m in rows.tolist():
        out.setdefault(int(s.decider[m]), m)
    return out


def _sampled_witness(p: "Pass", i: int, j: int, m: int | None):
    """A counterexample at sample point m, or else at a random point of the two rules' boxes where
    rule i certainly decides and rule j certainly holds (`Pass.search`), with an action rule i
    allows (its fixed set), if its replay shows the trap; else None (the solver is asked)."""
    if m is not None:
        point = p.sample.point(m, p.members)
    else:
        point = p.search(i, [p.ir.rules[j].when], p.boxes[i].intersect(p.boxes[j]))
        if point is None:
            return None
    action = {}
    for c in p.ir.controls:
        allowed = p.trap_sets.sets[i].get(c.name)
        if allowed is None:
            return None
        if isinstance(allowed, tuple):  # an interval control: (lo, hi, (lo_open, hi_open))
            lo, hi, (lo_open, hi_open) = allowed
            action[c.name] = lo if not lo_open else hi if not hi_open else (lo + hi) / 2
        else:
            action[c.name] = c.choices[int(np.flatnonzero(allowed)[0])]
    cex = counterexample(point, action)
    return cex if _replays(p, i, j, cex) else None


def _replays(p: "Pass", i: int, j: int, cex) -> bool:
    """At the float witness the compiled function decides by rule i and allows the action, and
    rule j holds there (its set, fixed, shares nothing with i's: checked before the query)."""
    from numerla_dsl.interpreter import holds
    from numerla_dsl.analysis.witness import action_allowed, decide, decided_by

    ruleset = p.compiled()
    try:
        decision = decide(ruleset, cex, i)  # (None: no rule up to i decides, the rest not compiled)
    except ValueError:
        return False
    if decision is None:
        return False
    point = {k: (v if isinstance(v, str) else Fraction(v)) for k, v in cex.mode.items()}
    return decided_by(decision, i) and action_allowed(ruleset, decision, cex.action or {}) and holds(p.ir.rules[j].when, point)


def _fixed_sets(ir: RulesetIR, time_left) -> list[dict | None]:
    """Each rule's allowed set where it does not move with the mode (per control: the allowed
    choices, or the interval with its exact ends and open flags), else None; all None where forbids
    apply (they make every set depend on the mode), and None for the rules not reached before the
    time-out (`time_left() <= 0`; the pass then reports them inconclusive).

    From the compiled function's allowed-set plans alone (what "does not move" means there): the
    whole compiled function (guards and generated code) cost 5 s for 10,000 rules, and only a
    witness replay needs it."""
    if ir.forbids:
        return [None] * len(ir.rules)
    from numerla_dsl.compiled.guards import _Compiler
    from numerla_dsl.compiled.plans import _plan_allow

    from numerla_dsl.analysis.empty_predicate import allow_key

    comp = _Compiler(ir)
    out: list[dict | None] = []
    known: dict[tuple, dict | None] = {}  # one plan per distinct set (rules share a few: slabs, 10,000 rules: 1 s)
    for k, r in enumerate(ir.rules):
        if k % 64 == 0 and time_left() <= 0:
            out += [None] * (len(ir.rules) - k)
            break
        key = allow_key(r.allow)
        if key not in known:
            known[key] = _fixed(_plan_allow(comp, r.allow, f"rule {r.name!r}"))
        out.append(known[key])
    return out


def _fixed(plan) -> dict | None:
    """A plan's fixed set (see `_fixed_sets`), or None."""
    if not plan.is_static or any(not d.static.any() for d in plan.discrete.values()) or any(
            iv.static_empty for iv in plan.intervals.values()):
        return None  # moving, or empty (SSC104's business)
    return {**{n: d.static for n, d in plan.discrete.items()},
            **{n: (iv.lo, iv.hi, (iv.lo_open, iv.hi_open)) for n, iv in plan.intervals.items()}}


class _SetTable:
    """The rules' fixed sets with an id per distinct set, and which pairs of ids are disjoint."""

    def __init__(self, sets: list[dict | None]):
        self.sets = sets
        self.distinct: list[dict] = []
        self._parts: list[list[tuple]] = []  # per distinct set: its controls' sets as `_parts` gives them
        keys: dict[str, int] = {}
        ids = []
        for s in sets:
            if s is None:
                ids.append(-1)
                continue
            key = repr(sorted((k, v.tolist() if isinstance(v, np.ndarray) else v) for k, v in s.items()))
            if key not in keys:
                keys[key] = len(self.distinct)
                self.distinct.append(s)
                self._parts.append(_parts(s))
            ids.append(keys[key])
        self.ids = np.asarray(ids, dtype=np.int64)
        # id -> (distinct + 1,) int8: 1 disjoint from that set, 0 not, -1 not computed yet; the
        # last entry stands for id -1 (a moving set) and is 0
        self._rows: dict[int, np.ndarray] = {}

    def disjoint_from(self, j: int, earlier: np.ndarray) -> np.ndarray:
        """(len(earlier),) bool: rule `earlier[k]` has a fixed set that shares no action with j's
        (each pair of distinct sets compared once, and only when it occurs)."""
        sid = int(self.ids[j])
        row = self._rows.get(sid)
        if row is None:
            row = self._rows[sid] = np.full(len(self.distinct) + 1, -1, np.int8)
            row[-1] = 0
        wanted = self.ids[earlier]
        todo = wanted[row[wanted] < 0]
        if todo.size:
            mine = self._parts[sid]
            for t in set(todo.tolist()):
                row[t] = _disjoint(self._parts[t], mine)
        return row[wanted] == 1


def _parts(s: dict) -> list[tuple]:
    """A fixed set as (control, allowed choices as a bit mask) and (control, interval) pairs, by
    control name: a disjointness test on Python ints costs a fraction of one on the
    boolean arrays (3218 tests per 1000 rules on the random bench file)."""
    out: list[tuple] = []
    for name, x in sorted(s.items(), key=lambda kv: kv[0]):
        if isinstance(x, tuple):
            out.append((name, x))
        else:
            out.append((name, sum(1 << k for k in np.flatnonzero(x).tolist())))
    return out


def _disjoint(a: list[tuple], b: list[tuple]) -> bool:
    """Two fixed product sets (`_parts`: the same controls, by name) share no action:
    some control's sets are disjoint."""
    for (_, x), (_, y) in zip(a, b):
        if isinstance(x, tuple):
            (lo1, hi1, (lo1o, hi1o)), (lo2, hi2, (lo2o, hi2o)) = x, y
            lo, lo_open = max((lo1, lo1o), (lo2, lo2o))
            hi, hi_open = min((hi1, not hi1o), (hi2, not hi2o))
            if lo > hi or (lo == hi and (lo_open or not hi_open)):
                return True
        elif not x & y:
            return True
    return False
