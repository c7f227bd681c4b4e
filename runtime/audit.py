"""The audit log (append-only JSONL of the monitor's decisions and interventions) and its replay.

One event per line, flushed as it is written so that a crash loses at most the line being written:

    {"v": 1, "event": "filter" | "decide", "ts": UNIX_TIME, "step": N, "ruleset": NAME,
     "mode": {NAME: VALUE} | null, "rule": NAME | null, "source": "rule" | "otherwise" | "fallback",
     "reason_code": CODE | null, "allowed": {CONTROL: [CHOICES...] | {"lo": LO, "hi": HI}},
     "proposed": {CONTROL: VALUE}, "applied": {CONTROL: VALUE}, "intervened": BOOL}          # the last three on "filter" only

Every line is strict JSON (RFC 8259: any JSON reader takes it). A non-finite number (a NaN or
infinite mode value, which is exactly what an audit must be able to replay) is written as `null`,
and the event's `"nonfinite"` object says what it was: `{"mode.gap": "nan"}` ("nan", "inf",
"-inf"; the key is the value's path in the event). A clamped mode value (`Monitor(clamp=...)`) is
listed in `"clamped"`: `["clamped gap 250 -> 150"]`; the logged mode is the one decided (clamped),
so a replay re-decides what the monitor decided.

`replay(log, ruleset)` re-decides every logged mode with another rule version and lists every
disagreement: a different deciding rule or source, or a different allowed set. It is the check of a
new rule version against recorded driving (`numerla replay LOG RULES`). A log of another ruleset
(its events name a different ruleset) or of other mode variables is refused with `ReplayMismatch`
(`--force` replays it anyway): hundreds of "disagreements" would hide the real cause.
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
        event = _strict(event, "", nonfinite)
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


def _strict(v: Any, path: str, nonfinite: dict[str, str]) -> Any:
    """`v` with every non-finite float replaced by None, its path and kind noted in `nonfinite`."""
    if isinstance(v, float) and not math.isfinite(v):
        nonfinite[path] = "nan" if v != v else ("inf" if v > 0 else "-inf")
        return None
    if isinstance(v, dict):
        return {k: _strict(x, f"{path}.{k}" if path else str(k), nonfinite) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_strict(x, f"{path}.{i}", nonfinite) for i, x in enumerate(v)]
    return v


def _restored_mode(event: dict[str, Any]) -> dict[str, Any] | None:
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


class ReplayMismatch(ValueError):
    """The log was written for another ruleset or other mode variables."""


def _plain(v: Any) -> Any:
    from runtime.monitor.serialise import jsonable

    return jsonable(v)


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


def check_compatible(path: str | os.PathLike[str], ruleset: "Ruleset") -> None:
    """Raise `ReplayMismatch` if the log's events name another ruleset, or its modes use variables
    the rule file does not declare (or lack some it declares)."""
    names = set(ruleset.mode_names)
    fits, first_misfit = 0, None
    for n, event, error in read_events(path):
        if error is not None or event is None:
            continue
        logged = event.get("ruleset")
        if isinstance(logged, str) and logged != ruleset.ir.name:
            raise ReplayMismatch(
                f"{path}:{n}: the log was written by ruleset {logged!r}, not {ruleset.ir.name!r}; "
                "replay it with that ruleset's rule file (or --force to compare anyway)"
            )
        mode = event["mode"]
        if not isinstance(mode, dict) or not mode:
            continue
        if set(mode) <= names:  # a mode may lack a variable (a feature failed at that step)
            fits += 1
        elif first_misfit is None:
            first_misfit = (n, sorted(set(mode) - names), sorted(names - set(mode)))
    # one odd step (an unknown key passed once) is data; a log none of whose modes fit is not
    if first_misfit is not None and not fits:
        n, extra, missing = first_misfit
        what = "; ".join(p for p in (f"not in the rule file: {', '.join(extra)}",
                                     f"not in the log: {', '.join(missing)}" if missing else "") if p)
        raise ReplayMismatch(
            f"{path}:{n}: the log's mode variables differ from the rule file's ({what}); "
            "replay with the rule file the log was recorded with (or --force to compare anyway)"
        )


def replay(path: str | os.PathLike[str], ruleset: "Ruleset", force: bool = False) -> ReplayReport:
    """Re-decide every logged mode with `ruleset`; report each disagreement and each bad line.

    Raises `ReplayMismatch` for a log of another ruleset or variable set, unless `force`."""
    from runtime.monitor import Monitor

    if not force:
        check_compatible(path, ruleset)
    monitor = Monitor(ruleset)
    report = ReplayReport()
    for n, event, error in read_events(path):
        report.events += 1
        if error is not None or event is None:
            report.errors.append(LineError(n, error or "unreadable"))
            continue
        mode = _restored_mode(event)
        if mode is None:
            report.skipped += 1
            continue
        decision = monitor.decide(mode)
        new_allowed = monitor.allowed_sets(decision)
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
