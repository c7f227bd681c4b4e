"""The audit log (append-only JSONL of the monitor's decisions and interventions) and reading it back.

One event per line, flushed as it is written so that a crash loses at most the line being written:

    {"v": 1, "event": "filter" | "decide", "ts": UNIX_TIME, "step": N, "ruleset": NAME,
     "mode": {NAME: VALUE} | null, "rule": NAME | null, "source": "rule" | "otherwise" | "fallback",
     "reason_code": CODE | null, "allowed": {CONTROL: [CHOICES...] | {"lo": LO, "hi": HI, "lo_open": B, "hi_open": B}},
     "proposed": {CONTROL: VALUE}, "applied": {CONTROL: VALUE}, "intervened": BOOL}          # the last three on "filter" only

Every line is strict JSON (RFC 8259: any JSON reader takes it). A non-finite number (a NaN or
infinite mode value, which is exactly what an audit must be able to replay) is written as `null`,
and the event's `"nonfinite"` object says what it was: `{"mode.gap": "nan"}` ("nan", "inf",
"-inf"; the key is the value's path in the event). A clamped mode value (`Monitor(clamp=...)`) is
listed in `"clamped"`: `["clamped gap 250 -> 150"]`; the logged mode is the one decided (clamped),
so a replay re-decides what the monitor decided.

Replaying a log against a rule version is `runtime.embedding.replay`.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from numerla_dsl.strict_json import strict

if TYPE_CHECKING:
    from runtime.embedding.monitor import Assessment, FilterRecord

AUDIT_VERSION = 1


class AuditLog:
    """Append-only JSONL writer; every event is flushed (and fsync'ed with `fsync=True`)."""

    def __init__(self, path: str | os.PathLike[str], fsync: bool = False) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: TextIO | None = open(self.path, "a", encoding="utf-8")
        self._fsync = fsync
        if _ends_mid_line(self.path):  # a crashed writer's partial last line: end it, so that it
            self._fh.write("\n")  # stays one bad line and the first event of this run reads
            self._fh.flush()

    def write(
        self,
        kind: str,
        ruleset: str,
        assessment: "Assessment",
        record: "FilterRecord | None",
        allowed: dict[str, Any],
        action: str,
    ) -> None:
        """`action` names the control a scalar proposal is about (the monitor's main control)."""
        d = assessment.decision
        event: dict[str, Any] = {
            "v": AUDIT_VERSION,
            "event": kind,
            "ts": time.time(),
            "step": assessment.step,
            "ruleset": ruleset,
            "mode": assessment.mode,
            "rule": d.rule,
            "source": d.source,
            "reason_code": d.reason_code,
            "allowed": allowed,
        }
        clamped = getattr(assessment, "clamped", ())
        if clamped:
            event["clamped"] = list(clamped)
        if record is not None:
            proposed, applied = record.proposed_value, record.applied_value
            if not isinstance(applied, dict):  # a scalar is about the main control
                proposed, applied = {action: proposed}, {action: applied}
            event["proposed"] = _plain(proposed)
            event["applied"] = _plain(applied)
            event["intervened"] = record.intervened
        self.write_event(event)

    def write_event(self, event: dict[str, Any]) -> None:
        if self._fh is None:
            raise ValueError(f"audit log {self.path} is closed")
        nonfinite: dict[str, str] = {}
        event = strict(event, "", nonfinite)
        if nonfinite:
            event["nonfinite"] = nonfinite
        self._fh.write(json.dumps(event, separators=(",", ":"), default=repr, allow_nan=False) + "\n")
        self._fh.flush()
        if self._fsync:
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> "AuditLog":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _ends_mid_line(path: Path) -> bool:
    with open(path, "rb") as fh:
        if fh.seek(0, os.SEEK_END) == 0:
            return False
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) != b"\n"


def restored_mode(event: dict[str, Any]) -> dict[str, Any] | None:
    """The logged mode with its non-finite values put back (see `nonfinite`)."""
    mode = event["mode"]
    notes = event.get("nonfinite")
    if mode is None or not isinstance(notes, dict):
        return mode
    mode = dict(mode)
    for key, what in notes.items():
        if isinstance(key, str) and key.startswith("mode.") and what in ("nan", "inf", "-inf"):
            mode[key[len("mode."):]] = float(what)
    return mode


def _plain(v: Any) -> Any:
    from runtime.embedding.monitor.serialise import jsonable

    return jsonable(v)



_REQUIRED = {"event": str, "mode": (dict, type(None)), "source": str, "allowed": dict}


def read_events(path: str | os.PathLike[str]) -> Iterator[tuple[int, dict[str, Any] | None, str | None]]:
    """(line number, event or None, error message or None) for every non-blank line."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        for n, text in enumerate(fh, start=1):
            if not text.strip():
                continue
            try:
                event = json.loads(text)
            except json.JSONDecodeError as exc:
                yield n, None, f"not JSON: {exc.msg} at column {exc.colno}"
                continue
            if not isinstance(event, dict):
                yield n, None, f"expected a JSON object, got {type(event).__name__}"
                continue
            bad = [
                k for k, t in _REQUIRED.items() if k not in event or not isinstance(event[k], t)
            ]
            if bad:
                yield n, None, "missing or mistyped field(s): " + ", ".join(bad)
                continue
            if "rule" in event and not isinstance(event["rule"], (str, type(None))):
                yield n, None, "field 'rule' must be a string or null"
                continue
            yield n, event, None


