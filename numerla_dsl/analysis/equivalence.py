"""`numerla diff OLD NEW`: where two rule files decide differently (a Z3 equivalence check).

Two files over the same mode space and controls are *equivalent* when, at every mode both files
consider (in the ranges, satisfying the assumptions of both), they allow the same actions. The
allowed set of a decision is what counts, not the rule's name: the rewrite of a file renames
rules. Where a rule's set is empty at a mode, the decision there is the fallback's set, as at run
time.

Contract, for each pair (i, j) of deciders (a rule, `otherwise`, or the fallback where no rule
holds and there is no `otherwise`) of OLD and NEW:
`space and assumes(OLD) and assumes(NEW) and decides_OLD(i) and decides_NEW(j) and
(allowed_OLD(a) xor allowed_NEW(a))` is unsat iff the two files agree wherever i and j decide
together. A model is a witness: a mode of the region and an action allowed by one file only.
Pairs whose guard boxes (`bounds.pred_box`) do not meet are skipped without a solver call. An
`unknown` answer (or the time limit) is reported as inconclusive, never as agreement.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal

import z3

from numerla_dsl.analysis import bounds
from numerla_dsl.analysis.empty_predicate import empty_pred
from numerla_dsl.analysis.session import MARGINS
from numerla_dsl.analysis.smt import SymbolicCompiler, _all, _any
from numerla_dsl.compiled import Ruleset
from numerla_dsl.ir import AllowSet, Pred, RulesetIR


class Incomparable(ValueError):
    """The two files do not declare the same mode space and controls (nothing to compare)."""


@dataclass
class Region:
    """Where OLD's decider `old` and NEW's decider `new` decide together and differ."""

    old: str  # "rule `free_3`", "otherwise", "the fallback"
    new: str
    mode: dict[str, Any]  # witness mode (floats for reals, member names)
    action: dict[str, Any]  # an action allowed by one file only
    allowed_by: Literal["old", "new"]
    replayed: bool = True  # the compiled functions, fed the float witness, show the difference

    def to_dict(self) -> dict[str, Any]:
        return {"old": self.old, "new": self.new, "mode": self.mode, "action": self.action,
                "allowed_by": self.allowed_by, "replayed": self.replayed}


@dataclass
class DiffResult:
    regions: list[Region] = field(default_factory=list)
    inconclusive: list[tuple[str, str, str]] = field(default_factory=list)  # (old, new, reason)
    pairs_checked: int = 0

    @property
    def equivalent(self) -> bool:
        return not self.regions and not self.inconclusive

    def widens(self, side: str) -> bool:
        """Every action the other file allows, `side` ("old" / "new") allows too (and the check was
        decided everywhere)."""
        return not self.inconclusive and all(r.allowed_by == side for r in self.regions)

    def to_dict(self) -> dict[str, Any]:
        return {
            "equivalent": self.equivalent,
            "regions": [r.to_dict() for r in self.regions],
            "inconclusive": [{"old": o, "new": n, "reason": why} for o, n, why in self.inconclusive],
            "pairs_checked": self.pairs_checked,
            "new_allows_everything_old_allows": self.widens("new"),
            "old_allows_everything_new_allows": self.widens("old"),
        }


def _signature(ir: RulesetIR) -> tuple:
    mode = [(v.kind, v.name, getattr(v, "lo", None), getattr(v, "hi", None), tuple(getattr(v, "members", ()))) for v in ir.mode]
    controls = [(c.kind, c.name, tuple(getattr(c, "choices", ())), getattr(c, "lo", None), getattr(c, "hi", None)) for c in ir.controls]
    return tuple(mode), tuple(controls)


def _deciders(ir: RulesetIR, sc: SymbolicCompiler, margin: Fraction = Fraction(0)) -> list[tuple[str, str, str, Pred | None]]:
    """(label, decides formula, allowed formula, guard or None) for each way the file decides.
    With `margin` > 0 every atom is strengthened (an interior point, see `smt`)."""
    out = []
    earlier: list[Pred] = []
    fallback = sc.fallback_allows()
    for rule in ir.rules:
        decides = _all([sc.pred(rule.when, True, margin), *[sc.pred(g, False, margin) for g in earlier]])
        out.append((f"rule `{rule.name}`", decides, _effective(ir, sc, rule.allow, fallback, margin), rule.when))
        earlier.append(rule.when)
    none = _all([sc.pred(g, False, margin) for g in earlier])
    if ir.otherwise is not None:
        out.append(("otherwise", none, _effective(ir, sc, ir.otherwise.allow, fallback, margin), None))
    else:
        out.append(("the fallback (no rule)", none, fallback, None))
    return out


def _effective(ir: RulesetIR, sc: SymbolicCompiler, allow: AllowSet, fallback: str, margin: Fraction) -> str:
    """The actions allowed where this set decides: the set, or the fallback's where it is empty."""
    empty_p = empty_pred(ir, allow)
    empty = sc.pred(empty_p, True, margin)
    if empty == "false":
        return sc.allows(allow, margin)
    return _any([_all([sc.pred(empty_p, False, margin), sc.allows(allow, margin)]), _all([empty, fallback])])


def diff(old: RulesetIR, new: RulesetIR, timeout: float = 60.0) -> DiffResult:
    """Every region where OLD and NEW decide differently, with a witness (see the module doc)."""
    if _signature(old) != _signature(new):
        a, b = _signature(old), _signature(new)
        what = "mode variables" if a[0] != b[0] else "controls"
        raise Incomparable(f"the two files declare different {what}; `diff` compares files over the same mode space and controls")
    ctx = z3.Context()
    sc_old, sc_new = SymbolicCompiler(old, ctx), SymbolicCompiler(new, ctx)
    solver = z3.Solver(ctx=ctx)
    assumes = [sc_old.pred(a.pred) for a in old.assumes] + [sc_new.pred(a.pred) for a in new.assumes]
    solver.from_string(sc_old.script([*sc_old.domain, *sc_old.control_domain, *assumes]))
    space = bounds.space_box(old)
    for a in [*old.assumes, *new.assumes]:
        space = bounds.pred_box(a.pred, space)
    result = DiffResult()
    if space.is_empty():
        return result
    d_old, d_new = _deciders(old, sc_old), _deciders(new, sc_new)
    boxes_old = [bounds.pred_box(g, space) if g is not None else space for *_, g in d_old]
    boxes_new = [bounds.pred_box(g, space) if g is not None else space for *_, g in d_new]
    deadline = time.monotonic() + timeout
    controls = [c.name for c in old.controls]
    compiled = {"old": Ruleset.from_ir(old, lazy=True), "new": Ruleset.from_ir(new, lazy=True)}
    strengthened: dict[Fraction, tuple[list, list]] = {}

    def witness(i: int, j: int, by: str) -> Region | None:
        """A model of "i and j decide, `by` allows an action the other does not"; an interior one
        (strengthened atoms) when the first one does not replay in float."""
        first: Region | None = None
        for margin in (Fraction(0), *MARGINS):
            if margin not in strengthened:
                strengthened[margin] = (_deciders(old, sc_old, margin), _deciders(new, sc_new, margin))
            do, dn = strengthened[margin][0][i], strengthened[margin][1][j]
            a_by = do[2] if by == "old" else dn[2]
            a_other = d_new[j][2] if by == "old" else d_old[i][2]  # exact: not allowed there
            solver.push()
            solver.from_string(f"(assert {do[1]})(assert {dn[1]})(assert {a_by})(assert (not {a_other}))")
            got = solver.check()
            model = solver.model() if got == z3.sat else None
            solver.pop()
            if model is None:
                if margin == 0:
                    return None if got == z3.unsat else first
                continue
            mode, action = _shown(sc_old.mode_of(model)), _shown(sc_old.action_of(model, controls))
            region = Region(d_old[i][0], d_new[j][0], mode, action, by)  # type: ignore[arg-type]
            if _replays(compiled, region):
                return region
            if first is None:
                region.replayed = False
                first = region
        return first

    for i, ((lo, dec_o, allow_o, _), box_o) in enumerate(zip(d_old, boxes_old)):
        if box_o.is_empty():
            continue
        for j, ((ln, dec_n, allow_n, _), box_n) in enumerate(zip(d_new, boxes_new)):
            if box_o.intersect(box_n).is_empty():
                continue
            left = deadline - time.monotonic()
            if left <= 0:
                result.inconclusive.append((lo, ln, "time limit"))
                continue
            result.pairs_checked += 1
            solver.push()
            solver.set("timeout", max(1, int(left * 1000)))
            solver.from_string(f"(assert {dec_o})(assert {dec_n})(assert (xor {allow_o} {allow_n}))")
            status = solver.check()
            if status == z3.sat:
                # They differ here: one witness for each direction that occurs.
                solver.pop()
                solver.push()
                for by in ("old", "new"):
                    region = witness(i, j, by)
                    if region is not None:
                        result.regions.append(region)
            elif status == z3.unknown:
                result.inconclusive.append((lo, ln, solver.reason_unknown() or "unknown"))
            solver.pop()
    return result


def _replays(compiled: dict[str, Ruleset], r: Region) -> bool:
    """At the float witness, the `allowed_by` file allows the action and the other does not."""
    try:
        verdict = {}
        for side, rs in compiled.items():
            d = rs.decide(r.mode)
            verdict[side] = all(rs.allows(d, k, v) for k, v in r.action.items())
    except ValueError:
        return False
    other = "new" if r.allowed_by == "old" else "old"
    return verdict[r.allowed_by] and not verdict[other]


def _shown(values: dict[str, Fraction | str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in values.items():
        out[k] = v if isinstance(v, str) else (int(v) if v.denominator == 1 else float(v))
    return out


def render_text(result: DiffResult, old_path: str, new_path: str) -> str:
    def kv(d: dict[str, Any]) -> str:
        return ", ".join(f"{k}={v}" for k, v in d.items())

    lines: list[str] = []
    if result.equivalent:
        lines.append(f"{old_path} and {new_path} are equivalent: the same allowed set at every mode "
                     f"({result.pairs_checked} overlapping pairs of deciders checked)")
        return "\n".join(lines) + "\n"
    for r in result.regions:
        who, other = (old_path, new_path) if r.allowed_by == "old" else (new_path, old_path)
        lines.append(f"differ where {old_path} decides by {r.old} and {new_path} by {r.new}:")
        lines.append(f"  at mode {kv(r.mode)}, action {kv(r.action)} is allowed by {who}, not by {other}")
    for o, n, why in result.inconclusive:
        lines.append(f"inconclusive where {old_path} decides by {o} and {new_path} by {n}: {why}")
    regions = len({(r.old, r.new) for r in result.regions})
    lines.append(f"{regions} region(s) differ" + (f", {len(result.inconclusive)} undecided" if result.inconclusive else ""))
    for side, path, other in (("new", new_path, old_path), ("old", old_path, new_path)):
        if result.widens(side):
            lines.append(f"{path} allows every action {other} allows (it only widens the allowed sets)")
    return "\n".join(lines) + "\n"
