"""The hypothesis strategies for rule files: the one place the property-based tests and the
fuzzers draw rule files and modes from.

Two families, for the two things a test can compare:

* **IR and text** (`tests.strategies.rulesets`): `rulesets(max_rules, depth, v2)` draws a random
  mode space, controls, lets, assumptions, rules, `otherwise`, fallback and requirements (with
  `v2`, also polynomials, min/max/abs and named predicates), as a `GeneratedRuleset` holding the IR
  built directly (the way the front end lowers it) AND the source text, plus the thresholds and
  linear forms where decisions flip. `modes(gen)` (`tests.strategies.modes`) draws modes for it,
  biased to those boundaries (one ulp either side) and to out-of-space values (NaN, inf, out of
  range, unknown members, missing fields); `as_vector` and `assert_same_decision` compare two
  evaluators. Used by the differential tests (parser vs IR, compiled vs interpreter, C and ONNX
  targets, Z3 analyses vs oracles) and the monitor fuzz target.
* **Text in the layouts people type** (`tests.strategies.texts`): `ruleset_text()` draws valid
  files over one fixed mode space with random spacing, parentheses, comments and number
  spellings, `text_mode()` modes for that space; `nested_files()` files of heavily overlapping
  rules, with `nested_guards()` and `NESTED_HEAD` for building more. Used by the formatter, the
  fixes, the front-end fuzz test and the analyses' prefix reduction.

The seeded generators of large files (no hypothesis: the benchmarks use them) are in
`numerla_dsl.random_rules`. This package imports hypothesis, a test dependency only: nothing under
`numerla_dsl/` or `runtime/` imports it.
"""

from tests.strategies.modes import MISSING, as_vector, assert_same_decision, modes
from tests.strategies.rulesets import GeneratedRuleset, Lin, const_lin, dec, rulesets, term
from tests.strategies.texts import NESTED_HEAD, nested_files, nested_guards, ruleset_text, text_mode

__all__ = [
    "MISSING", "NESTED_HEAD", "GeneratedRuleset", "Lin", "as_vector", "assert_same_decision", "const_lin", "dec",
    "modes", "nested_files", "nested_guards", "rulesets", "ruleset_text", "term", "text_mode",
]  # fmt: skip
