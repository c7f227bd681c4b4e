"""`numerla verify`: is the hazard reachable from `init` under the rules and the dynamics?

Stages, on one Z3 context and one deadline (`--timeout`):

1. the model is complete (`dynamics`, `init`, and `hazard` or `safe`; SSC114) and `init` holds for
   some mode (SSC113; an empty `init` would prove anything);
2. with declared invariants: SSC111 (init inside), SSC112 (no hazard inside), SSC109 (inductive).
   All three unsat: **proved**, for every horizon;
3. otherwise falsification (`falsify`: seeded random runs of the model from `init`, up to a
   quarter of the time left): a run into the hazard, confirmed exactly and by Z3, is a
   **counterexample** (SSC115) however deep it lies;
4. then bounded model checking (`bmc`, depth 0..horizon) interleaved with k-induction on
   `safe` (`kinduction`, k = 1..K): a trace that reaches the hazard is a **counterexample**; a step
   case unsat at k with the base case clean to k-1 is **proved**; anything else is **unknown**
   (the SSC109 counterexample to induction, and why the search stopped, are reported).

Verdicts are never optimistic: a Z3 `unknown` or the deadline ends in `unknown`, never `proved`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import z3

from numerla_dsl import dynamics_ir as D
from numerla_dsl.diagnostics import Code, Diagnostic
from numerla_dsl.ir import RulesetIR, Span
from numerla_dsl.verify import bmc, containment, inductive, kinduction
from numerla_dsl.verify.encode import Unrolling, pin
from numerla_dsl.verify.solver import DeadlineSolver
from numerla_dsl.verify.trace import Trace, replay_command

NOT_INDUCTIVE = Code(
    "SSC109",
    "error",
    "not inductive",
    """
What it finds: the declared invariant (all `invariant` items together; without any, `safe` and the
complement of `hazard`) is not inductive: from some mode inside it, some rule that decides there,
some action that rule allows and some value of the inputs lead to a next mode outside it (or, with
`hold` > 1, through an unsafe mode between two decisions).

Why it matters: an inductive invariant that contains `init` and no hazard proves safety for every
horizon. A counterexample to induction names the rule whose allowed set is too wide (or the part
of the invariant that is too narrow).

Example (the counterexample: the mode, the rule, the action, the inputs, the next mode):
    SSC109 the invariant is not inductive: one step under rule `commit` leaves it
      = note: mode d_car=23.5, v_car=2.6, d_ped=10, v_ped=0, light=red
      = note: decided by commit, action throttle=1
      = note: next mode d_car=23.22, v_car=3, d_ped=9.875, v_ped=1.25, light=red

Fix: narrow the rule's allowed set or its guard, or strengthen the invariant. Replay the step with
`numerla explain FILE --step --mode ... --action ... --input ...`.
""",
)


INIT_OUTSIDE = Code(
    "SSC111",
    "error",
    "init outside the invariant",
    """
What it finds: an initial mode (`init`) outside the declared invariant. The note gives the mode.

Fix: widen the invariant, or correct `init`.
""",
)


INVARIANT_UNSAFE = Code(
    "SSC112",
    "error",
    "invariant meets the hazard",
    """
What it finds: the declared invariant contains an unsafe mode: a hazard, a mode where a `safe`
fails, or a mode outside the mode space. The note gives the mode.

Fix: tighten the invariant: it must exclude the hazard for the proof to say anything.
""",
)


EMPTY_INIT = Code(
    "SSC113",
    "error",
    "empty init",
    """
What it finds: `init` holds for no mode of the mode space, so "every run from init is safe" is
vacuous.

Fix: check the constants of `init` against the ranges in `mode { }`.
""",
)


INCOMPLETE = Code(
    "SSC114",
    "error",
    "incomplete safety model",
    """
What it finds: `numerla verify` on a file without a complete safety model: it needs a `dynamics`
block, an `init` and a `hazard` or `safe` declaration. `verify` exits 2 (a usage error).
""",
)


HAZARD_REACHABLE = Code(
    "SSC115",
    "error",
    "hazard reachable",
    """
What it finds: a run from `init` that reaches an unsafe mode within the horizon (bounded model
checking). The notes list the trace: per decision step the mode, the deciding rule, the action and
the inputs; the last step says what breaks.

Why it matters: under the declared dynamics, the rules let the car reach the hazard.

Fix: find the first step where the rule's allowed set admits the bad action; replay it with
`numerla explain FILE --step ...`. If the trace is impossible in the real system, the model is too
loose: check it with `numerla conform`.
""",
)


NOT_PROVED = Code(
    "SSC116",
    "warning",
    "safety not proved",
    """
What it finds: `numerla verify` found neither a proof nor a counterexample: no hazard within the
horizon, but neither the invariant nor k-induction closed, or Z3 answered unknown or ran out of
time. The notes say what was undecided. Never read as a pass.

Fix: declare an inductive `invariant` (the SSC109 counterexample shows where it fails), raise `--k`,
`--horizon` or `--timeout`.
""",
)


ONWARD_HAZARD = Code(
    "SSC117",
    "warning",
    "hazard reached from inside the invariant",
    """
What it finds (with `numerla verify --onward N`): from the mode of an SSC109 counterexample, a run
of at most N steps into the hazard. The notes list it.

Why it matters: it shows the fault of the rule concretely; but the starting mode lies in the
invariant, not necessarily in the reachable modes, so the verdict stays `unknown`.
""",
)

CODES = (NOT_INDUCTIVE, INIT_OUTSIDE, INVARIANT_UNSAFE, EMPTY_INIT, INCOMPLETE, HAZARD_REACHABLE, NOT_PROVED, ONWARD_HAZARD)


Verdict = Literal["proved", "counterexample", "unknown"]
FALSIFY_SHARE = 0.25  # of the time left after the invariant checks


@dataclass
class VerifyOptions:
    horizon: int = 30  # bounded model checking depth
    k: int = 10  # the largest k of k-induction
    timeout: float = 60.0  # seconds for the whole file
    onward: int = 0  # decision steps searched onward from a counterexample to induction (0: off)
    falsify: int = 200  # random runs of the model before bmc (0: off)
    falsify_horizon: int = 300  # decision steps per run
    seed: int = 0  # the falsification's random stream


@dataclass
class VerifyResult:
    verdict: Verdict
    method: str  # how: "invariant", "k-induction (k=2)", "bmc (depth 7)", or why unknown
    diagnostics: list[Diagnostic] = field(default_factory=list)
    trace: Trace | None = None  # the counterexample (bmc) or the counterexample to induction
    checks: int = 0
    seconds: float = 0.0
    depth: int = -1  # bmc depth known clean


def _diag(code: Code, message: str, span: Span | None, path: str | None, notes: list[str] | None = None,
          rule: str | None = None) -> Diagnostic:
    s = span or Span(line=1, column=1, end_line=1, end_column=2)
    return Diagnostic(code=code.code, severity=code.severity, message=message, path=path, line=s.line, column=s.column,
                      end_line=s.end_line, end_column=s.end_column, notes=notes or [], rule=rule)


def incomplete(model: D.SafetyModel | None) -> list[str]:
    """What the model lacks for `verify`."""
    missing = []
    if model is None or model.dynamics is None:
        missing.append("a `dynamics` block")
    if model is None or not model.init:
        missing.append("an `init` declaration")
    if model is None or not (model.hazard or model.safe):
        missing.append("a `hazard` (or `safe`) declaration")
    return missing


def verify(ruleset: RulesetIR, model: D.SafetyModel, path: str | None = None, options: VerifyOptions | None = None) -> VerifyResult:
    options = options or VerifyOptions()
    start = time.monotonic()
    deadline = start + options.timeout
    missing = incomplete(model)
    if missing:
        d = _diag(INCOMPLETE, "nothing to verify: the file lacks " + ", ".join(missing), None, path,
                  ["see docs/language.md, 'Machine-checked safety'"])
        return VerifyResult("unknown", "incomplete model", [d])
    u = Unrolling(ruleset, model)
    solvers: list[DeadlineSolver] = []

    def solver() -> DeadlineSolver:
        s = DeadlineSolver(u.ctx, deadline)
        solvers.append(s)
        return s

    def done(result: VerifyResult) -> VerifyResult:
        result.checks = sum(s.checks for s in solvers)
        result.seconds = time.monotonic() - start
        return result

    init_span = model.init[0].span
    probe = solver()
    empty = probe.check([u.holds(model.init, 0), u.in_space(0)])
    if empty.status == "unsat":
        d = _diag(EMPTY_INIT, "`init` holds for no mode in the mode space: a proof from it would mean nothing",
                  init_span, path, ["check the constants of `init` against the ranges in `mode { }`"])
        return done(VerifyResult("unknown", "empty init", [d]))
    diags: list[Diagnostic] = []
    unknown_reasons: list[str] = []
    if empty.status == "unknown":
        unknown_reasons.append(f"whether `init` is empty: {empty.reason}")

    cti: Trace | None = None
    if model.invariants:
        inside = containment.init_inside(u, probe)
        safe = containment.invariant_safe(u, probe)
        step = inductive.check(u, probe, u.invariant)
        span = model.invariants[0].span
        for what, out, code, message in (
            ("`init` lies inside the invariant", inside, INIT_OUTSIDE, "an initial mode lies outside the invariant"),
            ("the invariant excludes the hazard", safe, INVARIANT_UNSAFE, "the invariant holds an unsafe mode"),
        ):
            if out.status == "sat":
                notes = [_mode_note(out.step.mode)] + [f"it breaks: {b}" for b in out.step.broken]
                diags.append(_diag(code, message, span, path, notes))
            elif out.status == "unknown":
                unknown_reasons.append(f"whether {what}: {out.reason}")
        if step.status == "sat":
            cti = step.trace
            diags.append(_induction_diag(step.trace, span, path, "the invariant"))
        elif step.status == "unknown":
            unknown_reasons.append(f"whether the invariant is inductive: {step.reason}")
        if empty.status == "sat" and inside.status == safe.status == step.status == "unsat":
            return done(VerifyResult("proved", "invariant", diags))

    searched = ""
    if options.falsify > 0 and empty.status == "sat":
        from numerla_dsl.verify import falsify

        share = time.monotonic() + max(deadline - time.monotonic(), 0.0) * FALSIFY_SHARE
        found = falsify.search(u, share, options.falsify, options.falsify_horizon, options.seed)
        searched = f"falsification met no hazard in {found.runs} random runs of the model ({found.seconds:.1f} s)"
        if found.trace is not None:
            trace = found.trace
            d = _diag(HAZARD_REACHABLE, f"the hazard is reachable: a run from `init` breaks safety at step {len(trace.steps) - 1}",
                      (model.hazard or model.safe)[0].span, path,
                      [f"it breaks: {b}" for b in trace.steps[-1].broken if not b.startswith("invariant")]
                      + [f"found by falsification (random run {found.run + 1} of the model; confirmed exactly and by Z3)"]
                      + trace.lines())
            return done(VerifyResult("counterexample", f"falsification (run {found.run + 1}, depth {len(trace.steps) - 1})",
                                     diags + [d], trace))

    # Bounded model checking from init, interleaved with k-induction on `safe`.
    base = bmc.Bmc(u, solver())
    steps = kinduction.StepCase(u, solver())
    first_cti: Trace | None = None
    inducting = True
    for depth in range(max(options.horizon, options.k) + 1):
        if depth <= options.horizon:
            status, trace, reason = base.next_depth()
            if status == "sat":
                assert trace is not None
                last = trace.steps[-1]
                d = _diag(HAZARD_REACHABLE, f"the hazard is reachable: a run from `init` breaks safety at step {len(trace.steps) - 1}",
                          (model.hazard or model.safe)[0].span, path, [f"it breaks: {b}" for b in last.broken] + trace.lines())
                return done(VerifyResult("counterexample", f"bmc (depth {len(trace.steps) - 1})", diags + [d], trace, depth=base.depth))
            if status == "unknown":
                unknown_reasons.append(f"bounded model checking at depth {depth}: {reason}")
                break
        if inducting and depth + 1 <= options.k and base.depth >= depth:
            status, trace, reason = steps.next_k()
            if status == "unsat":  # the invariant's diagnostics stay, as warnings: the proof does not need it
                kept = [d.model_copy(update={"severity": "warning", "notes": [*d.notes, "safety is proved by k-induction all the same"]})
                        for d in diags]
                return done(VerifyResult("proved", f"k-induction (k={steps.k})", kept, depth=base.depth))
            if status == "unknown":
                unknown_reasons.append(f"the k-induction step at k={steps.k}: {reason}")
                inducting = False
            elif status == "sat" and first_cti is None:
                first_cti = trace
    if not model.invariants and first_cti is not None:
        cti = first_cti
        diags.append(_induction_diag(first_cti, (model.safe or model.hazard)[0].span, path, "the safe set"))
    if cti is not None and options.onward > 0:
        onward = _continue(u, solver(), cti, options.onward)
        if onward is not None:
            cti = onward
            diags.append(_diag(ONWARD_HAZARD, f"from a mode inside the invariant the hazard is reached in {len(onward.steps) - 1} steps",
                               model.invariants[0].span if model.invariants else init_span, path,
                               ["that mode may be unreachable from `init`: the verdict stays unknown", *onward.lines()]))
    notes = [searched] if searched else []
    notes += [f"bounded model checking found no hazard within {base.depth} steps" if base.depth >= 0 else "bounded model checking did not finish depth 0"]
    notes += [f"k-induction did not close up to k={steps.k}" if steps.k else "k-induction was not reached"]
    notes += [f"undecided: {r}" for r in unknown_reasons]
    d = _diag(NOT_PROVED, "not proved: no counterexample, but no proof either", init_span, path, notes)
    return done(VerifyResult("unknown", "no proof within the limits", diags + [d], cti, depth=base.depth))


def _continue(u: Unrolling, s: DeadlineSolver, cti: Trace, horizon: int) -> Trace | None:
    """Bounded model checking from the mode a counterexample to induction starts in: the CTI's step
    (its rule, action and inputs pinned) and then any run, until an unsafe mode (or the horizon)."""
    from numerla_dsl.verify.trace import Trace as _Trace, read_trace

    first = cti.steps[0]
    pins = [u.mode(0)[n] == pin(u, n, v) for n, v in first.mode.items()]
    pins += [u.controls(0)[n] == pin(u, n, v) for n, v in (first.action or {}).items()]
    search = bmc.Bmc(u, s, start=pins)
    search.next_depth()  # depth 0: the CTI's mode is safe (it is in the invariant)
    for _ in range(horizon):
        if s.time_left() <= 0:
            return None
        status, trace, _ = search.next_depth()
        if status == "sat":
            assert trace is not None
            return _Trace(trace.steps)
        if status == "unknown":
            return None
    del read_trace
    return None


def _mode_note(mode) -> str:
    from numerla_dsl.verify.trace import _show

    return "mode " + ", ".join(f"{k}={_show(v)}" for k, v in mode.items())


def _induction_diag(trace: Trace, span: Span | None, path: str | None, what: str) -> Diagnostic:
    now, nxt = trace.steps[0], trace.steps[1]
    notes = [_mode_note(now.mode), f"decided by {now.rule}, action " + ", ".join(f"{k}={v}" for k, v in (now.action or {}).items())]
    if now.inputs:
        notes.append("inputs " + ", ".join(f"{k}={float(v) if not isinstance(v, str) else v:.6g}" if not isinstance(v, str) else f"{k}={v}"
                                         for k, v in now.inputs.items()))
    notes.append("next " + _mode_note(nxt.mode))
    notes += [f"the next mode breaks: {b}" for b in nxt.broken]
    if path is not None:
        notes.append("reproduce: " + replay_command(path, now.mode, now.action or {}, now.inputs or {}))
    return _diag(NOT_INDUCTIVE, f"{what} is not inductive: one step under rule `{now.rule}` leaves it", span, path, notes, rule=now.rule)


__all__ = ["VerifyOptions", "VerifyResult", "verify", "incomplete", "z3"]
