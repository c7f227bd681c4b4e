"""`replay(log, ruleset)` re-decides every logged mode with another rule version and lists every
disagreement: a different deciding rule or source, or a different allowed set. It is the check of a
new rule version against recorded driving (`numerla replay LOG RULES`). A log of another ruleset
(its events name a different ruleset) or of other mode variables is refused with `ReplayMismatch`
(`--force` replays it anyway): hundreds of "disagreements" would hide the real cause.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from runtime.embedding.audit import read_events, restored_mode

if TYPE_CHECKING:
    from numerla_dsl.compiled import Ruleset


class ReplayMismatch(ValueError):
    """The log was written for another ruleset or other mode variables."""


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
    from runtime.embedding.monitor import Monitor

    if not force:
        check_compatible(path, ruleset)
    monitor = Monitor(ruleset)
    report = ReplayReport()
    for n, event, error in read_events(path):
        report.events += 1
        if error is not None or event is None:
            report.errors.append(LineError(n, error or "unreadable"))
            continue
        mode = restored_mode(event)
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
    """Discrete sets are lists of choices; intervals are {"lo": LO, "hi": HI, "lo_open": BOOL,
    "hi_open": BOOL} (a log written before the open ends were recorded compares the ends only)."""
    if isinstance(new, dict):
        return (
            isinstance(old, dict)
            and all(_close(old.get(k), new[k]) for k in ("lo", "hi"))
            and all(old.get(k, new.get(k)) == new.get(k) for k in ("lo_open", "hi_open"))
        )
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
                v, lo, hi = float(value), float(s["lo"]), float(s["hi"])
                if not ((lo < v if s.get("lo_open") else lo <= v) and (v < hi if s.get("hi_open") else v <= hi)):
                    return False
            except (TypeError, ValueError):
                return False
        elif not any(_close(value, x) for x in s):
            return False
    return True
