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
* interval (continuous action or param): the proposal clipped into the interval (NaN, or a
  proposal that is not a number: the fallback value, clipped).

Lookahead (`prepare`): a forecast step that is a distribution gets the exact intersection of the
allowed sets of its modes with weight >= eps (open ends kept), or the fallback ("empty_set") where
that is empty: no action suits every likely mode.

Decisions are immutable all the way down (read-only mappings and arrays; they are shared) and
their interval ends are floats of the exact allowed set (docs/robustness.md).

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

import os
import warnings
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np


from numerla_dsl.float_sets import affine_interval
from runtime.embedding.monitor.lookahead import _CHECKED_CACHE, _BadStep, _decide_many, _intersect, _support
from runtime.embedding.monitor.policy import _filter_mapping, _filter_one
from runtime.embedding.monitor.records import FALLBACK, OTHERWISE, Assessment, Features, FilterRecord, ForecastStep, ModeInput, MonitorStats, NovelCandidate
from runtime.embedding.monitor.serialise import allowed_sets, mode_dict
from runtime.embedding.monitor.state import _Compiled, _checked, _compile, _fallback, _one_hot, _opens, _saturate

if TYPE_CHECKING:
    from numerla_dsl.compiled import Decision, Ruleset
    from runtime.embedding.audit import AuditLog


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
            from runtime.embedding.audit import AuditLog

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

    def allowed_sets(self, decision: "Decision") -> dict[str, Any]:
        """`decision`'s allowed sets as the audit log records them: each discrete control's list of
        allowed values, each interval control's {"lo": LO, "hi": HI} (what replay compares)."""
        return allowed_sets(self._state, decision)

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
        if name not in state.choices:  # a configuration error: warn once, never raise into the loop
            kind = "an interval control (use interval())" if name in state.fallback_values else "not a control"
            self._warn_once(f"mask:{name}", f"numerla monitor: mask({name!r}): {name!r} is {kind} of ruleset "
                            f"{state.ir.name!r}; an empty mask is returned")
            return np.zeros(0, dtype=bool)
        try:
            return np.asarray(a.decision.masks[name], dtype=bool)
        except Exception:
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
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # GeneratorExit, SystemExit too: a sensor must not stop the loop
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
        if name not in state.units:
            return lo, hi, lo_open, hi_open
        scale, offset = state.units[name]
        env = affine_interval(lo, hi, lo_open, hi_open, scale, offset)  # rounded inwards
        if env is None:  # (the fallback's point whose image is no float: the nearest one)
            e = scale * lo + offset
            return e, e, False, False
        return env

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
        normalised) the allowed set is the exact intersection of the allowed sets of every mode with
        weight >= `eps` (open ends kept: `p < 2` and `p >= 2` meet in nothing); the decision's rule /
        source are the most probable mode's. Where the intersection is empty for some control, no
        action suits every likely mode: the step gets the fallback (reason code "empty_set"). Never
        raises: a step that cannot be read gets the fallback, and a forecast that is not a sequence
        (None) has no steps."""
        state = self._state
        steps: list[list[tuple[float, Any]]] = []
        try:
            items = list(forecast)
        except Exception:  # None, a number: no steps
            return []
        for item in items:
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
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # GeneratorExit, SystemExit too: a sensor must not stop the loop
            return self._feature_failure(state, exc, step)
        return self._decide_mode(state, mode, step)

    def _feature_failure(self, state: _Compiled, exc: BaseException, step: int) -> Assessment:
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
        return self._count(Assessment(d, mode_dict(state, mode), step, clamped))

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
                    "from runtime.embedding.highway_features."))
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
            self.audit.write(kind, state.ir.name, a, rec, allowed_sets(state, a.decision), state.action)
        except Exception:  # a full disk must not stop the car
            self.stats.audit_errors += 1
