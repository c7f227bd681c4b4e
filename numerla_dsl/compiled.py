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

from __future__ import annotations

import difflib
import math
import numbers
import sys
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Literal, Mapping, Sequence

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl import nonlinear as NL

if TYPE_CHECKING:  # torch is imported lazily: `import numerla_dsl` must stay cheap
    import torch

Source = Literal["rule", "otherwise", "fallback"]
ReasonCode = Literal["missing", "nan", "infinite", "out_of_range", "unknown_member", "no_rule", "empty_set", "error"]

# Index of each reason code in `BatchDecision.reason_index` (0 means "no fallback").
REASON_CODES: tuple[str, ...] = (
    "",
    "missing",
    "nan",
    "infinite",
    "out_of_range",
    "unknown_member",
    "no_rule",
    "empty_set",
    "error",
)
_OUT_OF_SPACE_CODES = frozenset({"missing", "nan", "infinite", "out_of_range", "unknown_member"})
SOURCES: tuple[str, ...] = ("rule", "otherwise", "fallback")

_U = 2.0**-53  # unit roundoff of float64
_TINY = 2.0**-1000  # absolute slack for underflow in products


# ----------------------------------------------------------------------------------------------
# Decisions
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class Decision:
    """The allowed set for one mode, and where it came from."""

    rule: str | None  # deciding rule's name; None for otherwise / fallback
    index: int | None  # its position in ir.rules
    source: Source
    reason: str | None  # why the fallback applied (human text, names the variable and value)
    reason_code: str | None  # see REASON_CODES
    out_of_space: bool  # rule 1 of the contract fired: a novel-mode candidate (for SSCA)
    masks: dict[str, np.ndarray]  # each discrete control: bool mask over its choices
    intervals: dict[str, tuple[float, float]]  # each interval control: closure [lo, hi]
    interval_open: dict[str, tuple[bool, bool]] = field(default_factory=dict)  # strict ends

    def allows(self, control: str, value: float) -> bool:
        """Whether `value` lies in the allowed interval of the continuous `control`.

        (A discrete control needs its choice list: use `Ruleset.allows`.)
        """
        if control not in self.intervals:
            raise ValueError(f"{control!r} is not an interval control of this decision; use Ruleset.allows")
        lo, hi = self.intervals[control]
        lo_open, hi_open = self.interval_open.get(control, (False, False))
        v = float(value)
        return (lo < v if lo_open else lo <= v) and (v < hi if hi_open else v <= hi)

    @classmethod
    def of_rule(cls, ir: I.RulesetIR, index: int | None, masks: dict[str, np.ndarray],
                intervals: dict[str, tuple[float, float]],
                interval_open: dict[str, tuple[bool, bool]]) -> "Decision":
        """The decision of rule `index` of `ir`, or of `otherwise` when `index` is None."""
        return cls(
            rule=None if index is None else ir.rules[index].name,
            index=index,
            source="otherwise" if index is None else "rule",
            reason=None,
            reason_code=None,
            out_of_space=False,
            masks=masks,
            intervals=intervals,
            interval_open=interval_open,
        )

    @classmethod
    def of_fallback(cls, code: str, reason: str, masks: dict[str, np.ndarray],
                    intervals: dict[str, tuple[float, float]]) -> "Decision":
        """The fallback's decision (its allowed set is exactly the fallback value), with the reason."""
        return cls(
            rule=None,
            index=None,
            source="fallback",
            reason=reason,
            reason_code=code,
            out_of_space=code in _OUT_OF_SPACE_CODES,
            masks=masks,
            intervals=intervals,
            interval_open={k: (False, False) for k in intervals},
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready view (masks as lists of bools)."""
        return {
            "rule": self.rule,
            "index": self.index,
            "source": self.source,
            "reason": self.reason,
            "reason_code": self.reason_code,
            "out_of_space": self.out_of_space,
            "masks": {k: [bool(b) for b in v] for k, v in self.masks.items()},
            "intervals": {k: [lo, hi] for k, (lo, hi) in self.intervals.items()},
            "interval_open": {k: [a, b] for k, (a, b) in self.interval_open.items()},
        }


@dataclass(eq=False)
class BatchDecision:
    """`decide_batch` for N modes, as arrays (row i is mode i)."""

    rule_index: np.ndarray  # int: rule position, -1 otherwise, -2 fallback
    reason_index: np.ndarray  # int8 index into REASON_CODES (0: no fallback)
    out_of_space: np.ndarray  # bool
    masks: dict[str, np.ndarray]  # (N, n_choices) bool
    intervals: dict[str, np.ndarray]  # (N, 2) float
    interval_open: dict[str, np.ndarray]  # (N, 2) bool
    bad_column: np.ndarray  # int: first out-of-space column, -1 if none
    _ruleset: "Ruleset"
    _modes: np.ndarray

    def __len__(self) -> int:
        return int(self.rule_index.shape[0])

    @property
    def source(self) -> np.ndarray:
        """'rule' / 'otherwise' / 'fallback' per mode."""
        code = np.where(self.rule_index >= 0, 0, np.where(self.rule_index == -1, 1, 2))
        return np.asarray(SOURCES)[code]

    @property
    def reason_code(self) -> np.ndarray:
        """The reason code per mode ('' when no fallback applied)."""
        return np.asarray(REASON_CODES)[self.reason_index]

    @property
    def rule(self) -> np.ndarray:
        """The deciding rule's name per mode (None for otherwise / fallback), as an object array."""
        names = np.asarray([r.name for r in self._ruleset.ir.rules] + [None, None], dtype=object)
        return names[self.rule_index]

    def decision(self, i: int) -> Decision:
        """The full `Decision` (with the reason text) for mode i."""
        return self._ruleset.decide(self._modes[i])


@dataclass(frozen=True)
class FailedConjunct:
    """Why an earlier rule did not decide: the first conjunct of its `when` that is false."""

    rule: str
    index: int
    text: str | None
    span: I.Span | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "rule": self.rule,
            "index": self.index,
            "text": self.text,
            "span": None if self.span is None else self.span.model_dump(),
        }


@dataclass(frozen=True)
class Explanation:
    decision: Decision
    failed: list[FailedConjunct]  # every rule tried before the deciding one, in order

    def to_dict(self) -> dict[str, Any]:
        return {"decision": self.decision.to_dict(), "failed": [f.to_dict() for f in self.failed]}


# ----------------------------------------------------------------------------------------------
# Reading a mode (shared by the compiled slow path and the interpreter: same checks, same texts)
# ----------------------------------------------------------------------------------------------

_MISSING = object()
# Exact-valued scalar types a real mode value may come as (converted to float64 first; huge ints
# overflow and go to the full check).
_NUMBER_TYPES = frozenset({int, np.float64, np.float32, np.float16, np.int64, np.int32, np.int16, np.int8})


def _fmt_q(q: Fraction) -> str:
    return str(q.numerator) if q.denominator == 1 else repr(float(q)) if float(q) == q else str(q)


def reason_text(code: str, var: I.RealVar | I.EnumVar | None, value: Any = None, rule: str | None = None, control: str | None = None) -> str:
    """The human reason for a fallback; names the variable and its value."""
    if code == "missing":
        return f"mode variable {var.name!r} is missing"
    if code == "nan":
        return f"mode variable {var.name!r} is NaN"
    if code == "infinite":
        return f"mode variable {var.name!r} is {value!r}, not finite"
    if code == "out_of_range":
        assert isinstance(var, I.RealVar)
        return f"mode variable {var.name!r} = {value!r} is outside its range [{_fmt_q(var.lo)}, {_fmt_q(var.hi)}]"
    if code == "unknown_member":
        assert isinstance(var, I.EnumVar)
        return f"mode variable {var.name!r} = {value!r} is not a member of {{{', '.join(var.members)}}}"
    if code == "no_rule":
        return "no rule matches this mode and there is no otherwise"
    if code == "empty_set":
        return f"{rule} allows nothing for {control!r} in this mode"
    return "internal error"


def read_value(var: I.RealVar | I.EnumVar, raw: Any) -> tuple[float | int | None, str | None]:
    """Check one raw value: (float for a real / member index for an enum, None) or (None, reason code).

    Raises ValueError for a value of the wrong type (a programmer error, not an out-of-space mode).
    """
    if raw is _MISSING or raw is None:
        return None, "missing"
    if isinstance(var, I.RealVar):
        if isinstance(raw, str) or not isinstance(raw, (numbers.Real, np.bool_)):
            raise ValueError(f"mode variable {var.name!r} is real; got {type(raw).__name__} {raw!r}")
        try:
            x = float(raw)
        except OverflowError:  # a huge int or Fraction
            return None, "out_of_range"
        if x != x:
            return None, "nan"
        if x in (math.inf, -math.inf):
            return None, "infinite"
        fx = Fraction(x)
        if not (var.lo <= fx <= var.hi):
            return None, "out_of_range"
        return x, None
    if isinstance(raw, str):
        try:
            return var.members.index(raw), None
        except ValueError:
            return None, "unknown_member"
    if not isinstance(raw, (numbers.Real, np.bool_)):
        raise ValueError(
            f"mode variable {var.name!r} is an enumeration; got {type(raw).__name__} {raw!r}"
            " (give a member name or its index)"
        )
    try:
        x = float(raw)
    except OverflowError:
        return None, "unknown_member"
    if x != x:
        return None, "nan"
    if x in (math.inf, -math.inf):
        return None, "infinite"
    if x != int(x) or not (0 <= x < len(var.members)):
        return None, "unknown_member"
    return int(x), None


def raw_values(mode_vars: Sequence[I.RealVar | I.EnumVar], mode: Any) -> list[Any]:
    """The raw values in declaration order (`_MISSING` for absent keys); ValueError on a bad shape."""
    names = [v.name for v in mode_vars]
    if isinstance(mode, Mapping):
        unknown = [k for k in mode if k not in names]
        if unknown:
            k = unknown[0]
            close = [n for n in names if n.lower() == str(k).lower()] or difflib.get_close_matches(str(k), names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(names)}"
            raise ValueError(f"unknown mode variable {k!r}{hint}")
        return [mode.get(n, _MISSING) for n in names]
    if isinstance(mode, np.ndarray):
        if mode.ndim != 1:
            raise ValueError(
                f"a single mode must be 1-D with {len(names)} values; got shape {mode.shape}"
                " (use decide_batch for a batch)"
            )
        if mode.dtype.kind not in "biuf":
            raise ValueError(f"a mode vector must be numeric; got dtype {mode.dtype}")
        mode = mode.tolist()
    if isinstance(mode, (str, bytes)) or not isinstance(mode, Sequence):
        raise ValueError(f"a mode is a mapping or a sequence of {len(names)} values; got {type(mode).__name__}")
    if len(mode) != len(names):
        raise ValueError(
            f"a mode vector needs {len(names)} values in declaration order ({', '.join(names)}); got {len(mode)}"
        )
    return list(mode)


# ----------------------------------------------------------------------------------------------
# Exact comparisons of floats with rationals
# ----------------------------------------------------------------------------------------------


def float_threshold(t: Fraction, op: str) -> tuple[str, float] | bool:
    """(op', f) such that, for every finite float x, `x op t` (exact) equals `x op' f` (float).

    f = float(t) is correctly rounded, so no float lies strictly between f and t; only x == f needs
    the exact comparison of f with t, which is decided here once (on integers: a Fraction comparison
    with a float costs ten times more, and a 1000-rule file has tens of thousands of thresholds).
    A t beyond the float range gives a constant.
    """
    try:
        f = float(t)
    except OverflowError:
        return (op in ("<", "<=")) == (t > 0)
    n, d = f.as_integer_ratio()
    a, b = n * t.denominator, t.numerator * d  # f - t has the sign of a - b
    if op == ">":
        return (">=" if a > b else ">", f)
    if op == ">=":
        return (">=" if a >= b else ">", f)
    if op == "<":
        return ("<=" if a < b else "<", f)
    if op == "<=":
        return ("<=" if a <= b else "<", f)
    raise AssertionError(op)


# ----------------------------------------------------------------------------------------------
# Compilation: atoms ("rows"), guards in negation normal form, DNF
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Row:
    """The atom `sum(coeffs) + const > 0` (strict) or `>= 0`, over real mode positions."""

    coeffs: tuple[tuple[int, Fraction], ...]
    const: Fraction
    strict: bool

    def exact(self, xs: Sequence[float]) -> bool:
        v = self.const + sum(c * Fraction(xs[p]) for p, c in self.coeffs)
        return v > 0 if self.strict else v >= 0


@dataclass(frozen=True)
class _PolyAtom:
    """(v2) The atom `expr > 0` (strict) or `>= 0` for a polynomial / piecewise `expr`: evaluated in
    float with the a-priori error bound `eps` (see `nonlinear`), exactly where |value| <= eps
    (`eps` None: always exactly, the magnitudes are too large for a safe float path)."""

    expr: I.Poly
    strict: bool
    names: tuple[str, ...]  # mode variable names by position (for the exact path)
    eps: float | None

    def exact(self, xs: Sequence[float]) -> bool:
        point = {n: Fraction(x) for n, x in zip(self.names, xs) if n is not None}
        v = NL.exact(self.expr, point)
        return v > 0 if self.strict else v >= 0


_ONE, _MINUS_ONE = Fraction(1), Fraction(-1)
_ORDER_OPS = frozenset(("<", "<=", ">", ">="))

# NNF trees: ("row", id) | ("poly", id) | ("enum", pos, frozenset) | ("const", bool) | ("and", [..]) | ("or", [..])
_Tree = tuple




class _Compiler:
    def __init__(self, ir: I.RulesetIR):
        self.ir = ir
        self.names = [v.name for v in ir.mode]
        self.pos = {v.name: i for i, v in enumerate(ir.mode)}
        self.vars = {v.name: v for v in ir.mode}
        self.rows: list[_Row] = []
        self.row_ids: dict[tuple, int] = {}
        self.polys: list[_PolyAtom] = []
        self.poly_ids: dict[tuple[str, bool], int] = {}
        self.real_names = tuple(v.name if isinstance(v, I.RealVar) else None for v in ir.mode)
        # |x| <= mag[p] for every in-space mode, for the error bounds of multi-variable rows.
        self.mag = [
            float(max(abs(v.lo), abs(v.hi))) * (1 + 4 * _U) if isinstance(v, I.RealVar) else 0.0
            for v in ir.mode
        ]

    # -- linear forms --------------------------------------------------------------------------
    def linear(self, lin: I.Linear, where: str) -> tuple[dict[int, Fraction], Fraction]:
        coeffs: dict[int, Fraction] = {}
        for name, c in lin.coeffs.items():
            var = self.vars.get(name)
            if var is None:
                raise ValueError(f"{where}: unknown mode variable {name!r}")
            if not isinstance(var, I.RealVar):
                raise ValueError(f"{where}: {name!r} is an enumeration, not a real variable")
            if c != 0:
                p = self.pos[name]
                coeffs[p] = coeffs[p] + c if p in coeffs else Fraction(c)
        const = lin.const if type(lin.const) is Fraction else Fraction(lin.const)
        return {p: c for p, c in coeffs.items() if c != 0}, const

    def _one_row(self, p: int, up: bool, const: Fraction, strict: bool) -> _Tree:
        """The row `x_p + const > 0` (`up`) or `-x_p + const > 0` (or >= 0), already canonical."""
        op = (">" if strict else ">=") if up else ("<" if strict else "<=")
        th = float_threshold(-const if up else const, op)
        if isinstance(th, bool):  # beyond the float range: a constant
            return ("const", th)
        key = (((p, 1 if up else -1, 1),), const.numerator, const.denominator, strict)
        rid = self.row_ids.get(key)
        if rid is None:
            rid = self.row_ids[key] = len(self.rows)
            self.rows.append(_Row(((p, _ONE if up else _MINUS_ONE),), const, strict))
        return ("row", rid)

    def row(self, coeffs: dict[int, Fraction], const: Fraction, strict: bool) -> _Tree:
        """The atom `coeffs.x + const > 0` (or >= 0), registered once; constant atoms fold."""
        if not coeffs:
            return ("const", const > 0 if strict else const >= 0)
        items = sorted(coeffs.items())
        first = items[0][1]
        if not (first.denominator == 1 and (first.numerator == 1 or first.numerator == -1)):
            scale = abs(first)  # a positive scale keeps the sign: canonical key for sharing
            items = [(p, c / scale) for p, c in items]
            const = const / scale
        items = tuple(items)
        if len(items) == 1:
            up = items[0][1].numerator > 0  # the coefficient is +1 or -1 now
            op = (">" if strict else ">=") if up else ("<" if strict else "<=")
            th = float_threshold(-const if up else const, op)
            if isinstance(th, bool):  # beyond the float range: a constant
                return ("const", th)
        # Keyed on integers: hashing Fractions (a modular inverse each) was a tenth of compiling.
        key = (tuple((p, c.numerator, c.denominator) for p, c in items), const.numerator, const.denominator, strict)
        rid = self.row_ids.get(key)
        if rid is None:
            rid = self.row_ids[key] = len(self.rows)
            self.rows.append(_Row(items, const, strict))
        return ("row", rid)

    def check_poly(self, e: I.Poly, where: str) -> None:
        for n in NL.variables(e):
            var = self.vars.get(n)
            if var is None:
                raise ValueError(f"{where}: unknown mode variable {n!r}")
            if not isinstance(var, I.RealVar):
                raise ValueError(f"{where}: {n!r} is an enumeration, not a real variable")

    def poly_row(self, t: "NL.Term", strict: bool) -> _Tree:
        """The atom `t > 0` (or >= 0) for a non-linear polynomial, registered once."""
        if t.is_linear:  # it cancelled down to a linear form
            lin = t.to_ir()
            coeffs, const = self.linear(lin, "comparison")  # type: ignore[arg-type]
            return self.cmp(coeffs, const, ">" if strict else ">=")
        e = t.to_poly()
        key = (NL.text(e), strict)
        pid = self.poly_ids.get(key)
        if pid is None:
            got = NL.float_error(e, {n: self.mag[i] for i, n in enumerate(self.real_names) if n is not None})
            pid = self.poly_ids[key] = len(self.polys)
            self.polys.append(_PolyAtom(e, strict, self.real_names, None if got is None else got[1]))
        return ("poly", pid)

    def poly_cmp(self, t: "NL.Term", op: str) -> _Tree:
        """`t OP 0` for a polynomial term."""
        neg = t.scaled(_MINUS_ONE)
        if op == ">":
            return self.poly_row(t, True)
        if op == ">=":
            return self.poly_row(t, False)
        if op == "<":
            return self.poly_row(neg, True)
        if op == "<=":
            return self.poly_row(neg, False)
        if op == "==":
            return _and([self.poly_row(t, False), self.poly_row(neg, False)])
        if op == "!=":
            return _or([self.poly_row(t, True), self.poly_row(neg, True)])
        raise ValueError(f"unknown comparison {op!r}")

    def expr_cmp(self, e: I.Expr, op: str, where: str, minus_from: Fraction | None = None) -> _Tree:
        """`e OP 0`, or with `minus_from` v: `v - e OP 0` (a choice against a moving bound)."""
        if isinstance(e, I.Poly):
            self.check_poly(e, where)
            t = NL.term_of(e)
            if minus_from is not None:
                t = NL.Term.number(minus_from).plus(t, -1)
            return self.poly_cmp(t, op)
        coeffs, const = self.linear(e, where)
        if minus_from is not None:
            coeffs, const = {p: -c for p, c in coeffs.items()}, Fraction(minus_from) - const
        return self.cmp(coeffs, const, op)

    def cmp(self, coeffs: dict[int, Fraction], const: Fraction, op: str) -> _Tree:
        if len(coeffs) == 1 and op in _ORDER_OPS:
            # One variable: `c x + const OP 0` as the canonical row `+-x + k > 0` (or >= 0) directly,
            # without the negated copies the general path builds for `<` and `<=`.
            (p, c), = coeffs.items()
            flip = op == "<" or op == "<="
            unit = c.denominator == 1 and (c.numerator == 1 or c.numerator == -1)
            k = const if unit else const / abs(c)
            up = (c.numerator > 0) != flip
            return self._one_row(p, up, -k if flip else k, op == ">" or op == "<")
        if op == ">":
            return self.row(coeffs, const, True)
        if op == ">=":
            return self.row(coeffs, const, False)
        neg = {p: -c for p, c in coeffs.items()}
        if op == "<":
            return self.row(neg, -const, True)
        if op == "<=":
            return self.row(neg, -const, False)
        if op == "==":
            return _and([self.row(coeffs, const, False), self.row(neg, -const, False)])
        if op == "!=":
            return _or([self.row(coeffs, const, True), self.row(neg, -const, True)])
        raise ValueError(f"unknown comparison {op!r}")

    # -- guards --------------------------------------------------------------------------------
    def nnf(self, p: Any, positive: bool = True) -> _Tree:
        if isinstance(p, I.Const):
            return ("const", p.value == positive)
        if isinstance(p, I.Cmp):
            return self.expr_cmp(p.expr, p.op if positive else I.NEGATED[p.op], p.text or "comparison")
        if isinstance(p, I.EnumIn):
            var = self.vars.get(p.var)
            if not isinstance(var, I.EnumVar):
                raise ValueError(f"{p.text or 'enum test'}: {p.var!r} is not an enumerated mode variable")
            unknown = [m for m in p.members if m not in var.members]
            if unknown:
                raise ValueError(f"{p.text or 'enum test'}: {unknown[0]!r} is not a member of {p.var!r}")
            idx = frozenset(var.members.index(m) for m in p.members)
            if not positive:
                idx = frozenset(range(len(var.members))) - idx
            if not idx:
                return ("const", False)
            if len(idx) == len(var.members):
                return ("const", True)
            return ("enum", self.pos[p.var], idx)
        if isinstance(p, I.And):
            kids = [self.nnf(a, positive) for a in p.args]
            return _and(kids) if positive else _or(kids)
        if isinstance(p, I.Or):
            kids = [self.nnf(a, positive) for a in p.args]
            return _or(kids) if positive else _and(kids)
        if isinstance(p, I.Not):
            return self.nnf(p.arg, not positive)
        if isinstance(p, (I.CtlCmp, I.CtlIn)):
            raise ValueError(f"{p.text or 'a control test'}: actions and params may not appear in a `when`")
        raise ValueError(f"unknown predicate node {type(p).__name__}")


def _and(kids: list[_Tree]) -> _Tree:
    out: list[_Tree] = []
    for k in kids:
        if k[0] == "const":
            if not k[1]:
                return ("const", False)
            continue
        out.extend(k[1] if k[0] == "and" else [k])
    if not out:
        return ("const", True)
    return out[0] if len(out) == 1 else ("and", out)


def _or(kids: list[_Tree]) -> _Tree:
    out: list[_Tree] = []
    for k in kids:
        if k[0] == "const":
            if k[1]:
                return ("const", True)
            continue
        out.extend(k[1] if k[0] == "or" else [k])
    if not out:
        return ("const", False)
    return out[0] if len(out) == 1 else ("or", out)


_DNF_LIMIT = 512  # conjuncts per guard; beyond this the batch path evaluates the tree instead


def _dnf(tree: _Tree, lit: dict[tuple, int]) -> list[frozenset[int]] | None:
    """The guard as a list of conjunctions of literal ids (None when it would exceed _DNF_LIMIT)."""
    kind = tree[0]
    if kind == "const":
        return [frozenset()] if tree[1] else []
    if kind in ("row", "enum", "poly"):
        return [frozenset([lit[_lit_key(tree)]])]
    parts = [_dnf(k, lit) for k in tree[1]]
    if any(p is None for p in parts):
        return None
    if kind == "or":
        out = list(dict.fromkeys(c for p in parts for c in p))
        return out if len(out) <= _DNF_LIMIT else None
    acc: list[frozenset[int]] = [frozenset()]
    for p in parts:
        acc = list(dict.fromkeys(a | c for a in acc for c in p))
        if len(acc) > _DNF_LIMIT:
            return None
    return acc


def _lit_key(tree: _Tree) -> tuple:
    return (tree[0], tree[1]) if tree[0] in ("row", "poly") else ("enum", tree[1], tree[2])


def _walk_literals(tree: _Tree, out: dict[tuple, int]) -> None:
    if tree[0] in ("row", "enum", "poly"):
        out.setdefault(_lit_key(tree), len(out))
    elif tree[0] in ("and", "or"):
        for k in tree[1]:
            _walk_literals(k, out)


# ----------------------------------------------------------------------------------------------
# Allowed sets
# ----------------------------------------------------------------------------------------------


@dataclass
class _DiscretePlan:
    """A discrete control in one allowed set: a static mask and, per choice, atoms that must hold."""

    static: np.ndarray  # bool (n_choices,)
    dynamic: list[tuple[int, list[_Tree]]]  # (choice index, atoms that must all hold)


@dataclass
class _Side:
    """One moving lower or upper bound of an interval control: value = coeffs.x + const, or (v2)
    the value of the non-linear `poly` (then coeffs is empty and const 0)."""

    coeffs: dict[int, Fraction]
    const: Fraction
    strict: bool
    poly: I.Poly | None = None

    def exact(self, xs: Sequence[float], names: Sequence[str | None]) -> Fraction:
        if self.poly is not None:
            return NL.exact(self.poly, {n: Fraction(x) for n, x in zip(names, xs) if n is not None})
        return self.const + sum(c * Fraction(xs[p]) for p, c in self.coeffs.items())

    def term(self, names: Sequence[str | None]) -> "NL.Term":
        if self.poly is not None:
            return NL.term_of(self.poly)
        out = NL.Term.number(self.const)
        for p, c in self.coeffs.items():
            out = out.plus(NL.Term.var(names[p]).scaled(c))  # type: ignore[arg-type]
        return out


@dataclass
class _IntervalPlan:
    lo: Fraction
    lo_open: bool
    hi: Fraction
    hi_open: bool
    lowers: list[_Side]  # moving lower bounds
    uppers: list[_Side]
    nonempty: list[_Tree]  # atoms that must all hold for the set to be non-empty
    static_empty: bool


@dataclass
class _AllowPlan:
    label: str  # "rule 'walk'" / "otherwise"
    discrete: dict[str, _DiscretePlan]
    intervals: dict[str, _IntervalPlan]

    @property
    def is_static(self) -> bool:
        return not any(d.dynamic for d in self.discrete.values()) and not any(
            i.lowers or i.uppers for i in self.intervals.values()
        )


def _plan_allow(comp: _Compiler, allow: I.AllowSet, label: str) -> _AllowPlan:
    ir = comp.ir
    by_control: dict[str, list[Any]] = {c.name: [] for c in ir.controls}
    for con in allow.constraints:
        if con.control not in by_control:
            raise ValueError(f"{label}: unknown control {con.control!r}")
        by_control[con.control].append(con)
    discrete: dict[str, _DiscretePlan] = {}
    intervals: dict[str, _IntervalPlan] = {}
    for ctl in ir.controls:
        cons = by_control[ctl.name]
        if isinstance(ctl, I.Interval):
            intervals[ctl.name] = _plan_interval(comp, ctl, cons, label)
            continue
        choices = list(ctl.choices)
        static = np.ones(len(choices), dtype=bool)
        per_choice: dict[int, list[_Tree]] = {}
        for con in cons:
            if isinstance(con, I.Member):
                vals = [_as_choice(ctl, v, label) for v in con.values]
                static &= np.array([c in vals for c in choices], dtype=bool)
                continue
            if isinstance(ctl, I.SymbolicChoice):
                raise ValueError(f"{label}: {ctl.name!r} is symbolic; it cannot be compared with a number")
            for k, v in enumerate(choices):
                # v OP bound(x)  <=>  (v - bound(x)) OP 0
                atom = comp.expr_cmp(con.bound, con.op, label, minus_from=Fraction(v))
                per_choice.setdefault(k, []).append(atom)
        dynamic: list[tuple[int, list[_Tree]]] = []
        for k, atoms in per_choice.items():
            tree = _and(atoms)
            if tree == ("const", False):
                static[k] = False
            elif tree != ("const", True) and static[k]:
                dynamic.append((k, [tree]))
        discrete[ctl.name] = _DiscretePlan(static, dynamic)
    return _AllowPlan(label, discrete, intervals)


def _as_choice(ctl: I.NumericChoice | I.SymbolicChoice, v: Fraction | str, label: str) -> Fraction | str:
    if isinstance(ctl, I.NumericChoice):
        if isinstance(v, str):
            raise ValueError(f"{label}: {ctl.name!r} is numeric; got {v!r}")
        return Fraction(v)
    if not isinstance(v, str):
        raise ValueError(f"{label}: {ctl.name!r} is symbolic; got {v}")
    return v


def _plan_interval(comp: _Compiler, ctl: I.Interval, cons: list[Any], label: str) -> _IntervalPlan:
    lo, hi = Fraction(ctl.lo), Fraction(ctl.hi)
    lo_open = hi_open = False
    lowers: list[_Side] = []
    uppers: list[_Side] = []
    for con in cons:
        if isinstance(con, I.Member):
            if len(con.values) != 1 or isinstance(con.values[0], str):
                raise ValueError(f"{label}: {ctl.name!r} is an interval; only `== NUMBER` can restrict it to a point")
            op, coeffs, const, poly = "==", {}, Fraction(con.values[0]), None
        elif isinstance(con.bound, I.Poly):
            comp.check_poly(con.bound, label)
            op, coeffs, const, poly = con.op, {}, Fraction(0), con.bound
        else:
            op, poly = con.op, None
            coeffs, const = comp.linear(con.bound, label)
        sides = []
        if op in ("<", "<=", "=="):
            sides.append(("hi", op == "<"))
        if op in (">", ">=", "=="):
            sides.append(("lo", op == ">"))
        for side, strict in sides:
            if coeffs or poly is not None:
                (uppers if side == "hi" else lowers).append(_Side(coeffs, const, strict, poly))
            elif side == "hi":
                if const < hi or (const == hi and strict):
                    hi_open = strict if const < hi else True
                    hi = const
            else:
                if const > lo or (const == lo and strict):
                    lo_open = strict if const > lo else True
                    lo = const
    static_empty = lo > hi or (lo == hi and (lo_open or hi_open))
    # Non-empty iff every lower bound is below every upper bound (strictly if either end is open).
    nonempty: list[_Tree] = []
    for L in lowers + [None]:
        for U in uppers + [None]:
            if L is None and U is None:
                continue
            if (L is not None and L.poly is not None) or (U is not None and U.poly is not None):
                names = comp.real_names
                lt = L.term(names) if L else NL.Term.number(lo)
                ut = U.term(names) if U else NL.Term.number(hi)
                nonempty.append(comp.poly_row(ut.plus(lt, -1), (L.strict if L else lo_open) or (U.strict if U else hi_open)))
                continue
            lc, lk, ls = (L.coeffs, L.const, L.strict) if L else ({}, lo, lo_open)
            uc, uk, us = (U.coeffs, U.const, U.strict) if U else ({}, hi, hi_open)
            diff = dict(uc)
            for p, c in lc.items():
                diff[p] = diff.get(p, Fraction(0)) - c
            diff = {p: c for p, c in diff.items() if c != 0}
            nonempty.append(comp.row(diff, uk - lk, ls or us))
    tree = _and(nonempty)
    if tree == ("const", False):
        static_empty = True
    return _IntervalPlan(lo, lo_open, hi, hi_open, lowers, uppers, [tree] if tree[0] != "const" else [], static_empty)


@dataclass(frozen=True)
class Lowered:
    """`Ruleset.lowered()`: the rule file as the compiled evaluators see it (for code generators).

    `rows[i]` is the atom `sum(c * x[p] for p, c in coeffs) + const > 0` (`>= 0` unless strict);
    a guard is an NNF tree of `("row", i)`, `("enum", column, member indices)`, `("const", bool)`,
    `("and", [...])`, `("or", [...])`; a plan is a rule's (or otherwise's) allowed set; `eps(row)`
    bounds the float error of a row's value at in-space modes."""

    rows: tuple[_Row, ...]
    guards: tuple[_Tree, ...]
    plans: tuple[_AllowPlan, ...]
    otherwise: _AllowPlan | None
    fallback_masks: dict[str, np.ndarray]
    fallback_intervals: dict[str, tuple[float, float]]
    eps: Any  # Callable[[_Row], float]
    polys: tuple[_PolyAtom, ...] = ()  # (v2) guard trees may hold ("poly", i): the atom polys[i]


# ----------------------------------------------------------------------------------------------
# The compiled function
# ----------------------------------------------------------------------------------------------


class Ruleset:
    """The compiled SSC function of one rule file (see the module doc for the exactness argument)."""

    ir: I.RulesetIR
    mode_names: list[str]

    def __init__(self, ir: I.RulesetIR, *, lazy: bool = False):
        """`lazy`: generate each rule's code for a mode-dependent allowed set on the first decision
        by that rule (the same code; a one-off cost at that decision). For one-shot users that
        decide a few modes (the analyses' replays); a monitor keeps the default, all code up front."""
        self.ir = ir
        self.mode_names = [v.name for v in ir.mode]
        self._lazy = lazy
        self._compile()

    # -- construction / serialisation ---------------------------------------------------------
    @classmethod
    def from_ir(cls, ir: I.RulesetIR, *, lazy: bool = False) -> "Ruleset":
        return cls(ir, lazy=lazy)

    def to_json(self) -> str:
        return self.ir.model_dump_json(indent=2)

    @classmethod
    def from_json(cls, text: str | bytes) -> "Ruleset":
        """Load `numerla compile` output; ValueError (pydantic's ValidationError) on bad JSON."""
        return cls(I.RulesetIR.model_validate_json(text))

    def __repr__(self) -> str:
        return f"Ruleset({self.ir.name!r}, {len(self.ir.rules)} rules, mode={self.mode_names})"

    # -- public evaluation --------------------------------------------------------------------
    def decide(self, mode: Mapping[str, float | str | int] | Sequence[float] | np.ndarray) -> Decision:
        """The decision for one mode (a mapping, or a vector in declaration order).

        Values outside the mode space give the fallback with a reason; a wrong shape, an unknown
        name or a value of the wrong type raises ValueError.
        """
        t = type(mode)
        if t is dict:
            return self._fast_map(mode)
        if t is list or t is tuple:
            return self._fast_vec(mode)
        if isinstance(mode, np.ndarray) and mode.ndim == 1 and mode.dtype.kind in "biuf":
            return self._fast_vec(mode.tolist())
        return self._slow(mode)

    def explain(self, mode: Mapping[str, Any] | Sequence[float] | np.ndarray) -> Explanation:
        """The decision plus, for each rule tried before the deciding one, its first failed conjunct."""
        from numerla_dsl.interpreter import Interpreter

        decision = self.decide(mode)
        failed: list[FailedConjunct] = []
        if not decision.out_of_space:
            interp = Interpreter(self.ir)
            values = interp.read(mode)
            assert not isinstance(values, Decision)
            stop = decision.index if decision.source == "rule" else len(self.ir.rules)
            if decision.reason_code == "empty_set":
                stop = interp.deciding_index(values)
            for i, rule in enumerate(self.ir.rules[:stop]):
                node = interp.first_failed(rule.when, values)
                failed.append(FailedConjunct(rule.name, i, _node_text(node), getattr(node, "span", None) or rule.span))
        return Explanation(decision, failed)

    def allows(self, decision: Decision, control: str, value: float | str) -> bool:
        """Whether `value` of `control` is in `decision`'s allowed set."""
        ctl = self._controls.get(control)
        if ctl is None:
            raise ValueError(f"unknown control {control!r}; known: {', '.join(self._controls)}")
        if isinstance(ctl, I.Interval):
            return decision.allows(control, value)
        try:
            k = self.choice_index(control, value)
        except ValueError:
            return False
        return bool(decision.masks[control][k])

    def choice_index(self, control: str, value: float | str) -> int:
        """Position of `value` among a discrete control's choices (ValueError when it is not one)."""
        ctl = self._controls.get(control)
        if ctl is None or isinstance(ctl, I.Interval):
            raise ValueError(f"{control!r} is not a discrete control")
        for k, c in enumerate(ctl.choices):
            if isinstance(ctl, I.SymbolicChoice):
                hit = c == value
            elif isinstance(value, str):
                hit = False
            elif isinstance(value, float):
                # A float stands for the decimal it was written as: 0.1 is the choice 1/10.
                hit = float(c) == value
            else:
                hit = c == Fraction(value)
            if hit:
                return k
        raise ValueError(f"{value!r} is not a choice of {control!r}")

    def lowered(self) -> "Lowered":
        """The compiled form that the code generators (`numerla_dsl.target`: C, ONNX) translate, so
        that every target decides from the same rows, guard trees and allowed-set plans as this one."""
        return Lowered(
            rows=tuple(self._comp.rows),
            guards=tuple(self._guards),
            plans=tuple(self._plans),
            otherwise=self._other_plan,
            fallback_masks=dict(self._fallback_masks),
            fallback_intervals=dict(self._fallback_intervals),
            eps=self._eps,
            polys=tuple(self._comp.polys),
        )

    # -- compilation ----------------------------------------------------------------------------
    def _compile(self) -> None:
        ir = self.ir
        self._is_real = [isinstance(v, I.RealVar) for v in ir.mode]
        self._real_names = frozenset(v.name for v in ir.mode if isinstance(v, I.RealVar))
        comp = _Compiler(ir)
        self._comp = comp
        self._controls = {c.name: c for c in ir.controls}
        if len(self._controls) != len(ir.controls):
            raise ValueError("duplicate control names")
        if len(set(self.mode_names)) != len(self.mode_names):
            raise ValueError("duplicate mode variable names")
        self._fallback_masks, self._fallback_intervals = self._fallback_sets()
        self._guards = [comp.nnf(r.when) for r in ir.rules]
        self._plans = [_plan_allow(comp, r.allow, f"rule {r.name!r}") for r in ir.rules]
        self._other_plan = _plan_allow(comp, ir.otherwise.allow, "otherwise") if ir.otherwise else None
        self._build_single()
        self._batch_built = False  # the batch tables are built on the first batch call (`_batch`)

    def _fallback_sets(self) -> tuple[dict[str, np.ndarray], dict[str, tuple[float, float]]]:
        masks: dict[str, np.ndarray] = {}
        intervals: dict[str, tuple[float, float]] = {}
        values = self.ir.fallback.values
        for ctl in self.ir.controls:
            if ctl.name not in values:
                raise ValueError(f"the fallback gives no value for {ctl.name!r}")
            v = values[ctl.name]
            if isinstance(ctl, I.Interval):
                if isinstance(v, str) or not (ctl.lo <= v <= ctl.hi):
                    raise ValueError(f"the fallback value {v} of {ctl.name!r} is outside [{ctl.lo}, {ctl.hi}]")
                intervals[ctl.name] = (float(v), float(v))
            else:
                k = self.choice_index(ctl.name, v if isinstance(v, str) else Fraction(v))
                m = np.zeros(len(ctl.choices), dtype=bool)
                m[k] = True
                m.flags.writeable = False
                masks[ctl.name] = m
        unknown = set(values) - set(self._controls)
        if unknown:
            raise ValueError(f"the fallback names unknown control {sorted(unknown)[0]!r}")
        return masks, intervals

    def _decided(
        self,
        index: int | None,
        masks: dict[str, np.ndarray],
        intervals: dict[str, tuple[float, float]],
        interval_open: dict[str, tuple[bool, bool]],
    ) -> Decision:
        """The decision of rule `index`, or of `otherwise` when `index` is None."""
        return Decision.of_rule(self.ir, index, masks, intervals, interval_open)

    def _fallback(self, code: str, reason: str) -> Decision:
        return Decision.of_fallback(code, reason, self._fallback_masks, self._fallback_intervals)

    # -- single mode ---------------------------------------------------------------------------
    def _row_code(self, rid: int, env: dict[str, Any]) -> str:
        """A Python boolean expression for row `rid` over locals x0, x1, ... (exact, see module doc)."""
        row = self._comp.rows[rid]
        if len(row.coeffs) == 1:
            p, c = row.coeffs[0]  # c is +1 or -1 (canonical rows)
            up = c.numerator > 0
            t = -row.const if up else row.const
            op = (">" if row.strict else ">=") if up else ("<" if row.strict else "<=")
            th = float_threshold(t, op)
            assert not isinstance(th, bool)  # constant rows were folded at compile time
            return f"(x{p} {th[0]} {th[1]!r})"
        terms = []
        for p, c in row.coeffs:
            cf = float(c)
            terms.append(f"+ x{p}" if cf == 1.0 else f"- x{p}" if cf == -1.0 else f"+ {cf!r}*x{p}")
        expr = " ".join(terms)
        expr = (expr[2:] if expr.startswith("+ ") else expr) + f" + {float(row.const)!r}"
        eps = self._eps(row)
        env[f"_row{rid}"] = row
        args = "(" + ", ".join(f"x{i}" if isinstance(v, I.RealVar) else "0" for i, v in enumerate(self.ir.mode)) + ",)"
        return f"((_r := {expr}) > {eps!r} or (_r >= {-eps!r} and _row{rid}.exact({args})))"

    def _args_tuple(self) -> str:
        return "(" + ", ".join(f"x{i}" if isinstance(v, I.RealVar) else "0" for i, v in enumerate(self.ir.mode)) + ",)"

    def _poly_code(self, pid: int, env: dict[str, Any]) -> str:
        """(v2) A non-linear atom: the float value against its error bound, exactly inside the band."""
        atom = self._comp.polys[pid]
        env[f"_poly{pid}"] = atom
        if atom.eps is None:
            return f"_poly{pid}.exact({self._args_tuple()})"
        pos = self._comp.pos
        expr = NL.py_code(atom.expr, lambda n: f"x{pos[n]}")
        return f"((_r := {expr}) > {atom.eps!r} or (_r >= {-atom.eps!r} and _poly{pid}.exact({self._args_tuple()})))"

    def _eps(self, row: _Row) -> float:
        """A bound on |float(row value) - exact value| for in-space modes, for any summation order."""
        n_real = sum(1 for v in self.ir.mode if isinstance(v, I.RealVar))
        mag = sum(abs(float(c)) * self._comp.mag[p] for p, c in row.coeffs) + abs(float(row.const))
        return 2.0 * (n_real + 4) * _U * mag * (1 + 1e-6) + _TINY

    def _tree_code(self, tree: _Tree, env: dict[str, Any]) -> str:
        kind = tree[0]
        if kind == "const":
            return "True" if tree[1] else "False"
        if kind == "row":
            return self._row_code(tree[1], env)
        if kind == "poly":
            return self._poly_code(tree[1], env)
        if kind == "enum":
            _, p, idx = tree
            if len(idx) == 1:
                return f"(i{p} == {next(iter(idx))})"
            name = f"_set{len(env)}"
            env[name] = idx
            return f"(i{p} in {name})"
        joiner = " and " if kind == "and" else " or "
        return "(" + joiner.join(self._tree_code(k, env) for k in tree[1]) + ")"

    def _static_decision(self, plan: _AllowPlan, index: int | None) -> Decision:
        """The decision of an allowed set that does not move with the mode (or its empty-set fallback)."""
        for ctl in self.ir.controls:  # declaration order: the first empty control is the reason
            name = ctl.name
            if (name in plan.discrete and not plan.discrete[name].static.any()) or (
                name in plan.intervals and plan.intervals[name].static_empty
            ):
                return self._fallback("empty_set", reason_text("empty_set", None, rule=plan.label, control=name))
        masks = {}
        for name, d in plan.discrete.items():
            m = d.static.copy()
            m.flags.writeable = False
            masks[name] = m
        return self._decided(
            index,
            masks,
            {n: (float(iv.lo), float(iv.hi)) for n, iv in plan.intervals.items()},
            {n: (iv.lo_open, iv.hi_open) for n, iv in plan.intervals.items()},
        )

    def _side_code(self, side: _Side) -> str:
        """A float expression for a moving bound, in the same operation order as `_side_values`."""
        if side.poly is not None:
            pos = self._comp.pos
            return NL.py_code(side.poly, lambda n: f"x{pos[n]}")
        expr = repr(float(side.const))
        for p, c in side.coeffs.items():
            expr = f"{float(c)!r}*x{p} + ({expr})"
        return expr

    def _deferred(self, plan: _AllowPlan, k: int, env: dict[str, Any], args: str):
        """A stand-in for `_dynK` that generates and compiles it on its first call, then replaces
        itself in the generated code's globals (later calls go straight to the real function)."""
        def first_call(*xs: Any) -> Decision:
            source = self._plan_code(plan, k, env, args)
            exec(compile(source, f"<numerla ruleset {self.ir.name} rule {k}>", "exec"), env)  # noqa: S102
            return env[f"_dyn{k}"](*xs)

        return first_call

    def _plan_code(self, plan: _AllowPlan, k: int | None, env: dict[str, Any], args: str, tag: str | None = None) -> str:
        """Generate `_dynK(args)`: the allowed set of a plan whose bounds move with the mode.

        Masks depend on the mode only through a few booleans (which moving choices survive), so the
        decisions (discrete only) or their mask dicts (with intervals) are cached by those booleans.
        """
        tag = tag or ("O" if k is None else str(k))
        lines = [f"def _dyn{tag}({args}):"]
        key_parts: list[str] = []
        for j, ctl in enumerate(self.ir.controls):
            name = ctl.name
            empty_name = f"_EMPTY{tag}_{len(env)}"
            env[empty_name] = self._fallback("empty_set", reason_text("empty_set", None, rule=plan.label, control=name))
            if name in plan.discrete:
                d = plan.discrete[name]
                if not d.static.any():
                    lines.append(f"    return {empty_name}")
                    break
                bits = []
                for _, atoms in d.dynamic:
                    var = f"b{len(key_parts) + len(bits)}"
                    lines.append(f"    {var} = {self._tree_code(_and(list(atoms)), env)}")
                    bits.append(var)
                key_parts += bits
                dyn_choices = {c for c, _ in d.dynamic}
                if bits and all(c in dyn_choices for c in np.nonzero(d.static)[0].tolist()):
                    lines.append(f"    if not ({' or '.join(bits)}): return {empty_name}")
                continue
            iv = plan.intervals[name]
            if iv.static_empty:
                lines.append(f"    return {empty_name}")
                break
            if iv.nonempty:
                lines.append(f"    if not {self._tree_code(_and(list(iv.nonempty)), env)}: return {empty_name}")
            if not (iv.lowers or iv.uppers):
                lines.append(f"    lo_{j} = {float(iv.lo)!r}; loo_{j} = {iv.lo_open}; hi_{j} = {float(iv.hi)!r}; hio_{j} = {iv.hi_open}")
                continue
            # Float endpoints; where two candidate endpoints are within their error bounds of each
            # other (a near-tie: which one wins, or whether the end is open, may differ from the
            # exact answer) the interval is recomputed with Fractions.
            lo_vals, hi_vals = [repr(float(iv.lo))], [repr(float(iv.hi))]
            for end, sides, vals in (("l", iv.lowers, lo_vals), ("h", iv.uppers, hi_vals)):
                for i, sd in enumerate(sides):
                    lines.append(f"    v{end}{j}_{i} = {self._side_code(sd)}")
                    vals.append(f"v{end}{j}_{i}")
            tol = repr(self._tie_tolerance(iv))
            pairs = [(a, b) for g in (lo_vals, hi_vals) for ia, a in enumerate(g) for b in g[ia + 1 :]]
            pairs += [(a, b) for a in lo_vals for b in hi_vals if (a, b) != (lo_vals[0], hi_vals[0])]
            env[f"_IV{tag}_{j}"] = iv
            lines.append(f"    if {' or '.join(f'abs({a} - {b}) <= {tol}' for a, b in pairs)}:")
            lines.append(f"        lo_{j}, hi_{j}, loo_{j}, hio_{j} = _exiv(_IV{tag}_{j}, ({args},))")
            lines.append("    else:")
            for end, sides, vals, better in (("lo", iv.lowers, lo_vals, ">"), ("hi", iv.uppers, hi_vals, "<")):
                lines.append(f"        {end}_{j} = {vals[0]}; {end}o_{j} = {getattr(iv, end + '_open')}")
                for sd, v in zip(sides, vals[1:]):
                    lines.append(f"        if {v} {better} {end}_{j}: {end}_{j} = {v}; {end}o_{j} = {sd.strict}")
            env["_exiv"] = self._exact_interval
        else:
            key = "(" + "".join(f"{b}, " for b in key_parts) + ")"
            env[f"_P{tag}"] = plan
            env[f"_C{tag}"] = {}
            rule = None if k is None else self.ir.rules[k].name
            source = "otherwise" if k is None else "rule"
            if not plan.intervals:
                lines.append(f"    key = {key}")
                lines.append(f"    d = _C{tag}.get(key)")
                lines.append(f"    if d is None: d = _C{tag}[key] = _mk(_P{tag}, {k}, key, True)")
                lines.append("    return d")
            else:
                lines.append(f"    key = {key}")
                lines.append(f"    ms = _C{tag}.get(key)")
                lines.append(f"    if ms is None: ms = _C{tag}[key] = _mk(_P{tag}, {k}, key, False)")
                ivj = [(j, c.name) for j, c in enumerate(self.ir.controls) if c.name in plan.intervals]
                ivs = ", ".join(f"{n!r}: (lo_{j}, hi_{j})" for j, n in ivj)
                ops = ", ".join(f"{n!r}: (loo_{j}, hio_{j})" for j, n in ivj)
                lines.append(
                    f"    return _Decision({rule!r}, {k}, {source!r}, None, None, False, ms, {{{ivs}}}, {{{ops}}})"
                )
        env["_mk"] = self._from_key
        env["_Decision"] = Decision
        return "\n".join(lines)

    def _side_err(self, sd: _Side) -> float:
        """A bound on |float value - exact value| of a moving bound, for in-space modes."""
        if sd.poly is not None:
            comp = self._comp
            got = NL.float_error(sd.poly, {n: comp.mag[i] for i, n in enumerate(comp.real_names) if n is not None})
            return math.inf if got is None else got[1]
        mag = sum(abs(float(c)) * self._comp.mag[p] for p, c in sd.coeffs.items()) + abs(float(sd.const))
        return 2.0 * (len(sd.coeffs) + 4) * _U * mag * (1 + 1e-6) + _TINY

    def _tie_tolerance(self, iv: _IntervalPlan) -> float:
        """Two candidate endpoints closer than this may be ordered differently than exactly."""
        errs = [self._side_err(sd) for sd in iv.lowers + iv.uppers]
        errs += [_U * abs(float(iv.lo)), _U * abs(float(iv.hi))]
        return min(2.01 * max(errs) + _TINY, sys.float_info.max)  # (max: every pair is a near-tie)

    def _exact_interval(self, iv: _IntervalPlan, xs: Sequence[float]) -> tuple[float, float, bool, bool]:
        """The interval with Fractions (as the interpreter computes it), at an in-space mode."""
        lo, lo_open, hi, hi_open = iv.lo, iv.lo_open, iv.hi, iv.hi_open
        names = self._comp.real_names
        for sd in iv.lowers:
            b = sd.exact(xs, names)
            if b > lo:
                lo, lo_open = b, sd.strict
            elif b == lo:
                lo_open = lo_open or sd.strict
        for sd in iv.uppers:
            b = sd.exact(xs, names)
            if b < hi:
                hi, hi_open = b, sd.strict
            elif b == hi:
                hi_open = hi_open or sd.strict
        return float(lo), float(hi), lo_open, hi_open

    def _from_key(self, plan: _AllowPlan, index: int | None, key: tuple[bool, ...], whole: bool) -> Any:
        """The masks (or, without intervals, the whole decision) for one combination of moving choices."""
        masks: dict[str, np.ndarray] = {}
        it = iter(key)
        for name, d in plan.discrete.items():
            m = d.static.copy()
            for choice, _ in d.dynamic:
                if not next(it):
                    m[choice] = False
            m.flags.writeable = False
            masks[name] = m
        if not whole:
            return masks
        return self._decided(index, masks, {}, {})

    def _build_single(self) -> None:
        """Generate the single-mode Python functions for this rule file (numbers only, via repr)."""
        ir = self.ir
        env: dict[str, Any] = {"_slow": self._slow}
        args = ", ".join(f"x{i}" if isinstance(v, I.RealVar) else f"i{i}" for i, v in enumerate(ir.mode))
        body = [f"def _core({args}):"]
        dyn: list[str] = []
        # (v2) forbids: their conditions first; where one holds, the decision is the rule's set
        # intersected with theirs (`_forbid_select`, generated once per combination)
        self._forbid_cache: dict[tuple, Any] = {}
        self._forbid_env: dict[str, Any] = {}
        self._args = args
        fsel = ""
        if ir.forbids:
            conds = ", ".join(self._tree_code(self._comp.nnf(f.when), env) for f in ir.forbids)
            body.append(f"    fb = ({conds},)")
            env["_NOFB"] = (False,) * len(ir.forbids)
            env["_fsel"] = self._forbid_select
            fsel = " if fb == _NOFB else _fsel({k}, fb, (" + args + ",))"
        for k, (tree, plan) in enumerate(zip(self._guards, self._plans)):
            cond = self._tree_code(tree, env)
            alt = fsel.format(k=k)
            if plan.is_static:
                env[f"_D{k}"] = self._static_decision(plan, k)
                body.append(f"    if {cond}: return _D{k}{alt}")
            elif self._lazy:
                env[f"_dyn{k}"] = self._deferred(plan, k, env, args)
                body.append(f"    if {cond}: return _dyn{k}({args}){alt}")
            else:
                dyn.append(self._plan_code(plan, k, env, args))
                body.append(f"    if {cond}: return _dyn{k}({args}){alt}")
        alt = fsel.format(k=None)
        if self._other_plan is None:
            env["_DO"] = self._fallback("no_rule", reason_text("no_rule", None))
            body.append("    return _DO")
        elif self._other_plan.is_static:
            env["_DO"] = self._static_decision(self._other_plan, None)
            body.append(f"    return _DO{alt}")
        else:
            dyn.append(self._plan_code(self._other_plan, None, env, args))
            body.append(f"    return _dynO({args}){alt}")
        body = dyn + body
        n = len(ir.mode)
        # Entry points: anything unusual (missing key, non-float, out of range, unknown member)
        # goes to `_slow`, which classifies it exactly (fallback) or raises ValueError.
        for entry, fetch in (("_fast_map", "m[{name!r}]"), ("_fast_vec", "m[{i}]")):
            lines = [f"def {entry}(m):", f"    if len(m) != {n}: return _slow(m)", "    try:"]
            for i, v in enumerate(ir.mode):
                lines.append(f"        v{i} = " + fetch.format(name=v.name, i=i))
            lines.append("    except KeyError: return _slow(m)")
            checks = []
            for i, v in enumerate(ir.mode):
                if isinstance(v, I.RealVar):
                    lo = float_threshold(Fraction(v.lo), ">=")
                    hi = float_threshold(Fraction(v.hi), "<=")
                    assert not isinstance(lo, bool) and not isinstance(hi, bool)
                    lines.append(f"    if v{i}.__class__ is not float: return _slow(m)")
                    checks.append(f"v{i} {lo[0]} {lo[1]!r} and v{i} {hi[0]} {hi[1]!r}")
            if checks:
                lines.append(f"    if not ({' and '.join(checks)}): return _slow(m)")
            for i, v in enumerate(ir.mode):
                if isinstance(v, I.EnumVar):
                    env[f"_E{i}"] = {**{m: k for k, m in enumerate(v.members)}, **{k: k for k in range(len(v.members))}}
                    lines.append("    try:")
                    lines.append(f"        v{i} = _E{i}[v{i}]")
                    lines.append("    except (KeyError, TypeError): return _slow(m)")
            lines.append("    return _core(" + ", ".join(f"v{i}" for i in range(n)) + ")")
            body += [""] + lines
        self._source = "\n".join(body) + "\n"
        exec(compile(self._source, f"<numerla ruleset {ir.name}>", "exec"), env)  # noqa: S102 - numbers only
        self._core = env["_core"]
        self._fast_map = env["_fast_map"]
        self._fast_vec = env["_fast_vec"]

    def _forbid_select(self, k: int | None, fb: tuple[bool, ...], xs: tuple) -> Decision:
        """(v2) The decision of rule k (None: otherwise) with the forbids `fb` in force: the plan of
        the rule's constraints plus theirs, generated on the first use of this combination."""
        fn = self._forbid_cache.get((k, fb))
        if fn is None:
            ir = self.ir
            base = ir.otherwise.allow if k is None else ir.rules[k].allow  # type: ignore[union-attr]
            cons = [*base.constraints, *(c for f, on in zip(ir.forbids, fb) if on for c in f.allow.constraints)]
            label = "otherwise" if k is None else f"rule {ir.rules[k].name!r}"
            plan = _plan_allow(self._comp, I.AllowSet.model_construct(constraints=cons), label)
            if plan.is_static:
                d = self._static_decision(plan, k)
                fn = lambda *_: d  # noqa: E731
            else:
                tag = f"F{len(self._forbid_cache)}"
                env = self._forbid_env
                exec(compile(self._plan_code(plan, k, env, self._args, tag=tag), f"<numerla forbid {tag}>", "exec"), env)  # noqa: S102
                fn = env[f"_dyn{tag}"]
            self._forbid_cache[(k, fb)] = fn
        return fn(*xs)

    def _slow(self, mode: Any) -> Decision:
        """Full checking of one mode: fallback with the reason, or ValueError for a programmer error."""
        # Python ints (and numpy scalars) for real variables are common: convert, take the fast path.
        t = type(mode)
        try:
            if t is dict and len(mode) == len(self.mode_names):
                conv = {k: (float(v) if type(v) in _NUMBER_TYPES and k in self._real_names else v) for k, v in mode.items()}
                if any(type(v) is not type(conv[k]) for k, v in mode.items()):
                    return self._fast_map(conv)
            elif (t is list or t is tuple) and len(mode) == len(self.mode_names):
                conv_v = [float(v) if type(v) in _NUMBER_TYPES and real else v for v, real in zip(mode, self._is_real)]
                if any(type(a) is not type(b) for a, b in zip(mode, conv_v)):
                    return self._fast_vec(conv_v)
        except OverflowError:  # an int beyond float64: the full check says out of range
            pass
        raws = raw_values(self.ir.mode, mode)
        vals: list[float | int] = []
        for var, raw in zip(self.ir.mode, raws):
            v, code = read_value(var, raw)
            if code is not None:
                shown = raw if raw is not _MISSING else None
                if isinstance(shown, (numbers.Real, np.bool_)) and not isinstance(shown, str):
                    try:
                        shown = float(shown)
                    except OverflowError:
                        pass
                return self._fallback(code, reason_text(code, var, shown))
            vals.append(v)  # type: ignore[arg-type]
        return self._core(*vals)

    # -- batch ---------------------------------------------------------------------------------
    def _batch(self) -> None:
        """Build the batch tables once: the analyses and a single-mode monitor never need them."""
        if not self._batch_built:
            self._build_batch()
            self._batch_built = True

    def _build_batch(self) -> None:
        ir, comp = self.ir, self._comp
        plans = self._plans + ([self._other_plan] if self._other_plan else [])
        # Every literal (row or enum test) used by a guard or an allowed set.
        lit: dict[tuple, int] = {}
        self._forbid_trees = [comp.nnf(f.when) for f in ir.forbids]
        for t in self._guards + self._forbid_trees:
            _walk_literals(t, lit)
        for plan in plans:
            for d in plan.discrete.values():
                for _, atoms in d.dynamic:
                    for a in atoms:
                        _walk_literals(a, lit)
            for iv in plan.intervals.values():
                for a in iv.nonempty:
                    _walk_literals(a, lit)
        n = len(ir.mode)
        # One-variable rows are `x > f'` or `x < f'` for a float f' (x >= f is x > prev(f)), exact
        # for every float x: they are column comparisons, grouped by (variable, direction) so one
        # broadcast compare fills a block of rows. Rows over several variables are one matrix
        # product `A @ [x, 1]`; outside the band |value| <= eps their float sign is exact, inside it
        # they are re-evaluated with Fractions. (A product with one-hot rows would compute the
        # one-variable rows too, at ten times the memory traffic.)
        singles: dict[tuple[int, str], list[tuple[float, tuple]]] = {}
        multi: list[tuple] = []
        for key in lit:
            if key[0] != "row":
                continue
            row = comp.rows[key[1]]
            if len(row.coeffs) == 1:
                p, c = row.coeffs[0]
                t = -row.const / c
                op = (">" if row.strict else ">=") if c > 0 else ("<" if row.strict else "<=")
                fop, f = float_threshold(t, op)  # type: ignore[misc]
                if fop == ">=":
                    fop, f = ">", math.nextafter(f, -math.inf)
                elif fop == "<=":
                    fop, f = "<", math.nextafter(f, math.inf)
                singles.setdefault((p, fop), []).append((f, key))
            else:
                multi.append(key)
        order: dict[tuple, int] = {}
        self._single_groups: list[tuple[int, bool, np.ndarray, int, int]] = []  # (col, greater, f, start, stop)
        for (p, fop), items in sorted(singles.items()):
            start = len(order)
            for _, key in items:
                order[key] = len(order)
            self._single_groups.append((p, fop == ">", np.array([f for f, _ in items])[:, None], start, len(order)))
        self._multi_start = len(order)
        Am = np.zeros((len(multi), n + 1))
        eps = np.zeros(len(multi))
        for j, key in enumerate(multi):
            row = comp.rows[key[1]]
            order[key] = len(order)
            for p, c in row.coeffs:
                Am[j, p] = float(c)
            Am[j, n] = float(row.const)
            eps[j] = self._eps(row)
        self._Am, self._eps_multi, self._multi_keys = Am, eps[:, None], multi
        self._n_rows = len(order)
        enum_lits = [key for key in lit if key[0] == "enum"]
        for key in enum_lits:
            order[key] = len(order)
        # (v2) non-linear atoms last: float values against their error bounds, exact in the band
        self._poly_lits = [(len(order) + j, comp.polys[key[1]]) for j, key in enumerate(k for k in lit if k[0] == "poly")]
        for key in [k for k in lit if k[0] == "poly"]:
            order[key] = len(order)
        self._lit_order = order
        # The mode space as per-column float thresholds: lo' < x < hi' (exact, as above).
        lo_v, hi_v = [], []
        for v in ir.mode:
            if isinstance(v, I.RealVar):
                (lop, lof), (hop, hif) = float_threshold(Fraction(v.lo), ">="), float_threshold(Fraction(v.hi), "<=")  # type: ignore[misc]
            else:
                (lop, lof), (hop, hif) = (">=", 0.0), ("<", float(len(v.members)))
            lo_v.append(math.nextafter(lof, -math.inf) if lop == ">=" else lof)
            hi_v.append(math.nextafter(hif, math.inf) if hop == "<=" else hif)
        self._space_lo, self._space_hi = np.array(lo_v)[:, None], np.array(hi_v)[:, None]
        self._enum_lits = [(key[1], np.array([i in key[2] for i in range(len(ir.mode[key[1]].members))])) for key in enum_lits]
        # Guards: each a DNF (conjunctions of literal ids) unless that would blow up (then the tree).
        self._dnfs: list[list[list[int]] | None] = []
        self._tree_rules: list[tuple[int, _Tree]] = []
        for k, tree in enumerate(self._guards):
            d = _dnf(tree, order)
            if d is None:
                self._tree_rules.append((k, tree))
            self._dnfs.append(None if d is None else [sorted(c) for c in d])
        # Allowed sets: static mask tables indexed by plan (rules, then otherwise/no-rule, then fallback).
        n_plans = len(ir.rules) + 2
        self._mask_tables: dict[str, np.ndarray] = {}
        for ctl in ir.controls:
            if isinstance(ctl, I.Interval):
                continue
            tab = np.zeros((n_plans, len(ctl.choices)), dtype=bool)
            for k, plan in enumerate(self._plans):
                tab[k] = plan.discrete[ctl.name].static
            if self._other_plan is not None:
                tab[len(ir.rules)] = self._other_plan.discrete[ctl.name].static
            tab[-1] = self._fallback_masks[ctl.name]
            self._mask_tables[ctl.name] = tab
        self._interval_tables: dict[str, np.ndarray] = {}
        self._open_tables: dict[str, np.ndarray] = {}
        self._all_plans = self._plans + [self._other_plan]
        for ctl in ir.controls:
            if not isinstance(ctl, I.Interval):
                continue
            tab = np.zeros((n_plans, 2))
            otab = np.zeros((n_plans, 2), dtype=bool)
            for k, plan in enumerate(self._all_plans):
                if plan is not None:
                    iv = plan.intervals[ctl.name]
                    tab[k] = (float(iv.lo), float(iv.hi))
                    otab[k] = (iv.lo_open, iv.hi_open)
            tab[-1] = self._fallback_intervals[ctl.name]
            self._interval_tables[ctl.name] = tab
            self._open_tables[ctl.name] = otab
        self._static_empty = np.zeros(n_plans, dtype=bool)
        for k, plan in enumerate(self._all_plans):
            if plan is not None:
                self._static_empty[k] = self._static_decision(plan, None).reason_code == "empty_set"
        self._dynamic_plans = [
            k for k, plan in enumerate(self._all_plans) if plan is not None and not plan.is_static and not self._static_empty[k]
        ]
        self._plan_rule_index = np.array(list(range(len(ir.rules))) + [-1, -2], dtype=np.int64)
        # The mode space as column thresholds (exact, see float_threshold) for one vectorised check.
        self._enum_cols = [i for i, v in enumerate(ir.mode) if isinstance(v, I.EnumVar)]
        lo_t, hi_t = [], []
        for v in ir.mode:
            if isinstance(v, I.RealVar):
                lo_t.append(float_threshold(Fraction(v.lo), ">="))
                hi_t.append(float_threshold(Fraction(v.hi), "<="))
            else:
                lo_t.append((">=", 0.0))
                hi_t.append(("<", float(len(v.members))))
        self._lo_f = np.array([t[1] for t in lo_t])
        self._lo_strict = np.array([t[0] == ">" for t in lo_t])
        self._hi_f = np.array([t[1] for t in hi_t])
        self._hi_strict = np.array([t[0] == "<" for t in hi_t])

    def _space_ok(self, X: np.ndarray) -> np.ndarray:
        """(N, n_mode_vars) bool: each value inside its range / a member index (NaN is never inside)."""
        ok = np.where(self._lo_strict, X > self._lo_f, X >= self._lo_f)
        ok &= np.where(self._hi_strict, X < self._hi_f, X <= self._hi_f)
        for p in self._enum_cols:
            col = X[:, p]
            ok[:, p] &= col == np.floor(col)
        return ok

    _CHUNK = 32768  # modes per chunk: the literal block stays in cache

    def decide_batch(self, modes: np.ndarray) -> BatchDecision:
        """Decide N modes at once: `modes` is an (N, n_mode_vars) float array, columns in declaration
        order, enumerated values as member indices. Vectorised; no Python loop over modes."""
        self._batch()
        X = self._check_batch(modes)
        N = X.shape[0]
        rule_index = np.empty(N, dtype=np.int64)
        reason = np.zeros(N, dtype=np.int8)
        bad_col = np.full(N, -1, dtype=np.int64)
        masks = {name: np.empty((N, tab.shape[1]), dtype=bool) for name, tab in self._mask_tables.items()}
        intervals = {c.name: np.empty((N, 2)) for c in self.ir.controls if isinstance(c, I.Interval)}
        opens = {name: np.zeros((N, 2), dtype=bool) for name in intervals}
        for s in range(0, N, self._CHUNK):
            e = min(N, s + self._CHUNK)
            self._batch_chunk(X[s:e], rule_index[s:e], reason[s:e], bad_col[s:e],
                              {k: v[s:e] for k, v in masks.items()},
                              {k: v[s:e] for k, v in intervals.items()},
                              {k: v[s:e] for k, v in opens.items()})
        oos = (reason >= 1) & (reason <= 5)
        return BatchDecision(rule_index, reason, oos, masks, intervals, opens, bad_col, self, X)

    def _check_batch(self, modes: Any) -> np.ndarray:
        if not isinstance(modes, np.ndarray):
            try:
                modes = np.asarray(modes)
            except Exception as exc:  # ragged lists and the like
                raise ValueError(f"decide_batch needs an (N, {len(self.mode_names)}) numeric array: {exc}") from None
        if modes.ndim != 2 or modes.shape[1] != len(self.mode_names):
            raise ValueError(
                f"decide_batch needs an (N, {len(self.mode_names)}) array with columns "
                f"{', '.join(self.mode_names)}; got shape {modes.shape}"
            )
        if modes.dtype.kind not in "biuf":
            raise ValueError(f"decide_batch needs a numeric array; got dtype {modes.dtype}")
        return np.ascontiguousarray(modes, dtype=np.float64)

    def _batch_chunk(self, X, rule_index, reason, bad_col, masks, intervals, opens) -> None:  # noqa: ANN001
        ir = self.ir
        N = X.shape[0]
        n_rules = len(ir.rules)
        # 1. Every literal, and the range checks, at once (rows of out-of-space modes are garbage,
        # NaN compares false, and those modes get the fallback below).
        idx_cols = {}
        for p in self._enum_cols:
            col = X[:, p]
            with np.errstate(invalid="ignore"):
                ok = (col >= 0) & (col < len(ir.mode[p].members)) & (col == np.floor(col))
            idx_cols[p] = col.astype(np.intp) if ok.all() else np.where(ok, col, 0).astype(np.intp)
        with np.errstate(invalid="ignore"):
            T, valid = self._literals(X, idx_cols)
        all_valid = bool(valid.all())
        if not all_valid:
            # 2. The mode space (rule 1 of the contract): the first bad column decides the reason.
            with np.errstate(invalid="ignore"):
                ok_all = self._space_ok(X)
            for p in reversed(range(len(ir.mode))):  # reversed: the first bad column wins
                bad = ~ok_all[:, p]
                if not bad.any():
                    continue
                col = X[:, p]
                default = 4 if isinstance(ir.mode[p], I.RealVar) else 5
                code = np.where(np.isnan(col), 2, np.where(np.isinf(col), 3, default)).astype(np.int8)
                reason[bad] = code[bad]
                bad_col[bad] = p
        # 3. Guards: OR of ANDs of literal rows, then the first rule that holds.
        plan = np.full(N, n_rules, dtype=np.int16 if n_rules < 32000 else np.intp)
        for k in range(n_rules - 1, -1, -1):
            dnf = self._dnfs[k]
            sat = self._dnf_batch(dnf, T) if dnf is not None else self._tree_batch(self._guards[k], T)
            if sat is not None:
                np.copyto(plan, k, where=sat)
        # plan index: rule k, n_rules for otherwise / no rule, n_rules + 1 for fallback
        if self._other_plan is None:
            none = plan == n_rules
            if not all_valid:
                none &= valid
            reason[none] = 6
            plan[none] = n_rules + 1
        if not all_valid:
            plan[~valid] = n_rules + 1
        # 4. Allowed sets: static tables by plan, then the moving bounds of the plans that decide.
        for name, tab in self._mask_tables.items():
            np.take(tab, plan, axis=0, out=masks[name])
        for name, tab in self._interval_tables.items():
            np.take(tab, plan, axis=0, out=intervals[name])
            np.take(self._open_tables[name], plan, axis=0, out=opens[name])
        empty = self._static_empty[plan]
        counts = np.bincount(plan, minlength=n_rules + 2)
        for k in self._dynamic_plans:
            if not counts[k]:
                continue
            p = self._all_plans[k]
            rows = np.nonzero(plan == k)[0]
            for name, d in p.discrete.items():
                if not d.dynamic:
                    continue
                m = masks[name][rows]
                for choice, atoms in d.dynamic:
                    for a in atoms:
                        m[:, choice] &= self._tree_batch(a, T, rows)
                masks[name][rows] = m
                empty[rows] |= ~m.any(axis=1)
            for name, iv in p.intervals.items():
                if not (iv.lowers or iv.uppers):
                    continue
                ok = np.ones(rows.size, dtype=bool)
                for a in iv.nonempty:
                    ok &= self._tree_batch(a, T, rows)
                empty[rows] |= ~ok
                Xk = X[rows]
                lows = [np.full(rows.size, float(iv.lo))] + [_side_values(sd, Xk, self._comp.pos) for sd in iv.lowers]
                highs = [np.full(rows.size, float(iv.hi))] + [_side_values(sd, Xk, self._comp.pos) for sd in iv.uppers]
                lo, lo_open = lows[0], np.full(rows.size, iv.lo_open)
                for sd, v in zip(iv.lowers, lows[1:]):
                    lo_open = np.where(v > lo, sd.strict, lo_open)
                    lo = np.maximum(lo, v)
                hi, hi_open = highs[0], np.full(rows.size, iv.hi_open)
                for sd, v in zip(iv.uppers, highs[1:]):
                    hi_open = np.where(v < hi, sd.strict, hi_open)
                    hi = np.minimum(hi, v)
                # near-ties (see _plan_code): recompute those modes with Fractions
                tol = self._tie_tolerance(iv)
                near = np.zeros(rows.size, dtype=bool)
                for g in (lows, highs):
                    for ia in range(len(g)):
                        for b in g[ia + 1 :]:
                            near |= np.abs(g[ia] - b) <= tol
                for ia, a in enumerate(lows):
                    for ib, b in enumerate(highs):
                        if ia or ib:
                            near |= np.abs(a - b) <= tol
                out_iv = np.stack([lo, hi], axis=1)
                out_open = np.stack([lo_open, hi_open], axis=1)
                for r in np.nonzero(near & ~empty[rows])[0].tolist():
                    l, h, lo_o, hi_o = self._exact_interval(iv, Xk[r].tolist())
                    out_iv[r] = (l, h)
                    out_open[r] = (lo_o, hi_o)
                intervals[name][rows] = out_iv
                opens[name][rows] = out_open
        if self._forbid_trees:
            # (v2) where a forbid holds, the rule's set intersected with the forbids': those rows
            # go through the single-mode code (the same exact plans), a loop over those rows only
            held = np.zeros(N, dtype=bool)
            for t in self._forbid_trees:
                held |= self._tree_batch(t, T)
            held &= (plan <= n_rules) & ~empty
            if not all_valid:
                held &= valid
            for i in np.flatnonzero(held).tolist():
                d = self._fast_vec(X[i].tolist())
                for name in masks:
                    masks[name][i] = d.masks[name]
                for name in intervals:
                    intervals[name][i] = d.intervals[name]
                    opens[name][i] = d.interval_open[name]
                if d.reason_code == "empty_set":
                    empty[i] = True
        if empty.any():
            reason[empty] = 7
            plan[empty] = n_rules + 1
            for name, tab in self._mask_tables.items():
                masks[name][empty] = tab[-1]
            for name, tab in self._interval_tables.items():
                intervals[name][empty] = tab[-1]
                opens[name][empty] = False
        np.take(self._plan_rule_index, plan, out=rule_index)

    def _literals(self, X: np.ndarray, idx_cols: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(n_literals, N) bool and the (N,) in-space flags (see _build_batch for the exactness)."""
        N, n = X.shape
        XT = np.ascontiguousarray(X.T)
        T = np.empty((len(self._lit_order), N), dtype=bool)
        for p, greater, f, start, stop in self._single_groups:
            (np.greater if greater else np.less)(XT[p], f, out=T[start:stop])
        if self._multi_keys:
            Xa = np.empty((n + 1, N))
            Xa[:n] = XT
            Xa[n] = 1.0
            R = self._Am @ Xa
            block = T[self._multi_start : self._n_rows]
            np.greater(R, 0.0, out=block)
            near = np.abs(R) <= self._eps_multi
            if near.any():
                for j, i in zip(*np.nonzero(near)):
                    row = self._comp.rows[self._multi_keys[j][1]]
                    block[j, i] = row.exact(X[i].tolist())
        ok = (XT > self._space_lo) & (XT < self._space_hi)
        valid = np.logical_and.reduce(ok, axis=0) if n else np.ones(N, dtype=bool)
        for p in self._enum_cols:
            valid &= XT[p] == np.floor(XT[p])
        for e, (p, table) in enumerate(self._enum_lits):
            T[self._n_rows + e] = table[idx_cols[p]]
        pos = self._comp.pos
        for r, atom in self._poly_lits:
            if atom.eps is None:
                T[r] = [atom.exact(x) if ok else False for x, ok in zip(X.tolist(), valid.tolist())]
                continue
            v = NL.np_value(atom.expr, lambda n: X[:, pos[n]], N)
            np.greater(v, atom.eps, out=T[r])
            near = np.flatnonzero((np.abs(v) <= atom.eps) & valid)
            for i in near.tolist():
                T[r, i] = atom.exact(X[i].tolist())
        return T, valid

    @staticmethod
    def _dnf_batch(dnf: list[list[int]], T: np.ndarray) -> np.ndarray | bool | None:
        """OR over conjunctions of literal rows (None: never holds)."""
        out: np.ndarray | None = None
        for conj in dnf:
            if not conj:
                return np.ones(T.shape[1], dtype=bool)
            acc = T[conj[0]].copy() if len(conj) > 1 else T[conj[0]]
            for l in conj[1:]:
                acc &= T[l]
            if out is None:
                out = acc.copy() if len(conj) == 1 else acc
            else:
                out |= acc
        return out

    def _tree_batch(self, tree: _Tree, T: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        """An NNF tree over the literal rows (only the modes `cols`, if given)."""
        kind = tree[0]
        if kind == "const":
            return np.full(T.shape[1] if cols is None else cols.size, tree[1], dtype=bool)
        if kind in ("row", "enum", "poly"):
            row = T[self._lit_order[_lit_key(tree)]]
            return row if cols is None else row[cols]
        parts = [self._tree_batch(k, T, cols) for k in tree[1]]
        return np.logical_and.reduce(parts) if kind == "and" else np.logical_or.reduce(parts)

    # -- torch ---------------------------------------------------------------------------------
    def discrete_actions(self) -> list[str]:
        return [c.name for c in self.ir.controls if not isinstance(c, I.Interval)]

    def mask_logits(self, logits: "torch.Tensor", modes: Any, action: str | None = None) -> "torch.Tensor":
        """`logits` with the choices the rules disallow set to -inf.

        `logits` is (n_choices,) for one mode or (N, n_choices) for a batch; `modes` is one mode (a
        mapping or vector), an (N, n_mode_vars) array, a list of N modes, or a precomputed
        `Decision` / `BatchDecision`. `action` names the discrete control (default: the only one).
        """
        import torch

        if not isinstance(logits, torch.Tensor):
            raise ValueError(f"mask_logits needs a torch.Tensor of logits; got {type(logits).__name__}")
        if action is None:
            names = [c.name for c in self.ir.controls if not isinstance(c, I.Interval) and c.role == "action"]
            if len(names) != 1:
                raise ValueError(f"name the discrete action to mask (one of {', '.join(self.discrete_actions())})")
            action = names[0]
        self._batch()
        if action not in self._mask_tables:
            raise ValueError(f"{action!r} is not a discrete control; known: {', '.join(self._mask_tables)}")
        n_choices = self._mask_tables[action].shape[1]
        if logits.ndim not in (1, 2) or logits.shape[-1] != n_choices:
            raise ValueError(f"logits for {action!r} must be (n,) or (N, {n_choices}); got {tuple(logits.shape)}")
        if logits.ndim == 1:
            d = modes if isinstance(modes, Decision) else self.decide(modes)
            mask = d.masks[action]
        else:
            if isinstance(modes, BatchDecision):
                bd = modes
            elif isinstance(modes, np.ndarray) or (isinstance(modes, torch.Tensor)):
                arr = modes.detach().cpu().numpy() if isinstance(modes, torch.Tensor) else modes
                bd = self.decide_batch(arr)
            else:
                ds = [m if isinstance(m, Decision) else self.decide(m) for m in modes]
                mask = np.stack([d.masks[action] for d in ds]) if ds else np.zeros((0, n_choices), bool)
                bd = None
            if bd is not None:
                mask = bd.masks[action]
            if mask.shape[0] != logits.shape[0]:
                raise ValueError(f"{logits.shape[0]} rows of logits but {mask.shape[0]} modes")
        allowed = torch.tensor(np.asarray(mask, dtype=bool), device=logits.device)
        return logits.masked_fill(~allowed, float("-inf"))


def _side_values(s: _Side, X: np.ndarray, pos: Mapping[str, int] | None = None) -> np.ndarray:
    # the same operation order as the generated single-mode code (`_side_code`): bit-identical
    if s.poly is not None:
        assert pos is not None
        return NL.np_value(s.poly, lambda n: X[:, pos[n]], X.shape[0])
    v = np.full(X.shape[0], float(s.const))
    for p, c in s.coeffs.items():
        v = float(c) * X[:, p] + v
    return v


def _node_text(node: Any) -> str | None:
    return getattr(node, "text", None)
