"""The diagnostic codes: one entry per code, with its severity and its documentation.

Codes are stable; messages may improve. The table of all codes in `docs/language.md` is generated
from this registry (tests/numerla_dsl/test_codes_doc.py).
`numerla lint --explain CODE` prints `CODES[code].doc`. Each doc says what the check finds, why it
matters, an example, and how to fix it, the way ruff documents its rules.
"""

from __future__ import annotations

from numerla_dsl.diagnostics import Code
from numerla_dsl.safety_codes import ENTRIES as _SAFETY  # the safety model's codes, in their own module


# -- the front end (numerla_dsl.frontend / parser / lower) -------------------------------------

_SSC000 = """
What it finds: a file that cannot be read as a rule file: it does not exist, is a folder, is
larger than 2 MiB, is not a regular file (a FIFO, a device), contains a NUL byte (binary), or is not valid UTF-8 (the diagnostic gives the
line and column of the first bad byte). Also an internal failure of the checker.

Why it matters: nothing in the file can be checked. `numerla lint` exits with 2 for it, like a
usage error, not 1.

Fix: pass the right path; save the file as UTF-8 text.
"""

_SSC001 = """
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
"""

_SSC002 = """
What it finds: a name that is not declared: not a mode variable, `let`, action or param. When a
declared name is close, the diagnostic suggests it ("did you mean `d_car`?"). A `let` used above
its definition is reported here too: lets are defined in order.

Why it matters: the rule cannot be evaluated; a typo must never silently become a new variable.

Example:
    rule near: when dcar < 10 allow *      # did you mean `d_car`?

Fix: correct the spelling, or declare the name in `mode { ... }`, with `action`/`param`, or with
`let` above its first use.
"""

_SSC003 = """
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
"""

_SSC004 = """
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
"""

_SSC005 = """
What it finds: a name declared twice: two mode variables, actions, params or lets with one name
(they share one namespace), two rules or two requirements with one name, a member listed twice in
one enumeration or choice set (`{1, 1.0}` counts: the values are equal), a second `ruleset`
header, `otherwise` or `fallback`, or one control given twice in the fallback.

Why it matters: which one is meant would be a guess; rule names identify decisions in audits.

Fix: rename or delete one of them; the note gives the line of the first.
"""

_SSC006 = """
What it finds: a value outside the domain it is compared with or assigned to:
- an enumeration member that is not declared (`light == purple`), with a suggestion;
- a discrete action value that is not among its choices (`throttle == 0.3`, `throttle in {2}`);
- a constant outside an interval control's range (`target_speed == 20` for `real [0, 15]`);
- `x == C` with C outside the range of the real mode variable x;
- a number with more than 50 digits or an exponent beyond +-50.

Why it matters: such a constraint can never hold; it is almost always a typo. (Ordering bounds
such as `target_speed <= 20` are fine: they are only looser than the domain.)

Fix: use one of the declared values; the note lists them.
"""

_SSC007 = """
What it finds: the `fallback` line is missing, does not give a value for every action and
param, or gives a value outside a control's domain.

Why it matters: the fallback is what the monitor applies when the mode is outside the declared
mode space (a missing, NaN or out-of-range input, an unknown member) or when nothing decides. It
must be one definite, allowed action.

Example:
    fallback throttle = -1.0                 # no value for `target_speed`

Fix: `fallback throttle = -1.0, target_speed = 0` (one value per control, inside its domain).
"""

_SSC008 = """
What it finds: an empty or inverted domain: `real [5, 1]`, an enumeration or choice set `{}`, or
an empty set in a constraint (`throttle in {}`, `light in {}`).

Why it matters: an empty domain leaves no mode or no action at all; every check on it would be
vacuous.

Fix: swap the ends (`real [1, 5]`, the note shows it) or list the values.
"""

# -- the Z3 analyses (numerla_dsl.analysis) ----------------------------------------------------

_SSC009 = """
What it finds: (v2) a rule family whose index range is not usable: an end that is not a whole
number (`k in 0..2.5`), an empty range (`k in 5..2`), or a family standing for more than 10000
rules.

Why it matters: `rule band[k in 0..19]: ...` stands for one rule per index value, in order; a range
that is empty or not whole gives no sensible list of rules.

Example:
    rule band[k in 19..0]: when k <= v_car < k + 1 allow throttle <= 0.5 - 0.025 * k

Fix: write the range from low to high with whole-number ends (`k in 0..19`; both ends are
included).
"""

_SSC110 = """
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
"""

_SSC140 = """
What it finds: a real mode variable's range end that is not a float and whose nearest float lies
outside the range: `x : real [0, 0.1]` (the float nearest 0.1 is 0.1000000000000000055..., above
1/10) or `[0.3, 1]` (the float nearest 0.3 is below 3/10).

Why it matters: the monitor reads a float input as the exact number it is. A sensor, or a parser
reading "0.1", gives that float; it is outside the range, so the mode falls back (reason
"out_of_range") exactly at the end of the range the rules were written for.

Example:
    mode { x : real [0, 0.1] }      # SSC140: x = 0.1 falls back

Fix: write the end as the float's exact decimal (the note gives it), which takes the reading in;
or keep the range where such a reading should fall back.
"""

_SSC101 = """
What it finds: with no `otherwise`, a mode in the mode space (satisfying every `assume`) where no
rule's `when` holds. The diagnostic gives one such mode; `counterexample.exact` holds it as exact
rationals, `counterexample.mode` as floats that reproduce it in the compiled function.

Why it matters: in that mode the monitor falls back (reason "no_rule"): the car gets the fallback
action, usually a hard brake, in a situation the rule author meant to handle. A gap is found by
the solver, not by testing, so it is there even if no test ever drove into it.

Example:
    rule low:  when x <= 5 allow *
    rule high: when x > 7  allow throttle <= 0
    fallback throttle = -1.0          # SSC101: no rule matches x=6

Fix: add a rule for the modes of the counterexample, widen a neighbouring rule (`x <= 7`), or end
the rules with `otherwise allow ...`. Check with `numerla explain FILE --mode x=6`.
"""

_SSC102 = """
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
"""

_SSC103 = """
What it finds: a rule whose `when` holds for no mode of the mode space at all (within the declared
ranges and under every `assume`): contradictory bounds, a bound outside the variable's range, or a
condition the assumptions rule out.

Why it matters: the rule never applies; almost always a typo (`>` for `<`, a wrong constant, a
wrong unit) or a misunderstanding of an assumption.

Example:
    assume light == unseen => v_ped == -1
    rule r: when light == unseen and v_ped > 0 allow *   # SSC103: the assumption forbids it
    rule s: when x > 8 and x < 3 allow *                 # SSC103: contradictory bounds

Fix: correct the condition, or delete the rule.
"""

_SSC104 = """
What it finds: a rule (or `otherwise`) that, in some mode where it decides, allows nothing for some
action or param: every choice of a discrete action is filtered out, or an interval's lower bound
passes its upper bound. Bounds that move with the mode are checked exactly, so a set that is empty
in only part of the rule's region is found; the diagnostic gives such a mode.

Why it matters: there is no action the shield could allow; the compiled function falls back
(reason "empty_set"), so the rule silently does not do what it says.

Example:
    param speed : real [0, 20]
    rule creep: when x < 6 allow speed <= x - 4      # SSC104: empty for x < 4
    rule stop:  when x >= 6 allow throttle < v - 3   # SSC104: no choice is below v - 3 when v <= 3

Fix: split the rule where the set becomes empty (give `x < 4` its own rule and allowed set),
loosen the bound, or narrow the `when`. `numerla explain FILE --mode ...` shows the set at the mode.
"""

_SSC105 = """
What it finds: a `require NAME: PRED => CONSTRAINT` that does not hold: a mode satisfying PRED (and
the assumptions), the rule that decides there (or `otherwise`, or the fallback where nothing does),
and an action that rule allows which breaks CONSTRAINT. The counterexample carries the mode and the
offending action; the `rule` field names the deciding rule.

Why it matters: requirements are the safety properties the rule file promises (for instance "never
accelerate towards a green pedestrian light"). A violation means the shield would allow an unsafe
action.

Example:
    rule go: when light == green allow *
    require slow_near_green: light == green and d < 10 => throttle <= 0
    # SSC105: at d=5, light=green rule `go` decides and allows throttle=1.0

Fix: restrict the allowed set of the deciding rule (`allow throttle <= 0`), add a more specific
rule above it for the modes of PRED, or correct the requirement if it is too strong.
"""

_SSC106 = """
What it finds: an `otherwise` that never decides, because the rules above it already match every
mode of the mode space (under the assumptions).

Why it matters: the `otherwise` is dead code; a reader may believe it handles cases it never sees.
It is a warning: some authors keep it as a guard against future edits.

Example:
    rule low:  when x < 5  allow *
    rule high: when x >= 5 allow *
    otherwise allow throttle == 0.0     # SSC106: x < 5 or x >= 5 covers [0, 10]

Fix: delete the `otherwise`, or narrow the rules if it was meant to apply somewhere.
"""

_SSC107 = """
What it finds: a check the solver could not decide: it answered "unknown", or the file's time-out
(`numerla lint --timeout SECONDS`, 10 s by default) ran out before the check was done. The message
names the check (and the rule) that stayed undecided; checks cut off by the time-out are grouped
into one diagnostic.

Why it matters: an undecided check is never reported as a pass: a file with SSC107 has not been
shown free of gaps, shadowed rules, empty sets or violated requirements.

Example:
    numerla lint --timeout 0.001 big.ssc
    big.ssc:1:1: SSC107 analysis inconclusive: the time-out of 0.001 s ran out; 212 checks undecided

It is an error: a safety file must not pass unverified, so `numerla lint` fails (exit 1).
`--allow-unknown` (or `allow-unknown = true` in `[tool.numerla]`) makes it a warning again, which
fails only with `--strict`.

Fix: raise `--timeout`; split very large files; simplify conditions with many multi-variable
comparisons.
"""

_SSC108 = """
What it finds: the `assume` declarations contradict each other (or the declared ranges), so no
mode satisfies them all. The notes list a minimal set of assumptions that conflict.

Why it matters: every analysis considers only modes satisfying the assumptions; with none, every
rule is vacuous and every property holds trivially, so nothing has really been checked.

Example:
    mode { x : real [0, 10]  y : real [0, 10] }
    assume y < 5
    assume y < 5 => x > 20          # SSC108: x cannot exceed 10

Fix: correct the assumption (a wrong constant or direction), or widen the declared range.
"""


# -- compile targets (numerla_dsl.target: C, ONNX) ---------------------------------------------

_SSC040 = """
What it finds: a construct that `numerla compile --target c` cannot decide exactly like the
Python compiled function: an interval control whose bound moves with the mode
(`allow speed <= v_car - 2` on `action speed : real [0, 30]`). Its float endpoint would have to be
rounded exactly the way the Python side rounds it.

Why it matters: the C code must agree with the compiled function bit for bit on every mode; an
approximation would be a second, subtly different safety function.

Example:
    action speed : real [0, 30]
    rule near: when d < 10 allow speed <= v - 2     # SSC040 with --target c

Fix: make the bound constant (one rule per band), or declare the control as a discrete choice
(`action speed : {0, 5, 10, ...}`), whose moving constraints the C target supports.
"""

_SSC041 = """
What it finds: a construct that `numerla compile --target onnx` cannot express exactly in ONNX
operators: interval controls (the graph outputs masks over discrete choices), or an atom whose
exact evaluation needs more than float64 error-free arithmetic (a product of mode variables, or
magnitudes so large that the error-free products could overflow).

Why it matters: the mask graph must agree with the compiled function on every mode; a float
comparison that is wrong near a threshold would let a forbidden action through.

Example:
    rule fast: when v * v > 100 allow throttle <= 0     # SSC041 with --target onnx

Fix: use the C target for such files, or write the guard linearly (`v > 10` for v >= 0).
"""

_SSC042 = """
What it finds: a name that cannot become a C identifier in the generated code: a ruleset name or
`--prefix` that is not an identifier, or enumeration members / symbolic choices whose upper-case
constants collide (`a` and `A`).

Why it matters: the header would not compile, or two constants would mean different members.

Fix: pass `--prefix NAME`, or rename the members.
"""


# -- rule-author tooling (numerla_dsl.suppress), SSC030-SSC039 ---------------------------------

_SSC030 = """
What it finds: a `# noqa` directive that drops no diagnostic: the codes it names are not reported
on its line (or, on a rule's header line, anywhere in that rule).

Why it matters: a stale `noqa` would silently hide the next real problem of that kind on the line;
ruff reports the same (RUF100).

Example:
    rule near: when d_car < 10 allow throttle <= 0   # noqa: SSC103   (the rule is not vacuous)

Fix: delete the directive, or correct the list of codes. `# noqa` only drops analysis findings and
warnings; the errors of a file that does not lower (syntax, names, types) always show.
"""


_ENTRIES = [
    Code("SSC000", "error", "file cannot be read", _SSC000),
    Code("SSC001", "error", "syntax error", _SSC001),
    Code("SSC002", "error", "undefined name", _SSC002),
    Code("SSC003", "error", "type error", _SSC003),
    Code("SSC004", "error", "unsupported expression (division by the mode, fractional power)", _SSC004),
    Code("SSC005", "error", "duplicate name", _SSC005),
    Code("SSC006", "error", "value outside its declared domain", _SSC006),
    Code("SSC007", "error", "fallback missing, incomplete, or outside the declared domain", _SSC007),
    Code("SSC008", "error", "empty or inverted domain", _SSC008),
    Code("SSC009", "error", "rule family with an unusable index range", _SSC009),
    Code("SSC040", "error", "the C target cannot express this construct exactly", _SSC040),
    Code("SSC041", "error", "the ONNX target cannot express this construct exactly", _SSC041),
    Code("SSC042", "error", "a name is not usable in generated C", _SSC042),
    Code("SSC101", "error", "coverage gap", _SSC101),
    Code("SSC102", "warning", "shadowed rule", _SSC102),
    Code("SSC103", "warning", "vacuous rule", _SSC103),
    Code("SSC104", "error", "empty allowed set", _SSC104),
    Code("SSC105", "error", "requirement violated", _SSC105),
    Code("SSC106", "warning", "otherwise never decides", _SSC106),
    Code("SSC107", "error", "analysis inconclusive", _SSC107),
    Code("SSC108", "error", "the assumptions leave no mode at all", _SSC108),
    Code("SSC110", "warning", "first-match trap: an earlier rule drops a later rule's restriction", _SSC110),
    Code("SSC140", "warning", "a range end whose nearest float is outside the range", _SSC140),
    Code("SSC030", "warning", "unused `noqa` directive", _SSC030),
]

CODES: dict[str, Code] = {c.code: c for c in (*_ENTRIES, *_SAFETY)}
