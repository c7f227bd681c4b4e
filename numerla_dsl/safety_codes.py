"""The codes of the safety model: front end SSC020-SSC024, analyses SSC109 and SSC111-SSC116.

Part of `numerla_dsl.codes.CODES` (so `numerla lint --explain SSC109` documents them); kept in
their own module so that the shared registry changes by two lines only.
"""

from __future__ import annotations

from numerla_dsl.diagnostics import Code

_SSC020 = """
What it finds: a malformed safety model: a second `dynamics` block, a `dynamics` block without
`dt`, a `dt` that is not a positive number, a `hold` that is not a whole number >= 1, an input
with an inverted range.

Why it matters: the step of the model is what ties it to the simulator; without it nothing can be
checked.

Example:
    dynamics { v' = v + a }          # SSC020: no `dt`

Fix: add `dt = 0.1` (seconds per update step); `hold = 2` when the rules decide every other step.
"""

_SSC021 = """
What it finds: a name the safety model cannot use: undefined, an update of something that is not a
mode variable (`throttle' = ...`), or an action, input or definition inside `init`, `hazard`,
`safe` or `invariant` (these are sets of modes).

Why it matters: a typo must never become a new free variable of the model.

Example:
    hazard d_car < 2 and throttle > 0    # SSC021: `throttle` is an action

Fix: use mode variables and lets in state predicates; actions, params and inputs only in `dynamics`.
"""

_SSC022 = """
What it finds: a type error in the safety model: an enumeration member where a number is needed
(or the reverse), `<` on members, a member that is not in the enumeration, `VAR' in {...}` on a real
variable.

Example:
    light' = 1                            # SSC022: `light` is an enumeration

Fix: compare members with `==` / `in`; give an enumerated variable a member, an enumerated
variable or a choice input.
"""

_SSC023 = """
What it finds: a duplicate in the safety model: a variable updated twice, an input or definition
named like a mode variable, action, let or earlier entry, two invariants with one name.

Fix: rename, or merge the two updates into one piecewise `if ... then ... else ...`.
"""

_SSC024 = """
What it finds: a term the safety model cannot express exactly: a division by a term that depends
on the state (the model stays polynomial, so Z3's arithmetic decides it), a division by zero.

Example:
    stop = v * v / (-2 * accel)           # SSC024

Fix: write a piecewise `if` over the few values the divisor takes:
    stop = if throttle == -1 then v * v / 16 else v * v / 8
"""

_SSC109 = """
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
"""

_SSC111 = """
What it finds: an initial mode (`init`) outside the declared invariant. The note gives the mode.

Fix: widen the invariant, or correct `init`.
"""

_SSC112 = """
What it finds: the declared invariant contains an unsafe mode: a hazard, a mode where a `safe`
fails, or a mode outside the mode space. The note gives the mode.

Fix: tighten the invariant: it must exclude the hazard for the proof to say anything.
"""

_SSC113 = """
What it finds: `init` holds for no mode of the mode space, so "every run from init is safe" is
vacuous.

Fix: check the constants of `init` against the ranges in `mode { }`.
"""

_SSC114 = """
What it finds: `numerla verify` on a file without a complete safety model: it needs a `dynamics`
block, an `init` and a `hazard` or `safe` declaration. `verify` exits 2 (a usage error).
"""

_SSC115 = """
What it finds: a run from `init` that reaches an unsafe mode within the horizon (bounded model
checking). The notes list the trace: per decision step the mode, the deciding rule, the action and
the inputs; the last step says what breaks.

Why it matters: under the declared dynamics, the rules let the car reach the hazard.

Fix: find the first step where the rule's allowed set admits the bad action; replay it with
`numerla explain FILE --step ...`. If the trace is impossible in the real system, the model is too
loose: check it with `numerla conform`.
"""

_SSC116 = """
What it finds: `numerla verify` found neither a proof nor a counterexample: no hazard within the
horizon, but neither the invariant nor k-induction closed, or Z3 answered unknown or ran out of
time. The notes say what was undecided. Never read as a pass.

Fix: declare an inductive `invariant` (the SSC109 counterexample shows where it fails), raise `--k`,
`--horizon` or `--timeout`.
"""

_SSC117 = """
What it finds (with `numerla verify --onward N`): from the mode of an SSC109 counterexample, a run
of at most N steps into the hazard. The notes list it.

Why it matters: it shows the fault of the rule concretely; but the starting mode lies in the
invariant, not necessarily in the reachable modes, so the verdict stays `unknown`.
"""

ENTRIES = [
    Code("SSC020", "error", "malformed safety model", _SSC020),
    Code("SSC021", "error", "undefined or misplaced name in the safety model", _SSC021),
    Code("SSC022", "error", "type error in the safety model", _SSC022),
    Code("SSC023", "error", "duplicate in the safety model", _SSC023),
    Code("SSC024", "error", "term not expressible in the safety model", _SSC024),
    Code("SSC109", "error", "not inductive", _SSC109),
    Code("SSC111", "error", "init outside the invariant", _SSC111),
    Code("SSC112", "error", "invariant meets the hazard", _SSC112),
    Code("SSC113", "error", "empty init", _SSC113),
    Code("SSC114", "error", "incomplete safety model", _SSC114),
    Code("SSC115", "error", "hazard reachable", _SSC115),
    Code("SSC116", "warning", "safety not proved", _SSC116),
    Code("SSC117", "warning", "hazard reached from inside the invariant", _SSC117),
]
