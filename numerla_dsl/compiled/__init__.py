"""The compiled SSC function: what `runtime/` calls every control step.

`Ruleset.from_ir(ir)` compiles the IR once into two evaluators that decide exactly like the
reference interpreter (`numerla_dsl.interpreter`, exact rationals):

* **one mode** (`decide`): a Python function generated for this rule file (`if guard0: return ...`
  with every guard a straight-line boolean expression over local floats), returning a decision
  precomputed at compile time whenever the deciding rule's allowed set does not move with the mode;
* **a batch** (`decide_batch`): numpy, in chunks of modes. Every atom of every guard and of every
  moving allowed set is a linear inequality `a.x + b > 0`, evaluated for all modes at once: the
  atoms over several variables by one matrix product `A @ [X, 1].T`, the atoms over one variable
  (most of them) as grouped column comparisons `x > f` (the same product with one-hot rows, at a
  tenth of the memory traffic); enumeration atoms are table lookups. Each guard is compiled once to
  a DNF over those atoms (boolean ANDs and ORs of whole rows), and the first rule that holds is
  picked by masked assignment in reverse rule order. There is no Python loop over modes.

Exactness (why the differential test can demand equality). Inputs are float64 (a Python int or
Fraction is first converted to float64); the meaning of a guard is the exact rational comparison
of that float with the rule file's rational constants, which is what the interpreter computes with
`Fraction(x)`. The compiled evaluators reach the same answer in float arithmetic:

* an atom over one variable, `c*x + k > 0`, is `x > t` with `t = -k/c` exact; with `f = float(t)`
  (correctly rounded) `x > t` is `x >= f` when `f > t` and `x > f` otherwise, for every float `x`;
  the batch path writes it as the row `x - f` (or `f - x`), whose float sign is exact;
* an atom over several variables is computed in float with an a-priori error bound `eps` (from the
  variables' ranges, which are checked first); when `|value| <= eps` the atom is re-evaluated with
  Fractions. Such near-ties are rare on real data and the exact path keeps them right.

Interval endpoints that move with the mode are reported as floats within a few ulps of the exact
value (a bound over one variable with unit coefficient, or a constant, is exact); whether the set is
empty is decided exactly.
"""

from numerla_dsl.compiled.batch import BatchDecision
from numerla_dsl.compiled.guards import float_threshold
from numerla_dsl.compiled.mode_input import raw_values, read_value
from numerla_dsl.compiled.plans import Lowered
from numerla_dsl.compiled.ruleset import Ruleset
from numerla_dsl.decision import REASON_CODES, SOURCES, Decision, ReadOnlyDict, Source, reason_text

__all__ = [
    "REASON_CODES",
    "SOURCES",
    "BatchDecision",
    "Decision",
    "ReadOnlyDict",
    "Lowered",
    "Ruleset",
    "Source",
    "float_threshold",
    "raw_values",
    "read_value",
    "reason_text",
]
