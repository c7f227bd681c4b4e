"""The audit log (append-only JSONL of the monitor's decisions and interventions) and its replay.

One event per line, flushed as it is written so that a crash loses at most the line being written:

    {"v": 1, "event": "filter" | "decide", "ts": UNIX_TIME, "step": N, "ruleset": NAME,
     "mode": {NAME: VALUE} | null, "rule": NAME | null, "source": "rule" | "otherwise" | "fallback",
     "reason_code": CODE | null, "allowed": {CONTROL: [CHOICES...] | {"lo": LO, "hi": HI}},
     "proposed": {CONTROL: VALUE}, "applied": {CONTROL: VALUE}, "intervened": BOOL}          # the last three on "filter" only

Non-finite mode values are written as the JSON extensions `NaN` / `Infinity` (Python's `json`
reads them back), because a NaN input is exactly what an audit must be able to replay.

`replay(log, ruleset)` re-decides every logged mode with another rule version and lists every
disagreement: a different deciding rule or source, or a different allowed set. It is the check of a
new rule version against recorded driving (`numerla replay LOG RULES`).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from numerla_dsl.compiled import Ruleset
    from runtime.monitor import Assessment, FilterRecord

AUDIT_VERSION = 1


class AuditLog:
    """Append-only JSONL writer; every event is flushed (and fsync'ed with `fsync=True`)."""

    def __init__(self, path: str | os.PathLike[str], fsync: bool = False) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: TextIO | None = open(self.path, "a", encoding="utf-8")
        self._fsync = fsync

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
        self._fh.write(json.dumps(event, separators=(",", ":"), default=repr) + "\n")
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


def _plain(v: Any) -> Any:
    from runtime.monitor import _jsonable

    return _jsonable(v)


# ---------------------------------------------------------------------- replay


@dataclass(frozen=True)
class LineError:
    line: int
    message: str


@dataclass(frozen=True)
class Disagreement:
    line: int
    step: int | None
    mode: dict[str, Any]
    logged_rule: str | None
    logged_source: str
    new_rule: str | None
    new_source: str
    logged_allowed: dict[str, Any]
    new_allowed: dict[str, Any]
    applied: Any  # the action the logged run executed (filter events), else None
    applied_still_allowed: bool | None  # is it inside the new allowed set? None if not a filter event
    what: str  # short description: "rule", "allowed set", ...


@dataclass
class ReplayReport:
    events: int = 0
    compared: int = 0
    skipped: int = 0  # events without a mode (the feature function had failed)
    disagreements: list[Disagreement] = field(default_factory=list)
    errors: list[LineError] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        """0 no disagreement, 1 disagreements, 2 bad input lines."""
        if self.errors:
            return 2
        return 1 if self.disagreements else 0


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


def replay(path: str | os.PathLike[str], ruleset: "Ruleset") -> ReplayReport:
    """Re-decide every logged mode with `ruleset`; report each disagreement and each bad line."""
    from runtime.monitor import Monitor, _allowed_sets

    monitor = Monitor(ruleset)
    state = monitor._state
    report = ReplayReport()
    for n, event, error in read_events(path):
        report.events += 1
        if error is not None or event is None:
            report.errors.append(LineError(n, error or "unreadable"))
            continue
        mode = event["mode"]
        if mode is None:
            report.skipped += 1
            continue
        decision = monitor.decide(mode)
        new_allowed = _allowed_sets(state, decision)
        report.compared += 1
        what = _difference(event, decision.rule, decision.source, new_allowed)
        if what is None:
            continue
        applied = event.get("applied") if event["event"] == "filter" else None
        report.disagreements.append(
            Disagreement(
                line=n,
                step=event.get("step") if isinstance(event.get("step"), int) else None,
                mode=mode,
                logged_rule=event.get("rule"),
                logged_source=event["source"],
                new_rule=decision.rule,
                new_source=decision.source,
                logged_allowed=event["allowed"],
                new_allowed=new_allowed,
                applied=applied,
                applied_still_allowed=None if event["event"] != "filter" else _inside(applied, new_allowed),
                what=what,
            )
        )
    return report


def _difference(event: dict[str, Any], rule: str | None, source: str, allowed: dict[str, Any]) -> str | None:
    if event.get("rule") != rule or event["source"] != source:
        return "deciding rule"
    logged = event["allowed"]
    if set(logged) != set(allowed):
        return "controls"
    for name, new in allowed.items():
        if not _same_set(logged[name], new):
            return f"allowed set of {name}"
    return None


def _same_set(old: Any, new: Any) -> bool:
    """Discrete sets are lists of choices; intervals are {"lo": LO, "hi": HI}."""
    if isinstance(new, dict):
        return isinstance(old, dict) and all(_close(old.get(k), new[k]) for k in ("lo", "hi"))
    if not isinstance(old, list) or len(old) != len(new):
        return False
    return all(_close(a, b) for a, b in zip(sorted(old, key=_key), sorted(new, key=_key)))


def _key(x: Any) -> tuple[int, str, float]:
    if isinstance(x, str):
        return (1, x, 0.0)
    try:
        return (0, "", float(x))
    except (TypeError, ValueError):
        return (2, repr(x), 0.0)


def _close(a: Any, b: Any) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    except (TypeError, ValueError):
        return False


def _inside(applied: Any, allowed: dict[str, Any]) -> bool | None:
    """Whether a logged applied action ({control: value}) is inside the new allowed set."""
    if not isinstance(applied, dict):
        return None
    for name, value in applied.items():
        s = allowed.get(name)
        if s is None:
            return None
        if isinstance(s, dict):
            try:
                if not (float(s["lo"]) <= float(value) <= float(s["hi"])):
                    return False
            except (TypeError, ValueError):
                return False
        elif not any(_close(value, x) for x in s):
            return False
    return True
