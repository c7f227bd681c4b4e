"""What the SSC function returns: a `Decision` (the allowed set for one mode and where it came
from) and the reasons of the fallback, as codes and as the texts that name the variable and value.

These are the contract's types, like the IR: the compiled function (`numerla_dsl.compiled`) and
the reference interpreter (`numerla_dsl.interpreter`) both return them, and share nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.rational import rational_text

Source = Literal["rule", "otherwise", "fallback"]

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
OUT_OF_SPACE_CODES = frozenset({"missing", "nan", "infinite", "out_of_range", "unknown_member"})
REASON_INDEX: dict[str, int] = {code: i for i, code in enumerate(REASON_CODES)}
SOURCES: tuple[str, ...] = ("rule", "otherwise", "fallback")



# ----------------------------------------------------------------------------------------------
# Decisions
# ----------------------------------------------------------------------------------------------


class ReadOnlyDict(dict):
    """A dict that refuses every change (TypeError). A `Decision` is shared: the compiled function
    returns one object per static allowed set, and the fallback's sets are one template, so a
    caller that wrote into `d.masks` would change what the monitor allows for every later caller.
    Reading is a plain dict's (a subclass, so `isinstance(d.masks, dict)` and JSON still work);
    `dict(d.masks)` is a copy to change. (`types.MappingProxyType` does not pickle.)"""

    __slots__ = ()

    def _refuse(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError("a Decision is shared and read-only; change a copy (dict(decision.masks), mask.copy())")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = __ior__ = _refuse  # type: ignore[assignment]

    def __reduce__(self) -> tuple[Any, ...]:
        return (ReadOnlyDict, (dict(self),))

    def copy(self) -> dict:  # type: ignore[override]
        return dict(self)


def _frozen_masks(masks: Mapping[str, np.ndarray]) -> ReadOnlyDict:
    for m in masks.values():
        if isinstance(m, np.ndarray) and m.flags.writeable:
            m.flags.writeable = False  # a view's flag: the array it views stays writable
    return masks if type(masks) is ReadOnlyDict else ReadOnlyDict(masks)  # type: ignore[return-value]


@dataclass(frozen=True, slots=True, eq=False)
class Decision:
    """The allowed set for one mode, and where it came from.

    Immutable all the way down: the fields are frozen, `masks`, `intervals` and `interval_open`
    are `ReadOnlyDict`s, the mask arrays are read-only, and the intervals are tuples."""

    rule: str | None  # deciding rule's name; None for otherwise / fallback
    index: int | None  # its position in ir.rules
    source: Source
    reason: str | None  # why the fallback applied (human text, names the variable and value)
    reason_code: str | None  # see REASON_CODES
    out_of_space: bool  # rule 1 of the contract fired: a novel-mode candidate (for SSCA)
    masks: dict[str, np.ndarray]  # each discrete control: bool mask over its choices
    intervals: dict[str, tuple[float, float]]  # each interval control: closure [lo, hi]
    interval_open: dict[str, tuple[bool, bool]] = field(default_factory=dict)  # strict ends

    def __post_init__(self) -> None:
        object.__setattr__(self, "masks", _frozen_masks(self.masks))
        for name in ("intervals", "interval_open"):
            v = getattr(self, name)
            if type(v) is not ReadOnlyDict:
                object.__setattr__(self, name, ReadOnlyDict({k: tuple(x) for k, x in v.items()}))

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
            out_of_space=code in OUT_OF_SPACE_CODES,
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
        return f"mode variable {var.name!r} = {value!r} is outside its range [{rational_text(var.lo)}, {rational_text(var.hi)}]"
    if code == "unknown_member":
        assert isinstance(var, I.EnumVar)
        return f"mode variable {var.name!r} = {value!r} is not a member of {{{', '.join(var.members)}}}"
    if code == "no_rule":
        return "no rule matches this mode and there is no otherwise"
    if code == "empty_set":
        return f"{rule} allows nothing for {control!r} in this mode"
    return "internal error"
