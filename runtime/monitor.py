"""The runtime monitor: the compiled SSC function embedded in a control loop.

`Monitor` turns a mode into an allowed set (`decide`, `mask`), restricts a proposed action to it
(`filter`), forecasts the sets of the next K steps (`prepare`) and swaps rule versions between two
steps (`swap`). It never raises into the control loop: a bad input, a failing feature function, an
empty allowed set or any internal error applies the rule file's `fallback` and records why.

Fail-safe reason codes (`Decision.reason_code`, counted in `stats.fallback_reasons`): the compiled
function's `missing`, `nan`, `infinite`, `out_of_range`, `unknown_member`, `no_rule`,
`empty_set`; and the monitor's own `features` (the feature function raised) and `error` (anything
else: a wrong shape, an unknown name, a fault inside the monitor). Out-of-space inputs (the first
five) are also kept in `novel_candidates` with the mode and the step, for SSCA.

Replacement of a disallowed action (documented choice, see `filter`):

* discrete, with `probs` (probabilities or logits; only their order matters): the allowed action
  the policy prefers most; ties and NaNs resolve to declaration order;
* discrete numeric, no `probs`: the allowed choice nearest in value to the proposal (ties: the
  first in declaration order);
* discrete symbolic, no `probs`: the first allowed choice in declaration order;
* an invalid proposal (not an index of the control): the fallback value if allowed, else the
  first allowed choice;
* interval (continuous action or param): the proposal clipped into the interval (NaN: the
  fallback value, clipped).

Lookahead (`prepare`): a forecast step that is a distribution gets the intersection of the allowed
sets of its modes with weight >= eps, or the most probable mode's set where that is empty.

Wrappers that decide once per step and filter later use `assess` / `assess_from` and `enforce`
(`SafetyShield` does); `decide`, `mask` and `filter` are those two halves in one call.

Env units (`units={control: (scale, offset)}`): the env's value of a control is
`scale * rule_value + offset` (highway-env's `ContinuousAction` takes an acceleration in [-1, 1]
for [-5, 5] m/s^2: `units={"accel": (0.2, 0.0)}`). `filter` then takes and returns env units,
`interval` gives the allowed interval in env units, and the record keeps both (`proposed` /
`applied` in env units, `*_value` in the rule file's).

Saturation (`clamp=("gap", ...)`, opt-in per real mode variable): a finite value outside the
declared range is moved to the nearest end before deciding, and the step records it
(`Assessment.clamped`, `FilterRecord.clamped`, the audit log, `stats.clamped`): "clamped gap 250
-> 150". Clamp where the range is a sensor's range (a lead car beyond the sensing distance is as
far as the rules need to know); never where out of range means something is wrong. NaN and
infinities are never clamped: they stay fail-safe.

Configuration errors warn once (`RuntimeWarning`, naming the fix): a feature function that
raises, a mode variable missing from the mode, an argument that is not a mode.

Concurrency: everything that depends on the rule version lives in one immutable `_Compiled`
object. Each public call reads `self._state` exactly once, so `swap` (a single reference
assignment) takes effect between two calls and never half-way through one.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections import Counter, deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from numerla_dsl.ir import Interval, NumericChoice, RulesetIR, SymbolicChoice

if TYPE_CHECKING:
    from numerla_dsl.compiled import Decision, Ruleset
    from runtime.audit import AuditLog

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
        return {f.name: _jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class NovelCandidate:
    """An out-of-mode-space input: the trigger for SSCA (synthesis of a new rule)."""

    step: int
    mode: dict[str, Any]
    reason: str | None
    reason_code: str | None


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


@dataclass(frozen=True)
class _Compiled:
    """Everything that depends on the rule version; immutable, swapped as one reference."""

    ruleset: "Ruleset"
    ir: RulesetIR
    mode_names: tuple[str, ...]
    action: str  # the control that a scalar `filter(mode, action)` is about
    choices: Mapping[str, tuple[Any, ...]]  # discrete control -> values (float or str)
    numeric: Mapping[str, np.ndarray | None]  # discrete control -> float values (None if symbolic)
    fallback_values: Mapping[str, Any]  # control -> fallback value (float or str)
    fallback_index: Mapping[str, int]  # discrete control -> index of its fallback value
    fallback_decision: "Decision"
    nearest: Mapping[str, tuple[tuple[int, ...], ...]] = field(default_factory=dict)
    """discrete control -> for each proposal index, every index by replacement preference"""
    checked: dict[int, "Decision"] = field(default_factory=dict)  # id -> decisions already checked
    clamp: Mapping[str, tuple[int, float, float]] = field(default_factory=dict)  # name -> (column, lo, hi)
    units: Mapping[str, tuple[float, float]] = field(default_factory=dict)  # control -> (scale, offset)


class Monitor:
    """The SSC function as a runtime monitor. See the module docstring for the replacement policy."""

    def __init__(
        self,
        ruleset: "Ruleset",
        features: Features | None = None,
        audit: "AuditLog | str | os.PathLike[str] | None" = None,
        action: str | None = None,
        max_novel: int = 10_000,
        clamp: "Sequence[str]" = (),
        units: Mapping[str, tuple[float, float]] | None = None,
    ) -> None:
        """`features` maps the argument of `decide`/`mask`/`filter` to a mode (when None, the
        argument is the mode). `action` names the control a scalar action is about (default: the
        first `action` control). `audit` is an `AuditLog` or a path to append JSONL events to.
        `clamp` names real mode variables to saturate into their declared range; `units` maps a
        control to (scale, offset) with env value = scale * rule value + offset (module doc)."""
        self._clamp_names = tuple(clamp)
        self._units = dict(units or {})
        self._state = _compile(ruleset, action, self._clamp_names, self._units)
        self._warned: set[str] = set()
        self.features = features
        if audit is not None and not hasattr(audit, "write"):
            from runtime.audit import AuditLog

            audit = AuditLog(audit)
        self.audit: AuditLog | None = audit  # type: ignore[assignment]
        self.stats = MonitorStats()
        self._novel: deque[NovelCandidate] = deque(maxlen=max_novel)
        self._step = 0

    @classmethod
    def from_file(
        cls,
        path: str | os.PathLike[str],
        features: Features | None = None,
        audit: "AuditLog | str | os.PathLike[str] | None" = None,
        action: str | None = None,
        **options: Any,
    ) -> "Monitor":
        """Load and compile a rule file; raises `RulesetError` if it has errors (at start-up, not
        in the control loop). `options`: `clamp`, `units`, `max_novel` as for the constructor."""
        import numerla_dsl

        return cls(numerla_dsl.load(path), features=features, audit=audit, action=action, **options)

    def close(self) -> None:
        """Close the audit log, if any (the monitor keeps working without one)."""
        audit, self.audit = self.audit, None
        if audit is not None and hasattr(audit, "close"):
            audit.close()

    def __enter__(self) -> "Monitor":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ properties

    @property
    def ruleset(self) -> "Ruleset":
        return self._state.ruleset

    @property
    def action(self) -> str:
        return self._state.action

    @property
    def mode_names(self) -> tuple[str, ...]:
        return self._state.mode_names

    def choices(self, action: str | None = None) -> tuple[Any, ...]:
        """The values of a discrete control, in declaration (= index) order."""
        state = self._state
        return state.choices[action or state.action]

    @property
    def novel_candidates(self) -> list[NovelCandidate]:
        """Out-of-space inputs seen so far (the newest `max_novel`), for SSCA."""
        return list(self._novel)

    @property
    def step_count(self) -> int:
        return self._step

    # ------------------------------------------------------------------ the SSC function

    def decide(self, mode: Any) -> "Decision":
        """The decision for this mode (or for `features(mode)`). Never raises."""
        a = self.assess(mode)
        self._log_decision(a)
        return a.decision

    def mask(self, mode: Any, action: str | None = None) -> np.ndarray:
        """Boolean mask over the choices of a discrete control (the fallback's one-hot on failure)."""
        state = self._state
        a = self._assess(state, mode, self.features)
        self._log_decision(a)
        name = action or state.action
        try:
            return np.asarray(a.decision.masks[name], dtype=bool)
        except Exception:  # an interval control has no mask; be explicit rather than crash
            if name not in state.choices:
                raise ValueError(f"{name!r} is not a discrete control of ruleset {state.ir.name!r}")
            return _one_hot(len(state.choices[name]), state.fallback_index[name])

    def filter(self, mode: Any, action: Any, probs: Any = None) -> tuple[Any, FilterRecord]:
        """Restrict `action` to the allowed set of `mode`; returns (applied action, record).

        `action`: an index for a discrete control (the env convention), a number for an interval
        control, or a mapping {control: value} with rule-file values (choice value or symbol).
        `probs`: optional per-choice probabilities or logits of the main discrete action."""
        state = self._state
        a = self._assess(state, mode, self.features)
        return self._enforce(state, a, action, probs)

    def assess(self, raw: Any, features: Features | None = None) -> Assessment:
        """Decide without logging, keeping the mode for a later `enforce` (for wrappers that decide
        once per step and filter later). `features` overrides the monitor's own."""
        return self._assess(self._state, raw, features or self.features)

    def assess_from(self, features: Callable[..., ModeInput], *args: Any) -> Assessment:
        """`assess` with the mode computed as `features(*args)` (the shield's `features(obs, info)`)."""
        state = self._state
        step = self._step = self._step + 1
        try:
            mode = features(*args)
        except Exception as exc:
            return self._feature_failure(state, exc, step)
        return self._decide_mode(state, mode, step)

    def enforce(
        self, assessment: Assessment, action: Any, probs: Any = None, dry_run: bool = False
    ) -> tuple[Any, FilterRecord]:
        """`filter` with a decision made earlier by `assess`. With `dry_run` (an inactive shield) the
        record says what would have happened, without counting it as an intervention."""
        return self._enforce(self._state, assessment, action, probs, dry_run)

    def interval(self, mode: Any, action: str | None = None) -> tuple[float, float, bool, bool]:
        """The allowed interval of an interval control in env units: (lo, hi, lo_open, hi_open)
        (the fallback's point when the decision is the fallback). Never raises for a bad mode."""
        state = self._state
        name = action or state.action
        if name in state.choices:
            raise ValueError(f"{name!r} is a discrete control; use mask()")
        a = self._assess(state, mode, self.features)
        self._log_decision(a)
        lo, hi = a.decision.intervals[name]
        lo_open, hi_open = _opens(a.decision, name)
        scale, offset = state.units.get(name, (1.0, 0.0))
        elo, ehi = scale * lo + offset, scale * hi + offset
        return (elo, ehi, lo_open, hi_open) if scale > 0 else (ehi, elo, hi_open, lo_open)

    def fallback_action(self, action: str | None = None) -> Any:
        """The fallback of a control: its index for a discrete control, its value for an interval."""
        state = self._state
        name = action or state.action
        if name in state.choices:
            return state.fallback_index[name]
        scale, offset = state.units.get(name, (1.0, 0.0))
        return scale * state.fallback_values[name] + offset

    def prepare(self, forecast: Sequence[ForecastStep], eps: float = 1e-3) -> list["Decision"]:
        """The allowed sets the rules would impose at each of the next K steps.

        A step is a mode or a distribution `[(weight, mode), ...]`. For a distribution (weights
        normalised) the allowed set is conservative: the intersection of the allowed sets of every
        mode with weight >= `eps`; for a control where that intersection is empty, the most probable
        mode's set. The decision's rule / source are the most probable mode's. Never raises: a step
        that cannot be read gets the fallback."""
        state = self._state
        steps: list[list[tuple[float, Any]]] = []
        for item in forecast:
            try:
                steps.append(_support(item, eps))
            except Exception as exc:
                steps.append([(1.0, _BadStep(f"unreadable forecast step: {exc}"))])
        flat = [m for support in steps for _, m in support]
        decisions = _decide_many(state, flat)
        out: list[Decision] = []
        i = 0
        for support in steps:
            ds = decisions[i : i + len(support)]
            i += len(support)
            out.append(ds[0] if len(ds) == 1 else _intersect(state, ds))
        return out

    def swap(self, ruleset: "Ruleset") -> None:
        """Adopt a new rule version; takes effect at the next call. Raises `ValueError` (at swap
        time, not in the loop) if the new version's controls differ from the current ones."""
        new = _compile(ruleset, self._state.action, self._clamp_names, self._units)
        old = self._state
        if dict(new.choices) != dict(old.choices) or set(new.fallback_values) != set(old.fallback_values):
            raise ValueError(
                f"ruleset {new.ir.name!r} declares different controls than {old.ir.name!r}; "
                "a swap must keep the action space"
            )
        self._state = new  # the one atomic step

    # ------------------------------------------------------------------ internals

    def _assess(self, state: _Compiled, raw: Any, features: Features | None) -> Assessment:
        step = self._step = self._step + 1
        if features is None:
            return self._decide_mode(state, raw, step)
        try:
            mode = features(raw)
        except Exception as exc:
            return self._feature_failure(state, exc, step)
        return self._decide_mode(state, mode, step)

    def _feature_failure(self, state: _Compiled, exc: Exception, step: int) -> Assessment:
        reason = f"feature function failed: {type(exc).__name__}: {exc}"
        return self._count(Assessment(_fallback(state, reason, "features"), None, step))

    def _warn_once(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            warnings.warn(message, RuntimeWarning, stacklevel=4)

    def _decide_mode(self, state: _Compiled, mode: Any, step: int) -> Assessment:
        """The hot path: one compiled decision, checked, counted. Never raises."""
        try:
            if type(mode) is not dict and (
                mode is None
                or isinstance(mode, (str, bytes))
                or not isinstance(mode, (Mapping, Sequence, np.ndarray))
            ):
                d = _fallback(state, f"mode is a {type(mode).__name__}, not a mapping or vector", "error")
                return self._count(Assessment(d, None, step))
            clamped: tuple[str, ...] = ()
            if state.clamp:
                mode, clamped = _saturate(state, mode)
                for note in clamped:
                    self.stats.clamped[note.split(" ", 2)[1]] += 1
            d = state.ruleset.decide(mode)
            # Static allowed sets come back as the same Decision object every time: check each once.
            if state.checked.get(id(d)) is not d:
                checked = _checked(state, d)
                if checked is d and len(state.checked) < _CHECKED_CACHE:
                    state.checked[id(d)] = d
                d = checked
        except Exception as exc:  # any internal error: fall back, never raise into the loop
            d = _fallback(state, f"internal error: {type(exc).__name__}: {exc}", "error")
            clamped = ()
        if d.source != "fallback" and self.audit is None:  # the common case, kept lean
            self.stats.decisions += 1
            return Assessment(d, None, step, clamped)
        return self._count(Assessment(d, _mode_dict(state, mode), step, clamped))

    def _count(self, a: Assessment) -> Assessment:
        d = a.decision
        self.stats.decisions += 1
        if d.source == "fallback":
            self.stats.fallbacks += 1
            self.stats.fallback_reasons[d.reason_code or "unknown"] += 1
            code = d.reason_code
            if code == "features":
                self._warn_once("features", (
                    f"numerla monitor: {d.reason}; every such step applies the fallback. Check the "
                    "feature function (features=...); for highway-env bind features=HighwayFeatures(env) "
                    "from runtime.highway_features."))
            elif code == "missing":
                self._warn_once(f"missing:{d.reason}", (
                    f"numerla monitor: {d.reason}; every such step applies the fallback. Put it in the "
                    "mode, or bind a feature function (features=...) that computes it."))
            elif code == "error" and d.reason and "not a mapping or vector" in d.reason:
                self._warn_once("not a mode", (
                    f"numerla monitor: {d.reason}; the fallback applies. Pass a mode ({', '.join(self.mode_names)}) "
                    "or bind features=... that maps your argument to one."))
        if d.out_of_space:
            self._novel.append(NovelCandidate(a.step, a.mode or {}, d.reason, d.reason_code))
        return a

    def _enforce(
        self, state: _Compiled, a: Assessment, action: Any, probs: Any, dry_run: bool = False
    ) -> tuple[Any, FilterRecord]:
        d = a.decision
        name = state.action
        if type(action) is int and name in state.choices and not dry_run and self.audit is None:
            mask = d.masks[name]
            if 0 <= action < len(mask) and mask[action]:  # allowed: the common case, kept lean
                value = state.choices[name][action]
                self.stats.filtered += 1
                rec = FilterRecord(a.step, d.rule, d.source, d.reason, d.reason_code, False, True, action, action, value, value, a.clamped)
                return action, rec
        try:
            if type(action) is dict or (type(action) is not int and isinstance(action, Mapping)):
                applied, allowed, pv, av = _filter_mapping(state, d, action)
            else:
                applied, allowed, pv, av = _filter_one(state, d, state.action, action, probs)
            intervened = not allowed
        except Exception as exc:
            d = _fallback(state, f"internal error in filter: {type(exc).__name__}: {exc}", "error")
            self.stats.fallbacks += 1
            self.stats.fallback_reasons["error"] += 1
            if isinstance(action, Mapping):
                applied = dict(state.fallback_values)
                av = dict(state.fallback_values)
            else:
                applied = state.fallback_index.get(state.action, state.fallback_values[state.action])
                av = state.fallback_values[state.action]
            pv, intervened, allowed = None, True, False
        rec = FilterRecord(a.step, d.rule, d.source, d.reason, d.reason_code, intervened, allowed, action, applied, pv, av, a.clamped)
        if dry_run:
            if self.audit is not None:
                self._write(state, "observe", a, rec)
            return applied, rec
        self.stats.filtered += 1
        if intervened:
            self.stats.interventions += 1
            key = d.rule if d.rule is not None else (OTHERWISE if d.source == "otherwise" else FALLBACK)
            per_rule = self.stats.interventions_per_rule
            per_rule[key] = per_rule.get(key, 0) + 1
        if self.audit is not None:
            self._write(state, "filter", a, rec)
        return applied, rec

    def _log_decision(self, a: Assessment) -> None:
        if self.audit is not None:
            self._write(self._state, "decide", a, None)

    def _write(self, state: _Compiled, kind: str, a: Assessment, rec: FilterRecord | None) -> None:
        try:
            assert self.audit is not None
            self.audit.write(kind, state.ir.name, a, rec, _allowed_sets(state, a.decision), state.action)
        except Exception:  # a full disk must not stop the car
            self.stats.audit_errors += 1


# ---------------------------------------------------------------------- compile-time helpers


def _compile(ruleset: "Ruleset", action: str | None, clamp: Sequence[str] = (),
             units: Mapping[str, tuple[float, float]] | None = None) -> _Compiled:
    ir: RulesetIR = ruleset.ir
    choices: dict[str, tuple[Any, ...]] = {}
    numeric: dict[str, np.ndarray | None] = {}
    fb_values: dict[str, Any] = {}
    fb_index: dict[str, int] = {}
    for c in ir.controls:
        raw = ir.fallback.values[c.name]
        if isinstance(c, NumericChoice):
            vals = tuple(float(v) for v in c.choices)
            choices[c.name] = vals
            numeric[c.name] = np.array(vals, dtype=float)
            fb_values[c.name] = float(raw)
            fb_index[c.name] = vals.index(float(raw))
        elif isinstance(c, SymbolicChoice):
            choices[c.name] = tuple(c.choices)
            numeric[c.name] = None
            fb_values[c.name] = str(raw)
            fb_index[c.name] = c.choices.index(str(raw))
        else:
            fb_values[c.name] = float(raw)
    if action is None:
        actions = [c.name for c in ir.controls if c.role == "action"]
        action = actions[0] if actions else ir.controls[0].name
    elif action not in fb_values:
        raise ValueError(f"ruleset {ir.name!r} has no control {action!r}")
    state = _Compiled(
        ruleset=ruleset,
        ir=ir,
        mode_names=tuple(ruleset.mode_names),
        action=action,
        choices=choices,
        numeric=numeric,
        fallback_values=fb_values,
        fallback_index=fb_index,
        fallback_decision=None,  # type: ignore[arg-type]  (filled below)
    )
    nearest = {}
    for name, vals in choices.items():
        n = len(vals)
        if numeric[name] is None:  # symbolic: the first allowed in declaration order
            nearest[name] = tuple(tuple(range(n)) for _ in range(n))
        else:  # numeric: nearest in value, ties in declaration order
            nearest[name] = tuple(tuple(sorted(range(n), key=lambda j: (abs(vals[j] - vals[i]), j))) for i in range(n))
    state = dataclasses.replace(state, nearest=nearest, clamp=_clamp_table(ir, clamp), units=_units_table(ir, units))
    return dataclasses.replace(state, fallback_decision=_fallback_template(state))


def _clamp_table(ir: RulesetIR, names: Sequence[str]) -> dict[str, tuple[int, float, float]]:
    """name -> (column, lo, hi) with lo / hi the floats nearest inside the declared range."""
    from fractions import Fraction

    out = {}
    for name in names:
        col = next((i for i, v in enumerate(ir.mode) if v.name == name), None)
        if col is None or ir.mode[col].kind != "real":
            real = [v.name for v in ir.mode if v.kind == "real"]
            raise ValueError(f"clamp: {name!r} is not a real mode variable of {ir.name!r} ({', '.join(real)})")
        v = ir.mode[col]
        lo, hi = float(v.lo), float(v.hi)
        if Fraction(lo) < v.lo:
            lo = math.nextafter(lo, math.inf)
        if Fraction(hi) > v.hi:
            hi = math.nextafter(hi, -math.inf)
        out[name] = (col, lo, hi)
    return out


def _units_table(ir: RulesetIR, units: Mapping[str, tuple[float, float]] | None) -> dict[str, tuple[float, float]]:
    out = {}
    for name, pair in (units or {}).items():
        if name not in {c.name for c in ir.controls if isinstance(c, Interval)}:
            raise ValueError(f"units: {name!r} is not an interval control of {ir.name!r}")
        scale, offset = (float(x) for x in pair)
        if not (math.isfinite(scale) and math.isfinite(offset)) or scale == 0:
            raise ValueError(f"units: {name!r} needs a finite non-zero scale and a finite offset, not {pair!r}")
        out[name] = (scale, offset)
    return out


def _saturate(state: _Compiled, mode: Any) -> tuple[Any, tuple[str, ...]]:
    """The mode with the clamped variables' finite out-of-range values moved to the range ends."""
    notes = []
    is_map = isinstance(mode, Mapping)
    if not is_map and not isinstance(mode, (list, tuple, np.ndarray)):
        return mode, ()
    out = dict(mode) if is_map else list(np.asarray(mode).tolist() if isinstance(mode, np.ndarray) else mode)
    for name, (col, lo, hi) in state.clamp.items():
        key: Any = name if is_map else col
        if (is_map and name not in out) or (not is_map and col >= len(out)):
            continue
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            continue
        x = float(v)
        if not math.isfinite(x) or lo <= x <= hi:
            continue  # NaN and infinities stay fail-safe
        y = lo if x < lo else hi
        out[key] = y
        notes.append(f"clamped {name} {x:g} -> {y:g}")
    return (out if notes else mode), tuple(notes)


def _fallback_template(state: _Compiled) -> "Decision":
    """The fallback decision: the allowed set is exactly the fallback value."""
    from numerla_dsl.compiled import Decision

    masks = {name: _one_hot(len(vals), state.fallback_index[name]) for name, vals in state.choices.items()}
    intervals = {
        c.name: (state.fallback_values[c.name], state.fallback_values[c.name])
        for c in state.ir.controls
        if isinstance(c, Interval)
    }
    fields = dict(
        rule=None, index=None, source="fallback", reason=None, reason_code=None,
        out_of_space=False, masks=masks, intervals=intervals,
    )
    try:
        return Decision(**fields)
    except TypeError:  # Decision grew required fields: start from a real fallback decision
        probe = state.ruleset.decide({n: float("nan") for n in state.mode_names})
        return dataclasses.replace(probe, **fields)


def _one_hot(n: int, i: int) -> np.ndarray:
    m = np.zeros(n, dtype=bool)
    m[i] = True
    return m


def _fallback(state: _Compiled, reason: str, code: str) -> "Decision":
    return dataclasses.replace(state.fallback_decision, reason=reason, reason_code=code)


def _checked(state: _Compiled, d: "Decision") -> "Decision":
    """An empty (or unreadable) allowed set becomes the fallback."""
    if d.source == "fallback":
        return d
    for name in state.choices:
        if not np.any(d.masks[name]):
            who = d.rule or d.source
            return _fallback(state, f"{who} allows no value of {name} in this mode", "empty_set")
    for name, (lo, hi) in d.intervals.items():
        lo_open, hi_open = _opens(d, name)
        if not (lo <= hi) or (lo == hi and (lo_open or hi_open)):  # also catches NaN bounds
            who = d.rule or d.source
            return _fallback(state, f"{who} allows an empty interval [{lo}, {hi}] for {name}", "empty_set")
    return d


def _opens(d: "Decision", name: str) -> tuple[bool, bool]:
    opens = getattr(d, "interval_open", None) or {}
    return opens.get(name, (False, False))


def _mode_dict(state: _Compiled, mode: Any) -> dict[str, Any]:
    """The mode as {name: value} for logs and novel-mode reports (best effort, never raises)."""
    try:
        if isinstance(mode, Mapping):
            return {str(k): _jsonable(v) for k, v in mode.items()}
        vals = list(np.asarray(mode, dtype=object).reshape(-1))
        names = list(state.mode_names) + [f"_{i}" for i in range(len(state.mode_names), len(vals))]
        return {n: _jsonable(v) for n, v in zip(names, vals)}
    except Exception:
        return {"_unreadable": repr(mode)[:200]}


def _jsonable(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return repr(v)


def _allowed_sets(state: _Compiled, d: "Decision") -> dict[str, Any]:
    """The allowed set in rule-file values: a list of choices, or {"lo": LO, "hi": HI}."""
    out: dict[str, Any] = {}
    for name, vals in state.choices.items():
        m = d.masks[name]
        out[name] = [vals[i] for i in range(len(vals)) if m[i]]
    for name, (lo, hi) in d.intervals.items():
        out[name] = {"lo": float(lo), "hi": float(hi)}
    return out


# ---------------------------------------------------------------------- filtering


def _filter_one(state: _Compiled, d: "Decision", name: str, action: Any, probs: Any) -> tuple[Any, bool, Any, Any]:
    """(applied, proposal allowed?, proposed value, applied value) for one control."""
    if name not in state.choices:  # interval: clip (in rule units; env units through `units`)
        lo, hi = d.intervals[name]
        lo_open, hi_open = _opens(d, name)
        if lo_open:  # a strict end: the nearest float inside
            lo = math.nextafter(lo, math.inf)
        if hi_open:
            hi = math.nextafter(hi, -math.inf)
        raw = float(np.asarray(action, dtype=float).reshape(-1)[0])
        scale, offset = state.units.get(name, (1.0, 0.0))
        x = raw if name not in state.units else (raw - offset) / scale
        if math.isnan(x):
            y = min(max(state.fallback_values[name], lo), hi)
            return scale * y + offset, False, x, y
        y = min(max(x, lo), hi)
        if y == x:
            return raw, True, x, y
        return (y if name not in state.units else scale * y + offset), False, x, y
    vals = state.choices[name]
    mask = d.masks[name]
    idx = action if type(action) is int and 0 <= action < len(vals) else _as_index(action, len(vals))
    if idx is not None and mask[idx]:
        return idx, True, vals[idx], vals[idx]
    choice = _preferred(np.asarray(mask, dtype=bool), probs) if probs is not None else None
    if choice is None:
        allowed = mask.tolist()
        if idx is None:  # an invalid proposal has no value to be near; take the fallback if allowed
            fb = state.fallback_index[name]
            choice = fb if allowed[fb] else allowed.index(True)
        else:  # precomputed: choices by distance in value (symbolic: declaration order)
            choice = next(j for j in state.nearest[name][idx] if allowed[j])
    return choice, False, (vals[idx] if idx is not None else action), vals[choice]


def _as_index(action: Any, n: int) -> int | None:
    """The choice index of a proposal (an int, a numpy integer, an integral float, a 1-element
    array), or None if it is not a valid index."""
    try:
        arr = np.asarray(action)
        if arr.size != 1 or arr.dtype.kind not in "iuf":
            return None
        x = arr.reshape(-1)[0].item()
        if isinstance(x, float) and not (math.isfinite(x) and x == int(x)):
            return None
        i = int(x)
    except Exception:
        return None
    return i if 0 <= i < n else None


def _preferred(mask: np.ndarray, probs: Any) -> int | None:
    try:
        p = np.asarray(probs, dtype=float).reshape(-1)
    except Exception:
        return None
    if p.shape[0] != mask.shape[0]:
        return None
    score = np.where(mask & ~np.isnan(p), p, -np.inf)
    if not np.any(score > -np.inf):
        return None
    return int(np.argmax(score))


def _filter_mapping(state: _Compiled, d: "Decision", action: Mapping[str, Any]) -> tuple[dict, bool, dict, dict]:
    applied: dict[str, Any] = {}
    allowed = True
    for name, value in action.items():
        if name not in state.fallback_values:
            raise ValueError(f"ruleset {state.ir.name!r} has no control {name!r}")
        # discrete controls are given by value here (a choice or symbol); an unknown value is
        # an invalid proposal and is replaced like one
        proposal = _index_of(state.choices[name], value) if name in state.choices else value
        _, ok, _, av = _filter_one(state, d, name, proposal, None)
        applied[name] = av
        allowed = allowed and ok
    return applied, allowed, dict(action), dict(applied)


def _index_of(values: tuple[Any, ...], value: Any) -> int:
    for i, v in enumerate(values):
        if isinstance(v, str) and v == value:
            return i
        if not isinstance(v, str) and not isinstance(value, str):
            try:
                if float(value) == v:
                    return i
            except (TypeError, ValueError):
                return -1
    return -1


# ---------------------------------------------------------------------- lookahead


class _BadStep:
    """A forecast step that could not be read; decides as the fallback."""

    def __init__(self, why: str) -> None:
        self.why = why


def _is_distribution(item: Any) -> bool:
    if isinstance(item, (Mapping, str, bytes, np.ndarray)) or not isinstance(item, Sequence) or not item:
        return False
    return all(
        isinstance(p, (tuple, list))
        and len(p) == 2
        and isinstance(p[1], (Mapping, Sequence, np.ndarray))
        and not isinstance(p[1], (str, bytes))
        for p in item
    )


def _support(item: Any, eps: float) -> list[tuple[float, Any]]:
    """[(normalised weight, mode)] with weight >= eps, most probable first."""
    if not _is_distribution(item):
        return [(1.0, item)]
    pairs = [(float(w), m) for w, m in item]
    if any(not math.isfinite(w) or w < 0 for w, _ in pairs):
        raise ValueError("weights must be finite and non-negative")
    total = sum(w for w, _ in pairs)
    if total <= 0:
        raise ValueError("weights sum to zero")
    pairs = sorted(((w / total, m) for w, m in pairs), key=lambda p: -p[0])  # stable: ties keep order
    kept = [p for p in pairs if p[0] >= eps]
    return kept or pairs[:1]


_CHECKED_CACHE = 1024  # static decisions of one rule file are few; moving ones are not cached
_BATCH_MIN = 16  # below this many modes the generated single-mode path is faster than a batch


def _decide_many(state: _Compiled, modes: list[Any]) -> list["Decision"]:
    """Decide every mode; through `decide_batch` when there are many, else one by one."""
    if len(modes) >= _BATCH_MIN:
        try:
            return _decide_batch(state, modes)
        except Exception:
            pass  # an encoding the batch path does not take: the scalar path decides (and explains)
    return [_decide_one(state, m) for m in modes]


def _decide_one(state: _Compiled, m: Any) -> "Decision":
    if isinstance(m, _BadStep):
        return _fallback(state, m.why, "error")
    try:
        return _checked(state, state.ruleset.decide(m))
    except Exception as exc:
        return _fallback(state, f"internal error: {type(exc).__name__}: {exc}", "error")


def _decide_batch(state: _Compiled, modes: list[Any]) -> list["Decision"]:
    ir = state.ir
    X = np.array([_encode(state, m) for m in modes], dtype=float).reshape(len(modes), len(state.mode_names))
    batch = state.ruleset.decide_batch(X)
    names = [r.name for r in ir.rules]
    template = state.fallback_decision
    out: list[Decision] = []
    for i, m in enumerate(modes):
        k = int(batch.rule_index[i])
        if k == -2:  # a fallback: the scalar path gives the exact reason text
            out.append(_decide_one(state, m))
            continue
        masks = {name: batch.masks[name][i] for name in batch.masks}
        intervals = {name: (float(v[i, 0]), float(v[i, 1])) for name, v in batch.intervals.items()}
        opens = {name: (bool(v[i, 0]), bool(v[i, 1])) for name, v in batch.interval_open.items()}
        d = dataclasses.replace(
            template,
            rule=names[k] if k >= 0 else None,
            index=k if k >= 0 else None,
            source="rule" if k >= 0 else "otherwise",
            masks=masks,
            intervals=intervals,
            **({"interval_open": opens} if hasattr(template, "interval_open") else {}),
        )
        out.append(_checked(state, d))
    return out


def _encode(state: _Compiled, m: Any) -> list[float]:
    """A mode as a batch row (enumeration members as their index); anything odd raises."""
    if isinstance(m, _BadStep):
        raise ValueError(m.why)
    if not isinstance(m, Mapping):
        row = [float(x) for x in m]
        if len(row) != len(state.mode_names):
            raise ValueError("wrong length")
        return row
    if set(m) - set(state.mode_names):
        raise ValueError("unknown mode variable")
    row = []
    for var in state.ir.mode:
        value = m.get(var.name, math.nan)
        if isinstance(value, str):
            if var.kind != "enum" or value not in var.members:
                raise ValueError("not a member")
            value = var.members.index(value)
        row.append(float(value))
    return row


def _intersect(state: _Compiled, ds: list["Decision"]) -> "Decision":
    """Conservative allowed set of a distribution (ds[0] is the most probable mode's decision)."""
    top = ds[0]
    masks = {}
    for name in state.choices:
        m = np.logical_and.reduce([np.asarray(d.masks[name], dtype=bool) for d in ds])
        masks[name] = m if m.any() else np.asarray(top.masks[name], dtype=bool).copy()
    intervals = {}
    for name in top.intervals:
        lo = max(float(d.intervals[name][0]) for d in ds)
        hi = min(float(d.intervals[name][1]) for d in ds)
        intervals[name] = (lo, hi) if lo <= hi else tuple(top.intervals[name])
    return dataclasses.replace(
        top, masks=masks, intervals=intervals, out_of_space=any(d.out_of_space for d in ds)
    )
