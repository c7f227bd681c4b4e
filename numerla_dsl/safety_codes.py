"""The codes of the safety model's front end, SSC020-SSC024, with their docs (`numerla lint --explain`).

`numerla_dsl.lower_dynamics` reports them from many places, so their docs live here, beside it.
The codes of the safety proof (SSC109, SSC111-SSC117) are beside the checks that report them, in
`numerla_dsl.verify.pipeline`.
"""

from __future__ import annotations

from numerla_dsl.diagnostics import Code

MALFORMED_MODEL = Code(
    "SSC020",
    "error",
    "malformed safety model",
    """
What it finds: a malformed safety model: a second `dynamics` block, a `dynamics` block without
`dt`, a `dt` that is not a positive number, a `hold` that is not a whole number >= 1, an input
with an inverted range.

Why it matters: the step of the model is what ties it to the simulator; without it nothing can be
checked.

Example:
    dynamics { v' = v + a }          # SSC020: no `dt`

Fix: add `dt = 0.1` (seconds per update step); `hold = 2` when the rules decide every other step.
""",
)


MISPLACED_NAME = Code(
    "SSC021",
    "error",
    "undefined or misplaced name in the safety model",
    """
What it finds: a name the safety model cannot use: undefined, an update of something that is not a
mode variable (`throttle' = ...`), or an action, input or definition inside `init`, `hazard`,
`safe` or `invariant` (these are sets of modes).

Why it matters: a typo must never become a new free variable of the model.

Example:
    hazard d_car < 2 and throttle > 0    # SSC021: `throttle` is an action

Fix: use mode variables and lets in state predicates; actions, params and inputs only in `dynamics`.
""",
)


MODEL_TYPE_ERROR = Code(
    "SSC022",
    "error",
    "type error in the safety model",
    """
What it finds: a type error in the safety model: an enumeration member where a number is needed
(or the reverse), `<` on members, a member that is not in the enumeration, `VAR' in {...}` on a real
variable.

Example:
    light' = 1                            # SSC022: `light` is an enumeration

Fix: compare members with `==` / `in`; give an enumerated variable a member, an enumerated
variable or a choice input.
""",
)


MODEL_DUPLICATE = Code(
    "SSC023",
    "error",
    "duplicate in the safety model",
    """
What it finds: a duplicate in the safety model: a variable updated twice, an input or definition
named like a mode variable, action, let or earlier entry, two invariants with one name.

Fix: rename, or merge the two updates into one piecewise `if ... then ... else ...`.
""",
)


INEXPRESSIBLE_TERM = Code(
    "SSC024",
    "error",
    "term not expressible in the safety model",
    """
What it finds: a term the safety model cannot express exactly: a division by a term that depends
on the state (the model stays polynomial, so Z3's arithmetic decides it), a division by zero.

Example:
    stop = v * v / (-2 * accel)           # SSC024

Fix: write a piecewise `if` over the few values the divisor takes:
    stop = if throttle == -1 then v * v / 16 else v * v / 8
""",
)

CODES = (MALFORMED_MODEL, MISPLACED_NAME, MODEL_TYPE_ERROR, MODEL_DUPLICATE, INEXPRESSIBLE_TERM)
