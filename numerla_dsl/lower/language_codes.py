"""The codes of the rule language's front end, SSC001-SSC009, with their docs (`numerla lint --explain`).

The lexer and parser report SSC001; the lowering (`scope`, `expressions`, `allowed`, `lowerer`)
reports SSC001-SSC009 from many places, so their docs live here, beside those stages, rather than
in one of them. SSC000 (a file that cannot be read) is `numerla_dsl.frontend.UNREADABLE`.
"""

from __future__ import annotations

from numerla_dsl.diagnostics import Code

UNPARSABLE = Code(
    "SSC001",
    "error",
    "syntax error",
    """
What it finds: text that is not in the grammar of the language: an unexpected token (the message
names it and lists what could come there), an unknown character, an unterminated string, a
keyword used as a name, a file that does not start with `ruleset NAME`, a `rule` after
`otherwise`, or an expression nested more than 100 levels deep.

Why it matters: the item is left out of the ruleset, so nothing else about it is checked. The
parser resumes at the next top-level keyword (`rule`, `let`, `fallback`, ...), so a file reports
one syntax error per broken item.

Example:
    rule near: when d_car < and v_car > 3 allow *
                            ^^^ unexpected keyword `and`; expected an expression

Fix: complete the expression (`d_car < 10`); write `and` / `or` / `not` instead of `&&` / `||` /
`!`, and `==` instead of `=` in a comparison.
""",
)


UNDEFINED_NAME = Code(
    "SSC002",
    "error",
    "undefined name",
    """
What it finds: a name that is not declared: not a mode variable, `let`, action or param. When a
declared name is close, the diagnostic suggests it ("did you mean `d_car`?"). A `let` used above
its definition is reported here too: lets are defined in order.

Why it matters: the rule cannot be evaluated; a typo must never silently become a new variable.

Example:
    rule near: when dcar < 10 allow *      # did you mean `d_car`?

Fix: correct the spelling, or declare the name in `mode { ... }`, with `action`/`param`, or with
`let` above its first use.
""",
)


TYPE_ERROR = Code(
    "SSC003",
    "error",
    "type error",
    """
What it finds: a name or value used where its kind does not fit:
- an enumerated variable compared with a number, ordered with `<`, or used in arithmetic;
- an enumeration member used as a number (`red + 1`);
- an action or param in a `when`, `let`, `assume` or the condition of a `require`;
- a mode variable or let on the left of an allowed-set constraint (`allow v_car <= 5`);
- `in {...}` on an interval control, names for a numeric action, numbers for a symbolic one;
- `!=` on an interval control (the result would not be an interval), or `!=` against a
  mode-dependent value on a discrete action;
- enumeration members that are numbers, choices that mix names and numbers.

Why it matters: the constraint has no meaning in the mode space or the action space.

Example:
    rule r: when throttle > 0 allow *      # an action in a `when`

Fix: conditions talk about the mode; allowed sets constrain actions and params. Compare
enumerations with `==`, `!=`, `in {...}` or `not in {...}`.
""",
)


UNSUPPORTED_EXPRESSION = Code(
    "SSC004",
    "error",
    "unsupported expression (division by the mode, fractional power)",
    """
What it finds: an expression outside the arithmetic the language evaluates exactly: a division by
an expression that depends on the mode (`d_car / v_car`), a division by zero, a power that is not
a whole number from 0 to 8 (`v^1.5`), or a polynomial beyond degree 8 or 256 terms once multiplied
out. (Version 1 also rejected every product of two mode-dependent factors; since grammar version 2
products, whole powers and the piecewise-linear `min`, `max`, `abs` are allowed.)

Why it matters: guards are polynomial inequalities, which the Z3 analyses decide in nonlinear real
arithmetic and the compiled function evaluates exactly (float with an error bound, exact rationals
near a tie). A division by the mode has a pole where the divisor is 0, and a fractional power is
not a polynomial.

Example:
    rule r: when d_car / v_car < 2 allow *     # time to reach the crossing

Fix: multiply out (`d_car < 2 * v_car` for positive `v_car`), or add a derived quantity to the
mode space (the environment computes it) and compare that.
""",
)


DUPLICATE_NAME = Code(
    "SSC005",
    "error",
    "duplicate name",
    """
What it finds: a name declared twice: two mode variables, actions, params or lets with one name
(they share one namespace), two rules or two requirements with one name, a member listed twice in
one enumeration or choice set (`{1, 1.0}` counts: the values are equal), a second `ruleset`
header, `otherwise` or `fallback`, or one control given twice in the fallback.

Why it matters: which one is meant would be a guess; rule names identify decisions in audits.

Fix: rename or delete one of them; the note gives the line of the first.
""",
)


OUTSIDE_DOMAIN = Code(
    "SSC006",
    "error",
    "value outside its declared domain",
    """
What it finds: a value outside the domain it is compared with or assigned to:
- an enumeration member that is not declared (`light == purple`), with a suggestion;
- a discrete action value that is not among its choices (`throttle == 0.3`, `throttle in {2}`);
- a constant outside an interval control's range (`target_speed == 20` for `real [0, 15]`);
- `x == C` with C outside the range of the real mode variable x;
- a number with more than 50 digits or an exponent beyond +-50.

Why it matters: such a constraint can never hold; it is almost always a typo. (Ordering bounds
such as `target_speed <= 20` are fine: they are only looser than the domain.)

Fix: use one of the declared values; the note lists them.
""",
)


BAD_FALLBACK = Code(
    "SSC007",
    "error",
    "fallback missing, incomplete, or outside the declared domain",
    """
What it finds: the `fallback` line is missing, does not give a value for every action and
param, or gives a value outside a control's domain.

Why it matters: the fallback is what the monitor applies when the mode is outside the declared
mode space (a missing, NaN or out-of-range input, an unknown member) or when nothing decides. It
must be one definite, allowed action.

Example:
    fallback throttle = -1.0                 # no value for `target_speed`

Fix: `fallback throttle = -1.0, target_speed = 0` (one value per control, inside its domain).
""",
)


EMPTY_DOMAIN = Code(
    "SSC008",
    "error",
    "empty or inverted domain",
    """
What it finds: an empty or inverted domain: `real [5, 1]`, an enumeration or choice set `{}`, or
an empty set in a constraint (`throttle in {}`, `light in {}`).

Why it matters: an empty domain leaves no mode or no action at all; every check on it would be
vacuous.

Fix: swap the ends (`real [1, 5]`, the note shows it) or list the values.
""",
)


BAD_FAMILY_RANGE = Code(
    "SSC009",
    "error",
    "rule family with an unusable index range",
    """
What it finds: (v2) a rule family whose index range is not usable: an end that is not a whole
number (`k in 0..2.5`), an empty range (`k in 5..2`), or a family standing for more than 10000
rules.

Why it matters: `rule band[k in 0..19]: ...` stands for one rule per index value, in order; a range
that is empty or not whole gives no sensible list of rules.

Example:
    rule band[k in 19..0]: when k <= v_car < k + 1 allow throttle <= 0.5 - 0.025 * k

Fix: write the range from low to high with whole-number ends (`k in 0..19`; both ends are
included).
""",
)

CODES = (UNPARSABLE, UNDEFINED_NAME, TYPE_ERROR, UNSUPPORTED_EXPRESSION, DUPLICATE_NAME, OUTSIDE_DOMAIN, BAD_FALLBACK, EMPTY_DOMAIN, BAD_FAMILY_RANGE)
