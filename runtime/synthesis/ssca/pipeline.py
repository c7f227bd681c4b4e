"""Algorithm SSCA end to end: samples of a novel mode -> verified candidate rule file.

    samples (detection) -> widen the ranges -> guard chi_{n+1} (guard.py) -> placement (adopt.py)
    -> allowed set phi_{n+1} by SSCAP (allowed_set.py) -> render with provenance -> full lint.

If the SSCAP choice fails verification (a `require` it breaks, say), the next smaller set of the
risk ranking is tried, down to the safest single action; if every one fails, the report says so
and carries each attempt's reasons, and the caller keeps the old ruleset.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
import re
from fractions import Fraction
from typing import Any

import numpy as np

from numerla_dsl.diagnostics import RulesetError
from numerla_dsl.ir import Not, Or, RulesetIR
from runtime.synthesis.ssca.adopt import (
    Candidate,
    NewRule,
    Verification,
    Widening,
    control_allow_source,
    fallback_allow_source,
    outside_old_pred,
    outside_old_source,
    place,
    plan_widening,
    render_candidate,
    verify,
    widened_ir,
)
from runtime.synthesis.ssca.allowed_set import (
    AllowedSetResult,
    RolloutSpec,
    SetEstimate,
    Snapshot,
    estimate_set,
    synthesize_allowed_set,
)
from runtime.synthesis.ssca.detection import NovelSample
from runtime.synthesis.ssca.guard import Guard, synthesize_guard
from runtime.synthesis.ssca.refine import Cell as CellInfo
from runtime.synthesis.ssca.refine import Cells, cells_from_old_rules
from runtime.synthesis.ssca.regions import satisfiable
from runtime.synthesis.ssca.tighten import tighten


@dataclass
class SSCAConfig:
    name: str = "ssca_1"
    description: str = "a mode the shipped rules did not anticipate (synthesised by SSCA)"
    control: str = "throttle"
    epsilon: float = 0.05  # risk budget: P(collision within K steps)
    delta: float = 0.05  # 1 - confidence of the upper bound
    horizon: int = 30  # K, decision steps of lookahead
    rollouts: int = 100  # start states (at most) per candidate set
    seed: int = 0
    guard_decimals: int = 2
    range_decimals: int = 0
    integrate_old: bool = True  # cut the new partition by the old rules (one SSCAP per cell)
    tighten_old: bool = False  # also shrink old rules' sets that led into the novel mode
    min_cell: int = 10  # states an old rule's cell needs for SSCAP; with fewer it keeps the fallback
    lint_timeout: float = 20.0
    explore: bool = True  # exploration rollouts where a cell's set is smaller than its old rule's
    explore_cap: int = 600  # states kept from exploration, at most
    max_sweeps: int = 5  # SSCAP sweeps over the cells towards a fixed point (see `synthesize`)


@dataclass
class Cell:
    """One cell of the new partition with its SSCAP result."""

    old_rule: str | None  # the old rule it integrates with; None for the final cell
    when: str  # SSC source of the cell's judgment
    allowed: AllowedSetResult
    snapshots: int  # states the rollouts start from
    cells: Cells  # membership (first-match over the cells)
    position: int
    explored: int = 0  # of the snapshots, states reached by exploration rollouts


@dataclass
class Attempt:
    actions: list[tuple[int, ...]]  # per cell
    verification: Verification


@dataclass
class SynthesisReport:
    base_ir: RulesetIR
    widenings: list[Widening]
    guard: Guard
    cells: list[Cell]
    attempts: list[Attempt] = field(default_factory=list)
    candidate: Candidate | None = None  # the verified candidate (None: every attempt failed)
    episodes: int = 0
    known: int = 0
    tightenings: list[Any] = field(default_factory=list)
    verified: Verification | None = None  # the verification of `candidate`
    explored: int = 0  # start states reached by exploration rollouts (`runtime.synthesis.ssca.explore`)
    sweeps: int = 0  # SSCAP sweeps run over the cells
    fixed_point: bool = False  # the last sweep chose the sets its rollouts assumed for the other cells

    @property
    def ok(self) -> bool:
        return self.candidate is not None and self.verified is not None and self.verified.ok

    @property
    def verification(self) -> Verification | None:
        """The candidate's verification, or the last failed attempt's when there is no candidate."""
        if self.verified is not None:
            return self.verified
        return self.attempts[-1].verification if self.attempts else None

    def summary(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "guard": self.guard.to_source(),
            "novel_samples": self.guard.novel_count,
            "novel_episodes": self.episodes,
            "known_samples": self.known,
            "known_in_guard": self.guard.known_in_box - self.guard.known_excluded_by_halfspace,
            "widened": {w.var: [float(w.new[0]), float(w.new[1])] for w in self.widenings},
            "cells": [
                {
                    "old_rule": c.old_rule,
                    "when": c.when,
                    "actions": list(c.allowed.chosen.actions),
                    "snapshots": c.snapshots,
                    "explored": c.explored,
                    "rollouts": c.allowed.chosen.rollouts,
                    "unsafe": c.allowed.chosen.unsafe,
                    "estimated_risk": c.allowed.chosen.mean_unsafe,
                    "risk_upper_bound": c.allowed.chosen.ucb,
                    "met": c.allowed.met,
                }
                for c in self.cells
            ],
            "explored_states": self.explored,
            "sweeps": self.sweeps,
            "fixed_point": self.fixed_point,
            "epsilon": self.cells[0].allowed.epsilon if self.cells else None,
            "confidence": self.cells[0].allowed.confidence if self.cells else None,
            "horizon": self.cells[0].allowed.horizon if self.cells else None,
            "tightened": [
                {"rule": t.rule, "old_actions": list(t.old_actions), "actions": list(t.allowed.chosen.actions),
                 "states": t.samples, "unsafe": t.allowed.chosen.unsafe, "rollouts": t.allowed.chosen.rollouts,
                 "risk_upper_bound": t.allowed.chosen.ucb, "met": t.allowed.met}
                for t in self.tightenings
            ],
            "attempts": [
                {"actions": [list(a) for a in t.actions], "ok": t.verification.ok, "reasons": t.verification.reasons}
                for t in self.attempts
            ],
        }


def synthesize(
    base_text: str,
    path: str | None,
    novel: Sequence[NovelSample],
    known: Sequence[Mapping[str, Any]],
    make_spec: Callable[[Callable[[Mapping[str, Any]], bool]], RolloutSpec],
    action_values: Sequence[float],
    config: SSCAConfig | None = None,
    *,
    precursors: Sequence[NovelSample] = (),
    rollout_factory: Callable[[Any, Callable[[Mapping[str, Any]], bool]], RolloutSpec] | None = None,
    env_mask: Callable[[Any], np.ndarray] | None = None,
) -> SynthesisReport:
    """One round of SSCA. ``action_values[i]`` is the rule-file value of env action index i;
    ``make_spec(in_cell)`` gives the rollout behaviour for a cell given its membership test (see
    `runtime.scenarios.crosswalk.synthesis.rollout_spec`). With ``cfg.tighten_old``, ``precursors`` (states from
    just before the novel mode showed), ``rollout_factory(ruleset, in_partition)`` and
    ``env_mask(decision)``, the old rules that led into the novel mode are tightened too
    (`runtime.synthesis.ssca.tighten`), verified as one candidate with the new rules."""
    from numerla_dsl import frontend

    cfg = config or SSCAConfig()
    if not novel:
        raise ValueError("SSCA needs novel samples; the detector has kept none")
    base_ir, diags = frontend.check(base_text, path)
    if base_ir is None:
        raise RulesetError(diags)
    taken = {r.name for r in base_ir.rules}
    if any(n == cfg.name or n.startswith(cfg.name + "_") for n in taken):
        raise ValueError(f"rule name {cfg.name!r} is taken in {path or 'the ruleset'}; choose another")
    fallback_value = float(base_ir.fallback.values[cfg.control])
    fallback_action = [float(v) for v in action_values].index(fallback_value)
    n_actions = len(action_values)

    modes = [s.mode for s in novel]
    widenings = plan_widening(base_ir, modes, decimals=cfg.range_decimals)
    guard = synthesize_guard(base_ir, modes, known, decimals=cfg.guard_decimals, seed=cfg.seed)
    wide = widened_ir(base_ir, widenings)
    rest_name = f"{cfg.name}_unexplored"
    need_rest = bool(widenings) and satisfiable(wide, outside_old_pred(widenings), Not(arg=guard.to_pred())) is not False
    region = Or(args=[guard.to_pred(), outside_old_pred(widenings)]) if need_rest else guard.to_pred()
    index, placement = place(wide, region)

    with_snap = [s for s in novel if s.snapshot is not None]
    if not with_snap:
        raise ValueError("SSCAP needs simulator snapshots of the novel samples (NovelSample.snapshot)")
    if cfg.integrate_old:
        cells = cells_from_old_rules(guard, wide, modes, min_samples=cfg.min_cell)
    else:
        cells = Cells(guard, [CellInfo(None, None, len(modes))], None)
    starts = [Snapshot(s.snapshot, s.mode) for s in with_snap]
    # Sweep 1 assumes the fallback in the cells not yet solved; later sweeps give every other cell
    # the set it got last, until a sweep changes nothing (its rollouts then ran the policy adopted).
    results = _sweep(cells, starts, 0, make_spec, {}, cfg, n_actions, fallback_action)
    sweeps, fixed = 1, len(cells) == 1
    explored: list[Snapshot] = []
    if cfg.explore and cfg.integrate_old:
        explored = _explore(cells, results, starts, make_spec, base_ir, cfg, action_values, fallback_action)
        if explored:
            cells = cells_from_old_rules(guard, wide, modes + [e.mode for e in explored], min_samples=cfg.min_cell)
    while not fixed and sweeps < cfg.max_sweeps:
        before = {c.old_rule: tuple(c.allowed.chosen.actions) for c in results}
        results = _sweep(cells, starts + explored, len(starts), make_spec, before, cfg, n_actions, fallback_action)
        sweeps += 1
        fixed = {c.old_rule: tuple(c.allowed.chosen.actions) for c in results} == before

    report = SynthesisReport(
        base_ir, widenings, guard, results, episodes=len({s.episode for s in novel}), known=len(known),
        explored=len(explored), sweeps=sweeps, fixed_point=fixed,
    )  # fmt: skip
    plans = [[c.allowed.chosen.actions for c in results], [(fallback_action,) for _ in results]]
    for plan in plans if plans[0] != plans[1] else plans[:1]:
        rules = []
        names: set[str] = set()
        for k, cell, actions in _merged(results, plan):
            values = [Fraction(action_values[i]).limit_denominator(1000) for i in actions]
            olds = getattr(cell, "merged_from", [cell.old_rule])
            name = new_rule_name(cfg.name, cell.old_rule, names)
            if cell.old_rule is None:
                desc = cfg.description
            elif len(olds) == 1:
                desc = f"the new mode where old rule {cell.old_rule} holds"
            else:
                desc = f"the new mode where one of the old rules {', '.join(str(o) for o in olds)} holds"
            rules.append(
                NewRule(
                    name,
                    desc,
                    cell.when,
                    control_allow_source(base_ir, cfg.control, values),
                    _provenance(cfg, report, cell, actions, placement, k),
                )
            )
        if need_rest:
            rules.append(
                NewRule(
                    rest_name,
                    "beyond the old ranges but outside the new guard: keep the fallback",
                    outside_old_source(widenings),
                    fallback_allow_source(base_ir),
                    ("SSCA: no samples here; the same fallback as before the widening",),
                )
            )
        text = render_candidate(base_text, base_ir, widenings, rules, index)
        candidate = Candidate(base_text, text, path, rules, widenings, index, placement)
        verification = verify(text, path, [r.name for r in rules], timeout=cfg.lint_timeout)
        report.attempts.append(Attempt(list(plan), verification))
        if verification.ok:
            report.candidate = candidate
            report.verified = verification
            break
    if report.candidate is not None and cfg.tighten_old and precursors and rollout_factory and env_mask:
        _tighten_round(report, base_text, path, base_ir, cfg, precursors, rollout_factory, env_mask, action_values)
    return report


def _tighten_round(
    report: SynthesisReport,
    base_text: str,
    path: str | None,
    base_ir: RulesetIR,
    cfg: SSCAConfig,
    precursors: Sequence[NovelSample],
    rollout_factory: Callable[[Any, Callable[[Mapping[str, Any]], bool]], RolloutSpec],
    env_mask: Callable[[Any], np.ndarray],
    action_values: Sequence[float],
) -> None:
    """SSCAP on the old partitions the precursors visited, against the new rules already verified;
    kept only if the whole file still verifies."""
    from numerla_dsl.compiled import Ruleset

    assert report.candidate is not None and report.verification is not None
    first = report.verification.ruleset
    old = Ruleset.from_ir(base_ir)
    found = tighten(
        old, precursors, env_mask, lambda inside: rollout_factory(first, inside), len(action_values),
        epsilon=cfg.epsilon, delta=cfg.delta, horizon=cfg.horizon, rollouts=cfg.rollouts,
        seed=cfg.seed, min_samples=cfg.min_cell,
    )  # fmt: skip
    report.tightenings = found
    if not found:
        return
    edits = []
    for t in found:
        est = t.allowed.chosen
        values = [Fraction(action_values[i]).limit_denominator(1000) for i in est.actions]
        before = base_ir.rules[t.rule_index].allow.text or "?"
        bound = "<=" if est.ucb <= t.allowed.epsilon else ">"
        comments = [
            f"SSCA tightened `allow {before}` for the new mode: SSCAP over its subsets, rollouts in copies",
            f"  of the environment from {t.samples} states just before the mode showed; risk {est.unsafe}/{est.rollouts}, "
            f"upper bound {est.ucb:.4f} at {t.allowed.confidence:.0%} (Clopper-Pearson) {bound} epsilon {t.allowed.epsilon}",
        ]
        edits.append((t.rule_index, control_allow_source(base_ir, cfg.control, values), comments))
    cand = report.candidate
    text = render_candidate(base_text, base_ir, cand.widenings, cand.rules, cand.index, edits)
    verification = verify(text, path, [r.name for r in cand.rules], timeout=cfg.lint_timeout)
    report.attempts.append(Attempt([c.allowed.chosen.actions for c in report.cells], verification))
    if verification.ok:
        report.candidate = Candidate(base_text, text, path, cand.rules, cand.widenings, cand.index, cand.placement)
        report.verified = verification
    # else: the verified first candidate stays; the failed attempt records why


def new_rule_name(prefix: str, old_rule: str | None, taken: set[str]) -> str:
    """The name of the new rule for a cell: `prefix`, or `prefix_<old rule>` where a family
    member's brackets become underscores (`free[2]` -> `free_2`; a name cannot hold `[`), made
    unique among `taken`, which it extends. (Base rules cannot clash: `prefix_*` is refused.)"""
    name = prefix if old_rule is None else f"{prefix}_{re.sub(r'[^A-Za-z0-9_]+', '_', old_rule).strip('_')}"
    unique, n = name, 2
    while unique in taken:
        unique, n = f"{name}_{n}", n + 1
    taken.add(unique)
    return unique


def _merged(cells: Sequence[Cell], plan: Sequence[tuple[int, ...]]) -> list[tuple[int, Cell, tuple[int, ...]]]:
    """Runs of consecutive cells with the same allowed set, as one cell each (its judgment the
    disjunction of theirs): first-match semantics is unchanged because the run is contiguous."""
    out: list[tuple[int, Cell, tuple[int, ...]]] = []
    k = 0
    while k < len(cells):
        j = k
        while j + 1 < len(cells) and tuple(sorted(plan[j + 1])) == tuple(sorted(plan[k])):
            j += 1
        run = cells[k : j + 1]
        if len(run) == 1:
            out.append((k, cells[k], plan[k]))
        else:
            head = run[0]
            guard = head.cells.guard.to_source()
            olds = [c.old_rule for c in run]
            if None in olds:  # the run reaches the final cell: the guard alone covers it
                when, name = guard, None
            else:
                whens = " or ".join(f"({c.cells.cells[c.position].old_when})" for c in run)
                when, name = f"{guard} and ({whens})", "_".join(str(o) for o in (olds[0], olds[-1]))
            est = _pooled([c.allowed for c in run])
            merged = Cell(
                name, when, est, sum(c.snapshots for c in run), head.cells, head.position,
                explored=sum(c.explored for c in run),
            )  # fmt: skip
            merged.merged_from = olds  # type: ignore[attr-defined]
            out.append((k, merged, plan[k]))
        k = j + 1
    return out


def _pooled(results: Sequence[AllowedSetResult]) -> AllowedSetResult:
    """One estimate for a run of cells: the counts pooled, the bound recomputed."""
    from runtime.synthesis.ssca.confidence import clopper_pearson_upper

    first = results[0]
    n = sum(r.chosen.rollouts for r in results)
    k = sum(r.chosen.unsafe for r in results)
    ucb = clopper_pearson_upper(k, n, first.delta) if n else 1.0
    chosen = SetEstimate(first.chosen.actions, n, k, ucb)
    return AllowedSetResult(chosen, all(r.met for r in results), first.epsilon, first.delta, first.horizon)


def _sweep(
    cells: Cells,
    starts: Sequence[Snapshot],
    observed: int,
    make_spec: Callable[[Callable[[Mapping[str, Any]], bool]], RolloutSpec],
    before: Mapping[str | None, tuple[int, ...]],
    cfg: SSCAConfig,
    n_actions: int,
    fallback_action: int,
) -> list[Cell]:
    """SSCAP on every cell in order. Rollouts of cell k act, in another cell, from the set that
    cell got earlier in this sweep, else from `before` (by old rule), else as the base rules.
    `starts[observed:]` are the explored states (counted apart in the provenance)."""
    sets: list[tuple[int, ...] | None] = [before.get(c.old_rule) for c in cells.cells]
    results: list[Cell] = []
    for k in range(len(cells)):
        idx = [i for i, s in enumerate(starts) if cells.cell_of(s.mode) == k]
        snaps = [starts[i] for i in idx]
        spec = _cell_spec(make_spec(lambda m, k=k: cells.contains(k, m)), cells, sets, n_actions)
        if snaps and (len(snaps) >= cfg.min_cell or cells.cells[k].old_rule is None):
            allowed = synthesize_allowed_set(
                snaps, n_actions, spec, epsilon=cfg.epsilon, delta=cfg.delta, horizon=cfg.horizon,
                rollouts=cfg.rollouts, seed=cfg.seed + 7919 * (k + 1), fallback=fallback_action,
                fallback_when_unmet=True,
            )  # fmt: skip
        else:  # (almost) no samples: nothing can be claimed, keep the fallback
            allowed = AllowedSetResult(
                SetEstimate((fallback_action,), 0, 0, 1.0), False, cfg.epsilon, cfg.delta, cfg.horizon
            )
        sets[k] = tuple(allowed.chosen.actions)
        results.append(
            Cell(cells.cells[k].old_rule, cells.when_source(k), allowed, len(snaps), cells, k,
                 explored=sum(i >= observed for i in idx))
        )  # fmt: skip
    return results


def _explore(
    cells: Cells,
    results: Sequence[Cell],
    starts: Sequence[Snapshot],
    make_spec: Callable[[Callable[[Mapping[str, Any]], bool]], RolloutSpec],
    base_ir: RulesetIR,
    cfg: SSCAConfig,
    action_values: Sequence[float],
    fallback_action: int,
) -> list[Snapshot]:
    """States in cells with too few samples for SSCAP, reached by following, in each cell whose
    SSCAP set is smaller than its old rule's set, the old rule's set (`runtime.synthesis.ssca.explore`)."""
    from runtime.synthesis.ssca.explore import reached_states

    counts = [0] * len(cells)
    for s in starts:
        k = cells.cell_of(s.mode)
        if k is not None:
            counts[k] += 1
    starved = {k for k, n in enumerate(counts) if n < cfg.min_cell}
    if not starved:
        return []
    choices = [float(v) for v in base_ir.control(cfg.control).choices]
    to_rule = [choices.index(float(v)) for v in action_values]
    sets = [tuple(c.allowed.chosen.actions) for c in results]
    rng = np.random.default_rng(cfg.seed + 104729)
    found: list[Snapshot] = []
    for k, cell in enumerate(results):
        if cell.old_rule is None or len(found) >= cfg.explore_cap:
            continue
        snaps = [s for s in starts if cells.cell_of(s.mode) == k]
        decision = cells.old_decision(snaps[0].mode) if snaps else None
        if decision is None:
            continue
        mask = np.asarray(decision.masks[cfg.control], dtype=bool)
        old = tuple(i for i in range(len(action_values)) if mask[to_rule[i]])
        if not old or set(old) <= set(sets[k]):
            continue  # SSCAP kept the old judgment: nothing held back here
        spec = _cell_spec(make_spec(lambda m, k=k: cells.contains(k, m)), cells, list(sets), len(action_values))
        found += reached_states(
            snaps, old, spec, lambda m: cells.cell_of(m) in starved,
            rollouts_per_state=3, horizon=cfg.horizon, cap=cfg.explore_cap - len(found), rng=rng,
        )  # fmt: skip
    return found


def _cell_spec(
    spec: RolloutSpec, cells: Cells, sets: Sequence[tuple[int, ...] | None], n_actions: int
) -> RolloutSpec:
    """Rollouts for one cell: in another cell of the new partition, act from `sets[j]` (None:
    keep the base behaviour, i.e. the fallback)."""
    masks: list[np.ndarray | None] = []
    for chosen in sets:
        if chosen is None:
            masks.append(None)
        else:
            m = np.zeros(n_actions, dtype=bool)
            m[list(chosen)] = True
            masks.append(m)
    if all(m is None for m in masks):
        return spec
    base = spec.base_mask

    def base_mask(mode: Mapping[str, Any]) -> np.ndarray:
        j = cells.cell_of(mode)
        m = masks[j] if j is not None else None
        return m if m is not None else base(mode)

    return replace(spec, base_mask=base_mask)


def _provenance(
    cfg: SSCAConfig, report: SynthesisReport, cell: Cell, actions: tuple[int, ...], placement: str, k: int
) -> tuple[str, ...]:
    g = report.guard
    a = cell.allowed
    est = a.chosen
    inside = g.known_in_box - g.known_excluded_by_halfspace
    guard_how = "bounding box, faces relaxed to halfway to the nearest known sample"
    if g.halfspace is not None:
        guard_how += f", then an LP half-space (Z3 Optimize) cutting {g.known_excluded_by_halfspace} of {g.known_in_box}"
    lines = [f"SSCA (symbolic safety constraint adaptation), seed {cfg.seed}"]
    if k == 0:
        lines += [
            f"  samples: {g.novel_count} novel from {report.episodes} episode(s); {report.known} known, "
            f"{inside} of them inside the guard",
            f"  guard: {guard_how}",
            f"  placed {placement}",
        ]
    olds = getattr(cell, "merged_from", [cell.old_rule])
    if len(report.cells) > 1:
        what = "the rest of the new mode" if None in olds else "the new mode integrated with old rule(s) " + ", ".join(str(o) for o in olds)
        lines.append(f"  cell: {what}")
    if k == 0 and report.sweeps > 1:
        how = "a fixed point" if report.fixed_point else "no fixed point (the last sweep still changed a set)"
        lines.append(
            f"  {report.sweeps} SSCAP sweeps over the cells, {report.explored} start states from exploration "
            f"rollouts; {how}"
        )
    if tuple(actions) != tuple(est.actions):
        lines.append("  allowed set: the fallback (the SSCAP choice did not pass verification)")
    elif est.rollouts == 0:
        lines.append(f"  allowed set: the fallback ({cell.snapshots} samples in this cell, fewer than {cfg.min_cell})")
    else:
        bound = "<=" if est.ucb <= a.epsilon else ">"
        lines += [
            f"  allowed set by SSCAP: {a.horizon}-step lookahead rollouts in copies of the environment "
            f"from {est.rollouts} of the cell's {cell.snapshots} states"
            + (f" ({cell.explored} of them reached by exploration rollouts)" if cell.explored else ""),
            f"  estimated risk {est.unsafe}/{est.rollouts} = {est.mean_unsafe:.3f} (start states colliding within K); "
            f"upper bound {est.ucb:.4f} at {a.confidence:.0%} confidence (Clopper-Pearson) {bound} epsilon {a.epsilon}",
        ]
        if not a.met and est.ucb <= a.epsilon:  # a merged run: the pooled counts pass, a cell alone did not
            lines.append(
                "  the pooled estimate is within the bound, but not every merged cell had a set within it "
                "alone: the fallback, as before SSCA"
            )
        elif not a.met:
            lines.append("  no set met the bound: the fallback, as before SSCA")
    return tuple(lines)


__all__ = ["Attempt", "Cell", "SSCAConfig", "SynthesisReport", "estimate_set", "synthesize"]
