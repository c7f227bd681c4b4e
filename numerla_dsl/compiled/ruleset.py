"""`Ruleset`: the compiled SSC function of one rule file, over the guard, plan and evaluator
modules of this package.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from typing import Mapping, Sequence

import numpy as np

from numerla_dsl import deadline
from numerla_dsl import ir as I
from numerla_dsl.compiled.batch import BatchEvaluator
from numerla_dsl.compiled.codegen import SingleModeCodegen, _Beyond
from numerla_dsl.decision import Decision
from numerla_dsl.float_sets import point_float
from numerla_dsl.compiled.guards import _Compiler
from numerla_dsl.compiled.plans import Lowered, _AllowPlan, _plan_allow, allow_key
from numerla_dsl.compiled.torch_mask import TorchMask


# ----------------------------------------------------------------------------------------------
# The compiled function
# ----------------------------------------------------------------------------------------------


class Ruleset(SingleModeCodegen, BatchEvaluator, TorchMask):
    """The compiled SSC function of one rule file (see the module doc for the exactness argument)."""

    ir: I.RulesetIR
    mode_names: list[str]

    def __init__(self, ir: I.RulesetIR, *, lazy: bool = False):
        """`lazy`: compile the rules on demand, for one-shot users that decide a few modes (the
        analyses' replays): a chunk of `LAZY_CHUNK` rules (guards, plans, generated code) when a
        decision first reaches it, and a rule's code for a mode-dependent allowed set on its first
        decision. The same code and the same decisions as the default's, at a one-off cost at the
        decision that needs it; a malformed IR's ValueError (and lint's `DeadlineExceeded`) then
        comes from that decision. A monitor keeps the default: all code up front."""
        self.ir = ir
        self.mode_names = [v.name for v in ir.mode]
        self._lazy = lazy
        self._last: int | None = None  # (lazy) `decide_within`: no chunk after this rule is built
        self._compile()

    # -- construction / serialisation ---------------------------------------------------------
    @classmethod
    def from_ir(cls, ir: I.RulesetIR, *, lazy: bool = False) -> "Ruleset":
        return cls(ir, lazy=lazy)

    def to_json(self) -> str:
        return self.ir.model_dump_json(indent=2)

    @classmethod
    def from_json(cls, text: str | bytes) -> "Ruleset":
        """Load `numerla compile` output; ValueError (pydantic's ValidationError) on bad JSON, and
        ValueError listing every problem for a malformed IR (`numerla_dsl.ir_check`). A
        `safety_model` key (a file with `dynamics`) is validated too, and left out: the compiled
        function does not use it."""
        import json

        from numerla_dsl.dynamics_ir import SafetyModel
        from numerla_dsl.ir_check import problems

        try:
            doc = json.loads(text)
        except json.JSONDecodeError:
            doc = None
        if isinstance(doc, dict) and "safety_model" in doc:
            SafetyModel.model_validate_json(json.dumps(doc.pop("safety_model")))
            text = json.dumps(doc)
        ir = I.RulesetIR.model_validate_json(text)
        found = problems(ir)
        if found:
            raise ValueError(f"malformed ruleset IR {ir.name!r}: " + "; ".join(found))
        return cls(ir)

    def __repr__(self) -> str:
        return f"Ruleset({self.ir.name!r}, {len(self.ir.rules)} rules, mode={self.mode_names})"

    # -- public evaluation --------------------------------------------------------------------
    def decide(self, mode: Mapping[str, float | str | int] | Sequence[float] | np.ndarray) -> Decision:
        """The decision for one mode (a mapping, or a vector in declaration order).

        Values outside the mode space give the fallback with a reason; a wrong shape, an unknown
        name or a value of the wrong type raises ValueError.
        """
        t = type(mode)
        if t is dict:
            return self._fast_map(mode)
        if t is list or t is tuple:
            return self._fast_vec(mode)
        if isinstance(mode, np.ndarray) and mode.ndim == 1 and mode.dtype.kind in "biuf":
            return self._fast_vec(mode.tolist())
        return self._slow(mode)

    def decide_within(self, mode: Mapping[str, float | str | int] | Sequence[float] | np.ndarray,
                      last: int | None) -> Decision | None:
        """`decide(mode)`, or None where that needs rules after rule `last` that a lazy `Ruleset`
        has not compiled yet (no rule up to `last` holds at the mode, so rule `last` or an earlier
        one does not decide there): what a replay asking "does rule i decide here?" needs, without
        compiling the rest of the file. `last` None: `decide`. The default (eager) function, all
        compiled, always gives the decision."""
        if last is None or not self._lazy:
            return self.decide(mode)
        self._last = last
        try:
            return self.decide(mode)
        except _Beyond:
            return None
        finally:
            self._last = None

    def allows(self, decision: Decision, control: str, value: float | str) -> bool:
        """Whether `value` of `control` is in `decision`'s allowed set."""
        ctl = self._controls.get(control)
        if ctl is None:
            raise ValueError(f"unknown control {control!r}; known: {', '.join(self._controls)}")
        if isinstance(ctl, I.Interval):
            return decision.allows(control, value)
        try:
            k = self.choice_index(control, value)
        except ValueError:
            return False
        return bool(decision.masks[control][k])

    def choice_index(self, control: str, value: float | str) -> int:
        """Position of `value` among a discrete control's choices (ValueError when it is not one)."""
        ctl = self._controls.get(control)
        if ctl is None or isinstance(ctl, I.Interval):
            raise ValueError(f"{control!r} is not a discrete control")
        for k, c in enumerate(ctl.choices):
            if isinstance(ctl, I.SymbolicChoice):
                hit = c == value
            elif isinstance(value, str):
                hit = False
            elif isinstance(value, float):
                # A float stands for the decimal it was written as: 0.1 is the choice 1/10.
                hit = float(c) == value
            else:
                hit = c == Fraction(value)
            if hit:
                return k
        raise ValueError(f"{value!r} is not a choice of {control!r}")

    def lowered(self) -> "Lowered":
        """The compiled form that the code generators (`numerla_dsl.target`: C, ONNX) translate, so
        that every target decides from the same rows, guard trees and allowed-set plans as this one
        (complete for a lazy `Ruleset` too: every rule is planned first)."""
        self._plan_rules(len(self.ir.rules))
        return Lowered(
            rows=tuple(self._comp.rows),
            guards=tuple(self._guards),
            plans=tuple(self._plans),
            otherwise=self._other_plan,
            fallback_masks=dict(self._fallback_masks),
            fallback_intervals=dict(self._fallback_intervals),
            eps=self._eps,
            polys=tuple(self._comp.polys),
        )

    # -- compilation ----------------------------------------------------------------------------
    def _compile(self) -> None:
        ir = self.ir
        self._is_real = [isinstance(v, I.RealVar) for v in ir.mode]
        self._real_names = frozenset(v.name for v in ir.mode if isinstance(v, I.RealVar))
        comp = _Compiler(ir)
        self._comp = comp
        self._controls = {c.name: c for c in ir.controls}
        if len(self._controls) != len(ir.controls):
            raise ValueError("duplicate control names")
        if len(set(self.mode_names)) != len(self.mode_names):
            raise ValueError("duplicate mode variable names")
        self._fallback_masks, self._fallback_intervals = self._fallback_sets()
        self._guards: list = []  # per rule, in rule order: its guard in NNF and its allowed-set plan
        self._plans: list[_AllowPlan] = []
        self._other_plan: _AllowPlan | None = None
        self._planned_all = False
        self._known_plans: dict[tuple, _AllowPlan] = {}  # one plan per distinct allowed set (`allow_key`)
        if not self._lazy:
            self._plan_rules(len(ir.rules))
        self._build_single()
        self._batch_built = False  # the batch tables are built on the first batch call (`_batch`)

    def _plan_rules(self, upto: int) -> None:
        """The guards and plans of the rules before `upto` (and `otherwise`'s once all are), in
        rule order; lazily, on the first decision that reaches them (see `__init__`)."""
        comp, rules, known = self._comp, self.ir.rules, self._known_plans
        for k in range(len(self._guards), upto):
            if not k & 255:  # lint --timeout bounds the build for the witness replays (`deadline`)
                deadline.check("compiling the rules")
            r = rules[k]
            self._guards.append(comp.nnf(r.when))
            label = f"rule {r.name!r}"
            key = allow_key(r.allow)
            plan = known.get(key) if key is not None else None
            if plan is None:
                plan = _plan_allow(comp, r.allow, label)
                if key is not None:
                    known[key] = plan
            else:  # the same constraints: the same plan (its parts shared, read-only) but for the label
                plan = dataclasses.replace(plan, label=label)
            self._plans.append(plan)
        if upto >= len(rules) and not self._planned_all:
            ir = self.ir
            self._other_plan = _plan_allow(comp, ir.otherwise.allow, "otherwise") if ir.otherwise else None
            self._planned_all = True

    def _fallback_sets(self) -> tuple[dict[str, np.ndarray], dict[str, tuple[float, float]]]:
        masks: dict[str, np.ndarray] = {}
        intervals: dict[str, tuple[float, float]] = {}
        values = self.ir.fallback.values
        for ctl in self.ir.controls:
            if ctl.name not in values:
                raise ValueError(f"the fallback gives no value for {ctl.name!r}")
            v = values[ctl.name]
            if isinstance(ctl, I.Interval):
                if isinstance(v, str) or not (ctl.lo <= v <= ctl.hi):
                    raise ValueError(f"the fallback value {v} of {ctl.name!r} is outside [{ctl.lo}, {ctl.hi}]")
                f = point_float(Fraction(v), ctl.lo, ctl.hi)  # rounded inwards (float_sets)
                intervals[ctl.name] = (f, f)
            else:
                k = self.choice_index(ctl.name, v if isinstance(v, str) else Fraction(v))
                m = np.zeros(len(ctl.choices), dtype=bool)
                m[k] = True
                m.flags.writeable = False
                masks[ctl.name] = m
        unknown = set(values) - set(self._controls)
        if unknown:
            raise ValueError(f"the fallback names unknown control {sorted(unknown)[0]!r}")
        return masks, intervals

    def _decided(
        self,
        index: int | None,
        masks: dict[str, np.ndarray],
        intervals: dict[str, tuple[float, float]],
        interval_open: dict[str, tuple[bool, bool]],
    ) -> Decision:
        """The decision of rule `index`, or of `otherwise` when `index` is None."""
        return Decision.of_rule(self.ir, index, masks, intervals, interval_open)

    def _fallback(self, code: str, reason: str) -> Decision:
        return Decision.of_fallback(code, reason, self._fallback_masks, self._fallback_intervals)
