"""What the monitor returns and counts: filter records, assessments, novel-mode candidates, stats.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np


from runtime.embedding.monitor.serialise import jsonable

if TYPE_CHECKING:
    from numerla_dsl.compiled import Decision


ModeInput = Mapping[str, Any] | Sequence[float] | np.ndarray
# Maps whatever the caller passes (an observation, an (obs, info) pair, ...) to a mode.
Features = Callable[[Any], ModeInput]
# A forecast step: one mode, or a distribution [(weight, mode), ...] over known modes.
ForecastStep = ModeInput | Sequence[tuple[float, ModeInput]]

#: source labels used as keys of `MonitorStats.interventions_per_rule` when no rule decided
OTHERWISE = "otherwise"
FALLBACK = "fallback"


@dataclass(slots=True)
class FilterRecord:
    """What `filter` did at one step. `proposed` / `applied` are in the caller's convention (an index
    for a discrete action, a number for an interval, a dict for several controls); the `*_value`
    fields are the rule file's values (a choice such as `FASTER` or `-0.5`)."""

    step: int
    rule: str | None  # deciding rule; None for otherwise / fallback
    source: str  # "rule" | "otherwise" | "fallback"
    reason: str | None  # why the fallback applied
    reason_code: str | None
    intervened: bool  # applied != proposed
    allowed: bool  # the proposal was inside the allowed set
    proposed: Any
    applied: Any
    proposed_value: Any
    applied_value: Any
    clamped: tuple[str, ...] = ()  # mode values saturated before deciding (Monitor(clamp=...))

    def to_dict(self) -> dict[str, Any]:
        return {f.name: jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class NovelCandidate:
    """An out-of-mode-space input: the trigger for SSCA (synthesis of a new rule)."""

    step: int
    mode: dict[str, Any]  # read-only: the monitor keeps the candidate, `novel_candidates` shares it
    reason: str | None
    reason_code: str | None

    def __post_init__(self) -> None:
        from numerla_dsl.compiled import ReadOnlyDict

        object.__setattr__(self, "mode", ReadOnlyDict(self.mode))


@dataclass(slots=True)
class Assessment:
    """One step's decision together with the mode it was made for (None if features failed)."""

    decision: "Decision"
    mode: dict[str, Any] | None
    step: int
    clamped: tuple[str, ...] = ()  # "clamped gap 250 -> 150" for each saturated value


@dataclass
class MonitorStats:
    """Running counts. Intervention keys are rule names, `"otherwise"` or `"fallback"`; fallback
    keys are `Decision.reason_code` values ("nan", "missing", "features", "empty_set", "error", ...)."""

    decisions: int = 0
    filtered: int = 0
    interventions: int = 0
    interventions_per_rule: Counter[str] = field(default_factory=Counter)
    fallbacks: int = 0
    fallback_reasons: Counter[str] = field(default_factory=Counter)
    audit_errors: int = 0  # audit events that could not be written
    clamped: Counter[str] = field(default_factory=Counter)  # saturated values per mode variable

    def as_dict(self) -> dict[str, Any]:
        return {
            "decisions": self.decisions,
            "filtered": self.filtered,
            "interventions": self.interventions,
            "interventions_per_rule": dict(self.interventions_per_rule),
            "fallbacks": self.fallbacks,
            "fallback_reasons": dict(self.fallback_reasons),
            "audit_errors": self.audit_errors,
            "clamped": dict(self.clamped),
        }
