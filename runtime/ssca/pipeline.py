"""Algorithm SSCA end to end: samples of a novel mode -> verified candidate rule file.

    samples (detection) -> widen the ranges -> guard chi_{n+1} (guard.py) -> placement (adopt.py)
    -> allowed set phi_{n+1} by SSCAP (allowed_set.py) -> render with provenance -> full lint.

If the SSCAP choice fails verification (a `require` it breaks, say), the next smaller set of the
risk ranking is tried, down to the safest single action; if every one fails, the report says so
and carries each attempt's reasons, and the caller keeps the old ruleset.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from numerla_dsl.diagnostics import RulesetError
from numerla_dsl.ir import Not, Or, RulesetIR
from runtime.ssca.adopt import (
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
from runtime.ssca.allowed_set import (
    AllowedSetResult,
    RolloutSpec,
    SetEstimate,
    Snapshot,
    estimate_set,
    synthesize_allowed_set,
)
from runtime.ssca.detection import NovelSample
from runtime.ssca.guard import Guard, synthesize_guard
from runtime.ssca.regions import satisfiable


@dataclass
class SSCAConfig:
    name: str = "ssca_1"
    description: str = "a mode the shipped rules did not anticipate (synthesised by SSCA)"
    control: str = "throttle"
    epsilon: float = 0.05  # risk budget: P(collision within K steps)
    delta: float = 0.05  # 1 - confidence of the upper bound
    horizon: int = 30  # K, decision steps of lookahead
    rollouts: int = 200  # per candidate set
    seed: int = 0
    guard_decimals: int = 2
    range_decimals: int = 0
    lint_timeout: float = 20.0


@dataclass
class Attempt:
    actions: tuple[int, ...]
    estimate: SetEstimate
    verification: Verification


@dataclass
class SynthesisReport:
    base_ir: RulesetIR
    widenings: list[Widening]
    guard: Guard
    allowed: AllowedSetResult
    attempts: list[Attempt] = field(default_factory=list)
    candidate: Candidate | None = None  # the adopted-to-be candidate (None: every attempt failed)
    episodes: int = 0

    @property
    def ok(self) -> bool:
        return self.candidate is not None and bool(self.attempts) and self.attempts[-1].verification.ok

    @property
    def verification(self) -> Verification | None:
        return self.attempts[-1].verification if self.attempts else None

    def summary(self) -> dict[str, Any]:
        chosen = self.attempts[-1].estimate if self.ok else self.allowed.chosen
        return {
            "ok": self.ok,
            "guard": self.guard.to_source(),
            "novel_samples": self.guard.novel_count,
            "known_in_guard": self.guard.known_in_box - self.guard.known_excluded_by_halfspace,
            "widened": {w.var: [float(w.new[0]), float(w.new[1])] for w in self.widenings},
            "actions": list(chosen.actions),
            "rollouts": chosen.rollouts,
            "unsafe": chosen.unsafe,
            "estimated_risk": chosen.mean_unsafe,
            "risk_upper_bound": chosen.ucb,
            "epsilon": self.allowed.epsilon,
            "confidence": self.allowed.confidence,
            "horizon": self.allowed.horizon,
            "met": self.allowed.met,
            "attempts": [
                {"actions": list(a.actions), "ok": a.verification.ok, "reasons": a.verification.reasons}
                for a in self.attempts
            ],
        }


def synthesize(
    base_text: str,
    path: str | None,
    novel: Sequence[NovelSample],
    known: Sequence[Mapping[str, Any]],
    make_spec: Callable[[Guard], RolloutSpec],
    action_values: Sequence[float],
    config: SSCAConfig | None = None,
) -> SynthesisReport:
    """One round of SSCA. ``action_values[i]`` is the rule-file value of env action index i;
    ``make_spec(guard)`` gives the rollout behaviour (see `runtime.ssca.crosswalk.rollout_spec`)."""
    from numerla_dsl import frontend

    cfg = config or SSCAConfig()
    if not novel:
        raise ValueError("SSCA needs novel samples; the detector has kept none")
    base_ir, diags = frontend.check(base_text, path)
    if base_ir is None:
        raise RulesetError(diags)
    taken = {r.name for r in base_ir.rules}
    if cfg.name in taken:
        raise ValueError(f"rule name {cfg.name!r} is taken in {path or 'the ruleset'}; choose another")
    modes = [s.mode for s in novel]
    widenings = plan_widening(base_ir, modes, decimals=cfg.range_decimals)
    guard = synthesize_guard(base_ir, modes, known, decimals=cfg.guard_decimals, seed=cfg.seed)
    wide = widened_ir(base_ir, widenings)
    rest_name = f"{cfg.name}_unexplored"
    need_rest = bool(widenings) and satisfiable(wide, outside_old_pred(widenings), Not(arg=guard.to_pred())) is not False
    region = Or(args=[guard.to_pred(), outside_old_pred(widenings)]) if need_rest else guard.to_pred()
    index, placement = place(wide, region)

    snapshots = [Snapshot(s.snapshot, s.mode) for s in novel if s.snapshot is not None]
    if not snapshots:
        raise ValueError("SSCAP needs simulator snapshots of the novel samples (NovelSample.snapshot)")
    spec = make_spec(guard)
    allowed = synthesize_allowed_set(
        snapshots,
        len(action_values),
        spec,
        epsilon=cfg.epsilon,
        delta=cfg.delta,
        horizon=cfg.horizon,
        rollouts=cfg.rollouts,
        seed=cfg.seed,
    )
    episodes = len({s.episode for s in novel})
    report = SynthesisReport(base_ir, widenings, guard, allowed, episodes=episodes)

    for est in _attempt_order(allowed):
        values = [Fraction(action_values[i]).limit_denominator(1000) for i in est.actions]
        rules = [
            NewRule(
                cfg.name,
                cfg.description,
                guard.to_source(),
                control_allow_source(base_ir, cfg.control, values),
                _provenance(cfg, report, est, placement, len(known)),
            )
        ]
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
        report.attempts.append(Attempt(est.actions, est, verification))
        if verification.ok:
            report.candidate = candidate
            break
    return report


def _attempt_order(allowed: AllowedSetResult) -> list[SetEstimate]:
    """The SSCAP choice first, then the smaller sets of the ranking (largest first)."""
    chosen = allowed.chosen
    smaller = [p for p in allowed.prefixes if len(p.actions) < len(chosen.actions) and p.ucb <= allowed.epsilon]
    out = [chosen] + sorted(smaller, key=lambda p: -len(p.actions))
    seen: set[tuple[int, ...]] = set()
    uniq = []
    for e in out:
        key = tuple(sorted(e.actions))
        if key not in seen:
            seen.add(key)
            uniq.append(e)
    return uniq


def _provenance(
    cfg: SSCAConfig, report: SynthesisReport, est: SetEstimate, placement: str, known: int
) -> tuple[str, ...]:
    g = report.guard
    a = report.allowed
    inside = g.known_in_box - g.known_excluded_by_halfspace
    guard_how = "bounding box, faces relaxed to halfway to the nearest known sample"
    if g.halfspace is not None:
        guard_how += f", then an LP half-space (Z3 Optimize) cutting {g.known_excluded_by_halfspace} of {g.known_in_box}"
    bound = "<=" if est.ucb <= a.epsilon else ">"
    return (
        f"SSCA (symbolic safety constraint adaptation), seed {cfg.seed}: rule {cfg.name!r}",
        f"  samples: {g.novel_count} novel from {report.episodes} episode(s); {known} known; "
        f"{inside} known inside the guard",
        f"  guard: {guard_how}",
        f"  placed {placement}",
        f"  allowed set by SSCAP: {a.horizon}-step lookahead rollouts in copies of the environment",
        f"  estimated risk {est.unsafe}/{est.rollouts} = {est.mean_unsafe:.3f} collisions per rollout; "
        f"upper bound {est.ucb:.4f} at {a.confidence:.0%} confidence (Clopper-Pearson) {bound} epsilon {a.epsilon}",
    )


__all__ = ["Attempt", "SSCAConfig", "SynthesisReport", "estimate_set", "synthesize"]
