"""Decision types (`Decision`, `BatchDecision`, `Explanation`) and reading a mode: the values'
checks and the fallback reasons' texts.
"""

from __future__ import annotations

import difflib
import math
import numbers
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Literal, Mapping, Sequence

import numpy as np

from numerla_dsl import ir as I

if TYPE_CHECKING:
    from numerla_dsl.compiled.ruleset import Ruleset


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
