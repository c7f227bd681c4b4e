"""Reading a mode for the compiled function: the raw values in declaration order, each checked
against its variable (the mode space) with the reason code of the first that is outside.
"""

from __future__ import annotations

import difflib
import math
import numbers
from fractions import Fraction
from typing import Any, Mapping, Sequence

import numpy as np

from numerla_dsl import ir as I

# ----------------------------------------------------------------------------------------------
# Reading a mode (the interpreter has its own, exact reading: the differential tests compare them)
# ----------------------------------------------------------------------------------------------

_MISSING = object()
# Exact-valued scalar types a real mode value may come as (converted to float64 first; huge ints
# overflow and go to the full check).
_NUMBER_TYPES = frozenset({int, np.float64, np.float32, np.float16, np.int64, np.int32, np.int16, np.int8})


def read_value(var: I.RealVar | I.EnumVar, raw: Any) -> tuple[float | int | None, str | None]:
    """Check one raw value: (float for a real / member index for an enum, None) or (None, reason code).

    Raises ValueError for a value of the wrong type (a programmer error, not an out-of-space mode).
    """
    if raw is _MISSING or raw is None:
        return None, "missing"
    if isinstance(raw, (bool, np.bool_)):  # True is 1 to Python, but a flag is no distance or member
        raise ValueError(f"mode variable {var.name!r} got a bool ({raw!r}); give a number" +
                         (" or a member name" if isinstance(var, I.EnumVar) else ""))
    if isinstance(var, I.RealVar):
        if isinstance(raw, str) or not isinstance(raw, numbers.Real):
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
    if not isinstance(raw, numbers.Real):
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
