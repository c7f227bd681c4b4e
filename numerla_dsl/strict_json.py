"""Strict JSON output (RFC 8259) for every machine-readable output of `numerla`.

Python's `json.dumps` writes `NaN`, `Infinity` and `-Infinity` by default, which no strict JSON
reader takes (`jq`, JavaScript's `JSON.parse`, Go, Rust's serde_json). A NaN or infinite value is
exactly what a fail-safe report must be able to carry (a NaN mode value made the monitor fall
back), so it is written as `null`, and the document's top-level `"nonfinite"` object says what
each such value was, by its path: `{"mode.gap": "nan"}` ("nan", "inf" or "-inf"; list items by
index, `"allowed.p.0"`). The audit log (`runtime.audit`) writes the same convention per line.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any


def strict(value: Any, path: str = "", nonfinite: dict[str, str] | None = None) -> Any:
    """`value` with every non-finite float replaced by None; each one's path and kind go into
    `nonfinite` (when given). Tuples become lists, mappings dicts with string keys."""
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        if nonfinite is not None:
            nonfinite[path] = "nan" if value != value else ("inf" if value > 0 else "-inf")
        return None
    if isinstance(value, Mapping):
        return {str(k): strict(x, f"{path}.{k}" if path else str(k), nonfinite) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(x, f"{path}.{i}" if path else str(i), nonfinite) for i, x in enumerate(value)]
    return value


def dumps(doc: Mapping[str, Any], **kwargs: Any) -> str:
    """`json.dumps` of a document (an object) in strict JSON, with `"nonfinite"` added when any
    value was NaN or infinite. Objects json cannot encode go through `default` (else `repr`)."""
    nonfinite: dict[str, str] = {}
    out = strict(doc, "", nonfinite)
    if nonfinite:
        out["nonfinite"] = nonfinite
    kwargs.setdefault("default", repr)
    return json.dumps(out, allow_nan=False, **kwargs)
