"""`numerla compile FILE --target onnx -o FILE.onnx`: the SSC function as an ONNX graph.

The graph maps a batch of modes, `modes: double[N, n_mode_vars]` (columns in declaration order,
enumerations as member indices, exactly what `Ruleset.decide_batch` takes), to

* `mask_<control>: bool[N, n_choices]` for each discrete control (the allowed choices);
* `interval_<control>: double[N, 2]` and `interval_open_<control>: bool[N, 2]` for each interval
  control with constant bounds;
* `rule_index: int64[N]` (-1 otherwise, -2 fallback), `reason: int8[N]` (index into
  `compiled.REASON_CODES`), `bad_column: int64[N]`, `out_of_space: bool[N]`;

equal to `decide_batch`'s arrays bit for bit. `append_mask` fuses it with an exported policy so
that the policy's logits of the disallowed choices become -inf in the same graph.

Exactness: inputs stay float64. A row over one variable is a comparison with a float threshold
from `compiled.float_threshold` (exact for every double). A row over several variables,
`sum c_p x_p + k > 0`, is multiplied by the common denominator D of its rationals, so that it reads
`sum N_p x_p + K` with integers N_p, K; each product `N_p * x_p` is split exactly into two doubles
(Dekker's product with Veltkamp's splitting: every partial product is an integer times a multiple
of 2^-1074, so it is exact even for subnormal x), and the doubles are summed into a
non-overlapping expansion with Knuth's TwoSum (Shewchuk's Grow-Expansion); the sign of the row is
the sign of the expansion's largest non-zero component. Nothing is rounded, so no near-tie can
flip. This needs |N_p| < 2^53 and magnitudes far below the float range (checked; else SSC041).

Not expressible (refused with SSC041, naming the construct): interval bounds that move with the
mode; atoms that are not linear (v2 products and calls), which would need products of two inputs.

onnx is an optional dependency (`pip install 'numerla[embed]'`), imported only here.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.diagnostics import Code
from numerla_dsl.float_sets import float_interval
from numerla_dsl.compiled import Ruleset, float_threshold
from numerla_dsl.target import TargetError, refusal

INEXACT_IN_ONNX = Code(
    "SSC041",
    "error",
    "the ONNX target cannot express this construct exactly",
    """
What it finds: a construct that `numerla compile --target onnx` cannot express exactly in ONNX
operators: interval controls (the graph outputs masks over discrete choices), or an atom whose
exact evaluation needs more than float64 error-free arithmetic (a product of mode variables, or
magnitudes so large that the error-free products could overflow).

Why it matters: the mask graph must agree with the compiled function on every mode; a float
comparison that is wrong near a threshold would let a forbidden action through.

Example:
    rule fast: when v * v > 100 allow throttle <= 0     # SSC041 with --target onnx

Fix: use the C target for such files, or write the guard linearly (`v > 10` for v >= 0).
""",
)


OPSET = 17
_SPLITTER = 134217729.0  # 2^27 + 1: Veltkamp's split of a double into two 26-bit halves
_MAX_MAG = 2.0**990  # |x| and |N x| stay below this: splitting and TwoSum cannot overflow


class OnnxMissing(ImportError):
    """onnx is not installed."""


def _onnx() -> Any:
    try:
        import onnx
    except ImportError as exc:
        raise OnnxMissing("--target onnx needs the onnx package: pip install 'numerla[embed]'") from exc
    return onnx


def _split(a: float) -> tuple[float, float]:
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


class _Graph:
    """A growing list of ONNX nodes with fresh names (the builder the generators share)."""

    def __init__(self, onnx: Any):
        self.onnx, self.h = onnx, onnx.helper
        self.nodes: list[Any] = []
        self.inits: list[Any] = []
        self._n = 0
        self._consts: dict[tuple, str] = {}

    def name(self, hint: str = "t") -> str:
        self._n += 1
        return f"{hint}_{self._n}"

    def op(self, kind: str, *inputs: str, hint: str = "t", **attrs: Any) -> str:
        out = self.name(hint)
        self.nodes.append(self.h.make_node(kind, list(inputs), [out], **attrs))
        return out

    def const(self, value: Any, dtype: Any) -> str:
        arr = np.asarray(value, dtype=dtype)
        key = (arr.dtype.str, arr.shape, arr.tobytes())
        if key not in self._consts:
            name = self.name("c")
            self.inits.append(self.onnx.numpy_helper.from_array(arr, name))
            self._consts[key] = name
        return self._consts[key]

    def f(self, x: float) -> str:
        return self.const(x, np.float64)

    def select(self, c: str, a: str, b: str) -> str:
        """`c ? a : b` for booleans (onnxruntime has no boolean Where), with broadcasting."""
        return self.op("Or", self.op("And", c, a), self.op("And", self.op("Not", c), b))

    # exact arithmetic on double tensors
    def two_sum(self, a: str, b: str) -> tuple[str, str]:
        s = self.op("Add", a, b)
        bb = self.op("Sub", s, a)
        err = self.op("Add", self.op("Sub", a, self.op("Sub", s, bb)), self.op("Sub", b, bb))
        return s, err

    def two_prod_const(self, n: float, x: str, x_hi: str, x_lo: str) -> tuple[str, str]:
        """(p, e) with p + e = n * x exactly (n an integer-valued double below 2^53)."""
        n_hi, n_lo = _split(n)
        p = self.op("Mul", self.f(n), x)
        t = self.op("Sub", self.op("Mul", self.f(n_hi), x_hi), p)
        t = self.op("Add", t, self.op("Mul", self.f(n_hi), x_lo))
        t = self.op("Add", t, self.op("Mul", self.f(n_lo), x_hi))
        return p, self.op("Add", t, self.op("Mul", self.f(n_lo), x_lo))


def _exact_int_parts(k: int) -> list[float]:
    """Doubles whose exact sum is the integer k (greedy: each takes the rest's nearest double)."""
    parts = []
    while k:
        f = float(k)
        parts.append(f)
        k -= int(f)
    return parts


class _Generator:
    def __init__(self, rs: Ruleset, path: str | None):
        self.onnx = _onnx()
        self.rs, self.ir, self.low = rs, rs.ir, rs.lowered()
        self.path = path or rs.ir.source_path
        self.g = _Graph(self.onnx)
        self.rows: dict[int, str] = {}
        self.splits: dict[int, tuple[str, str]] = {}
        self._owner: Any = None  # the rule being translated, for the position of a refusal

    def refuse(self, message: str, node: Any = None, rule: str | None = None) -> TargetError:
        return TargetError([refusal(INEXACT_IN_ONNX.code, message, node, self.path, rule)])

    # -- atoms ---------------------------------------------------------------------------------
    def row(self, rid: int) -> str:
        if rid in self.rows:
            return self.rows[rid]
        g, row = self.g, self.low.rows[rid]
        if len(row.coeffs) == 1:
            p, c = row.coeffs[0]
            up = c > 0
            t = -row.const if up else row.const
            op = (">" if row.strict else ">=") if up else ("<" if row.strict else "<=")
            fop, f = float_threshold(Fraction(t), op)  # type: ignore[misc]
            kind = {">": "Greater", ">=": "GreaterOrEqual", "<": "Less", "<=": "LessOrEqual"}[fop]
            out = g.op(kind, self.cols[p], g.f(f), hint=f"row{rid}")
        else:
            out = self._exact_row(rid, row)
        self.rows[rid] = out
        return out

    def _split_col(self, p: int) -> tuple[str, str]:
        if p not in self.splits:
            g, x = self.g, self.cols[p]
            c = g.op("Mul", g.f(_SPLITTER), x)
            hi = g.op("Sub", c, g.op("Sub", c, x))
            self.splits[p] = (hi, g.op("Sub", x, hi))
        return self.splits[p]

    def _exact_row(self, rid: int, row: Any) -> str:
        g = self.g
        D = 1
        for _, c in row.coeffs:
            D = D * c.denominator // math.gcd(D, c.denominator)
        D = D * row.const.denominator // math.gcd(D, row.const.denominator)
        parts: list[str] = []
        for p, c in row.coeffs:
            n = int(c * D)
            mag = float(max(abs(self.ir.mode[p].lo), abs(self.ir.mode[p].hi)))
            if abs(n) >= 2**53 or mag * abs(n) > _MAX_MAG or mag > _MAX_MAG / _SPLITTER:
                raise self.refuse(
                    f"the atom over {', '.join(self.ir.mode[q].name for q, _ in row.coeffs)} has a coefficient or "
                    f"range too large for exact float64 products (coefficient {c}, |{self.ir.mode[p].name}| <= {mag:g})"
                )
            hi, lo = self._split_col(p)
            parts += list(g.two_prod_const(float(n), self.cols[p], hi, lo))
        parts += [g.f(v) for v in _exact_int_parts(int(row.const * D))]
        # Grow-Expansion: add each double to a non-overlapping expansion (components ascending)
        expansion = [parts[0]]
        for b in parts[1:]:
            q, grown = b, []
            for e in expansion:
                q, h = g.two_sum(q, e)
                grown.append(h)
            expansion = grown + [q]
        zero = g.f(0.0)
        positive = nonzero = None
        for e in expansion:  # the last non-zero component is the largest: it has the sign
            nz = g.op("Not", g.op("Equal", e, zero))
            pos = g.op("Greater", e, zero)
            if positive is None:
                positive, nonzero = pos, nz
            else:
                positive = g.select(nz, pos, positive)
                nonzero = g.op("Or", nonzero, nz)
        if row.strict:
            return positive
        return g.op("Or", positive, g.op("Not", nonzero), hint=f"row{rid}")

    def tree(self, t: tuple) -> str:
        g = self.g
        kind = t[0]
        if kind == "const":
            return self.true if t[1] else self.false
        if kind == "row":
            return self.row(t[1])
        if kind == "poly":  # (v2) products of inputs have no error-free float64 form here
            from numerla_dsl.nonlinear import text

            atom = self.low.polys[t[1]]
            owner = self._owner
            raise self.refuse(
                f"the ONNX target cannot express `{text(atom.expr)} {'>' if atom.strict else '>='} 0` exactly: "
                "a product of mode variables or a min/max/abs call; use --target c for this file",
                owner, getattr(owner, "name", None),
            )
        if kind == "enum":
            _, p, idx = t
            out = None
            for m in sorted(idx):
                eq = g.op("Equal", self.cols[p], g.f(float(m)))
                out = eq if out is None else g.op("Or", out, eq)
            return out
        parts = [self.tree(k) for k in t[1]]
        out = parts[0]
        for part in parts[1:]:
            out = g.op("And" if kind == "and" else "Or", out, part)
        return out

    # -- the graph -----------------------------------------------------------------------------
    def check(self) -> None:
        forbids = getattr(self.ir, "forbids", None)
        if forbids:  # (v2) every decision is intersected with the forbids that hold: not built here
            f = forbids[0]
            raise self.refuse(f"the ONNX target cannot express `forbid {f.name}` yet (a decision intersected "
                              "with every forbid that holds)", f, getattr(f, "name", None))
        for plan, owner in list(zip(self.low.plans, self.ir.rules)) + [(self.low.otherwise, self.ir.otherwise)]:
            if plan is None:
                continue
            for name, iv in plan.intervals.items():
                if iv.lowers or iv.uppers:
                    node = next((c for c in owner.allow.constraints if c.control == name and isinstance(c, I.Bound)), owner)
                    raise self.refuse(
                        f"the ONNX target cannot express `{getattr(node, 'text', None) or name}`: a bound of the "
                        f"interval control {name!r} that moves with the mode",
                        node, getattr(owner, "name", None),
                    )

    def build(self) -> Any:
        self.check()
        onnx, h, g, ir = self.onnx, self.g.h, self.g, self.ir
        n_mode, n_rules = len(ir.mode), len(ir.rules)
        n_plans = n_rules + 2
        X = "modes"
        self.cols = {p: g.op("Gather", X, g.const(p, np.int64), axis=1, hint=f"col_{v.name}") for p, v in enumerate(ir.mode)}
        # boolean constants broadcast to [N]: from a comparison that is false for every value
        zeros = g.op("Mul", g.f(0.0), g.op("Gather", X, g.const(0, np.int64), axis=1))  # NaN for NaN/inf
        self.false = g.op("And", g.op("Equal", zeros, zeros), g.op("Not", g.op("Equal", zeros, zeros)))
        self.true = g.op("Not", self.false)
        zeros_i = g.op("Cast", self.false, to=onnx.TensorProto.INT64)
        # 1. the mode space, first bad column wins
        reason = g.op("Cast", zeros_i, to=onnx.TensorProto.INT8)
        bad_col = g.op("Sub", zeros_i, g.const(1, np.int64))
        valid = self.true
        for p in reversed(range(n_mode)):
            v, x = ir.mode[p], self.cols[p]
            if isinstance(v, I.RealVar):
                lo, hi = float_threshold(Fraction(v.lo), ">="), float_threshold(Fraction(v.hi), "<=")
                ok = g.op("And", g.op({">=": "GreaterOrEqual", ">": "Greater"}[lo[0]], x, g.f(lo[1])),
                          g.op({"<=": "LessOrEqual", "<": "Less"}[hi[0]], x, g.f(hi[1])))
                default = 4
            else:
                ok = g.op("And", g.op("And", g.op("GreaterOrEqual", x, g.f(0.0)), g.op("Less", x, g.f(float(len(v.members))))),
                          g.op("Equal", x, g.op("Floor", x)))
                default = 5
            bad = g.op("Not", ok)
            code = g.op("Where", g.op("IsNaN", x), g.const(2, np.int8),
                        g.op("Where", g.op("IsInf", x), g.const(3, np.int8), g.const(default, np.int8)))
            reason = g.op("Where", bad, code, reason)
            bad_col = g.op("Where", bad, g.const(p, np.int64), bad_col)
            valid = g.op("And", valid, ok)
        # 2. guards: the first rule that holds
        plan = g.op("Add", zeros_i, g.const(n_rules, np.int64))
        for k in reversed(range(n_rules)):
            self._owner = ir.rules[k]
            plan = g.op("Where", self.tree(self.low.guards[k]), g.const(k, np.int64), plan)
        if self.low.otherwise is None:
            none = g.op("And", g.op("Equal", plan, g.const(n_rules, np.int64)), valid)
            reason = g.op("Where", none, g.const(6, np.int8), reason)
            plan = g.op("Where", none, g.const(n_rules + 1, np.int64), plan)
        plan = g.op("Where", valid, plan, g.const(n_rules + 1, np.int64))
        # 3. allowed sets: tables by plan, the moving choices, emptiness
        plans = list(self.low.plans) + [self.low.otherwise]
        static_empty = np.zeros(n_plans, dtype=bool)
        for k, p in enumerate(plans):
            if p is not None:
                static_empty[k] = any(not d.static.any() for d in p.discrete.values()) or any(
                    iv.static_empty or float_interval(iv.lo, iv.lo_open, iv.hi, iv.hi_open) is None  # no float in it
                    for iv in p.intervals.values())
        empty = g.op("Gather", g.const(static_empty, np.bool_), plan)
        masks: dict[str, str] = {}
        for ctl in ir.controls:
            if isinstance(ctl, I.Interval):
                continue
            tab = np.zeros((n_plans, len(ctl.choices)), dtype=bool)
            for k, p in enumerate(plans):
                if p is not None:
                    tab[k] = p.discrete[ctl.name].static
            tab[-1] = self.low.fallback_masks[ctl.name]
            mask = g.op("Gather", g.const(tab, np.bool_), plan, axis=0)
            kills: dict[int, str] = {}
            dynamic_plans = []
            for k, p in enumerate(plans):
                if p is None or static_empty[k] or not p.discrete[ctl.name].dynamic:
                    continue
                self._owner = ir.rules[k] if k < n_rules else ir.otherwise
                dynamic_plans.append(k)
                at_k = g.op("Equal", plan, g.const(k, np.int64))
                for choice, atoms in p.discrete[ctl.name].dynamic:
                    cond = self.tree(("and", list(atoms)) if len(atoms) > 1 else atoms[0])
                    kill = g.op("And", at_k, g.op("Not", cond))
                    kills[choice] = kill if choice not in kills else g.op("Or", kills[choice], kill)
            if kills:
                ax = g.const([1], np.int64)
                colsk = [g.op("Unsqueeze", kills.get(j, self.false), ax) for j in range(len(ctl.choices))]
                kill_m = g.op("Concat", *colsk, axis=1)
                mask = g.op("And", mask, g.op("Not", kill_m))
                anyc = None
                for j in range(len(ctl.choices)):
                    cj = g.op("Gather", mask, g.const(j, np.int64), axis=1)
                    anyc = cj if anyc is None else g.op("Or", anyc, cj)
                in_dyn = None
                for k in dynamic_plans:
                    at_k = g.op("Equal", plan, g.const(k, np.int64))
                    in_dyn = at_k if in_dyn is None else g.op("Or", in_dyn, at_k)
                empty = g.op("Or", empty, g.op("And", in_dyn, g.op("Not", anyc)))
            masks[ctl.name] = mask
        reason = g.op("Where", empty, g.const(7, np.int8), reason)
        plan = g.op("Where", empty, g.const(n_rules + 1, np.int64), plan)
        is_fb = g.op("Equal", plan, g.const(n_rules + 1, np.int64))
        is_fb2 = g.op("Unsqueeze", is_fb, g.const([1], np.int64))
        outputs = []
        for ctl in ir.controls:
            if isinstance(ctl, I.Interval):
                tab = np.zeros((n_plans, 2))
                otab = np.zeros((n_plans, 2), dtype=bool)
                for k, p in enumerate(plans):
                    if p is not None:
                        iv = p.intervals[ctl.name]  # the floats of the exact set, as Python reports them
                        got = float_interval(iv.lo, iv.lo_open, iv.hi, iv.hi_open) or (0.0, 0.0, False, False)
                        tab[k] = got[:2]
                        otab[k] = got[2:]
                tab[-1] = self.low.fallback_intervals[ctl.name]
                g.nodes.append(h.make_node("Gather", [g.const(tab, np.float64), plan], [f"interval_{ctl.name}"], axis=0))
                g.nodes.append(h.make_node("Gather", [g.const(otab, np.bool_), plan], [f"interval_open_{ctl.name}"], axis=0))
                outputs += [h.make_tensor_value_info(f"interval_{ctl.name}", onnx.TensorProto.DOUBLE, ["N", 2]),
                            h.make_tensor_value_info(f"interval_open_{ctl.name}", onnx.TensorProto.BOOL, ["N", 2])]
                continue
            fb = g.const(self.low.fallback_masks[ctl.name][None, :], np.bool_)
            g.nodes.append(h.make_node("Identity", [g.select(is_fb2, fb, masks[ctl.name])], [f"mask_{ctl.name}"]))
            outputs.append(h.make_tensor_value_info(f"mask_{ctl.name}", onnx.TensorProto.BOOL, ["N", len(ctl.choices)]))
        rule_of_plan = np.array(list(range(n_rules)) + [-1, -2], dtype=np.int64)
        g.nodes.append(h.make_node("Gather", [g.const(rule_of_plan, np.int64), plan], ["rule_index"]))
        g.nodes.append(h.make_node("Identity", [reason], ["reason"]))
        g.nodes.append(h.make_node("Where", [g.op("Equal", reason, g.const(0, np.int8)), g.op("Sub", zeros_i, g.const(1, np.int64)), bad_col], ["bad_column"]))
        oos = g.op("And", g.op("GreaterOrEqual", reason, g.const(1, np.int8)), g.op("LessOrEqual", reason, g.const(5, np.int8)))
        g.nodes.append(h.make_node("Identity", [oos], ["out_of_space"]))
        outputs += [
            h.make_tensor_value_info("rule_index", onnx.TensorProto.INT64, ["N"]),
            h.make_tensor_value_info("reason", onnx.TensorProto.INT8, ["N"]),
            h.make_tensor_value_info("bad_column", onnx.TensorProto.INT64, ["N"]),
            h.make_tensor_value_info("out_of_space", onnx.TensorProto.BOOL, ["N"]),
        ]
        graph = h.make_graph(
            g.nodes, f"numerla_{ir.name}",
            [h.make_tensor_value_info(X, onnx.TensorProto.DOUBLE, ["N", n_mode])], outputs, g.inits,
        )
        model = h.make_model(graph, opset_imports=[h.make_opsetid("", OPSET)], producer_name="numerla")
        model.doc_string = (
            f"The SSC function of ruleset {ir.name!r} ({ir.source_path or 'text'}): modes (float64, columns "
            f"{', '.join(v.name for v in ir.mode)}; enumerations as member indices) -> allowed sets."
        )
        onnx.checker.check_model(model)
        return model


def generate(ruleset: Ruleset, path: str | None = None) -> Any:
    """The ONNX model (an `onnx.ModelProto`) of `ruleset`; TargetError (SSC041) if a construct
    cannot be expressed exactly; OnnxMissing without the onnx package."""
    return _Generator(ruleset, path).build()


def save(ruleset: Ruleset, out: Path, path: str | None = None) -> None:
    """Write the model atomically."""
    from numerla_dsl.atomic_write import atomic_write_bytes

    atomic_write_bytes(out, generate(ruleset, path).SerializeToString())


def append_mask(policy: Any, mask_model: Any, logits: str, control: str, output: str = "masked_logits") -> Any:
    """One model from an exported policy and a mask graph: the policy's inputs plus `modes`, and an
    output `output` = the policy's `logits` where the rules allow the choice of `control`, else -inf.

    `logits` is the name of the policy output with one logit per choice, in the choices' order;
    the other outputs of both models stay outputs."""
    onnx = _onnx()
    from onnx import compose, helper

    mask_model = compose.add_prefix(mask_model, "ssc/")
    opset = max([o.version for o in policy.opset_import if o.domain in ("", "ai.onnx")] + [OPSET])
    policy = onnx.version_converter.convert_version(policy, opset) if opset != _opset(policy) else policy
    mask_model = onnx.version_converter.convert_version(mask_model, opset) if opset != OPSET else mask_model
    out_info = next((o for o in policy.graph.output if o.name == logits), None)
    if out_info is None:
        raise ValueError(f"the policy has no output {logits!r}; outputs: {[o.name for o in policy.graph.output]}")
    elem = out_info.type.tensor_type.elem_type
    np_type = onnx.helper.tensor_dtype_to_np_dtype(elem)
    neg_inf = onnx.numpy_helper.from_array(np.array(-np.inf, dtype=np_type), "ssc/neg_inf")
    graph = helper.make_graph(
        list(policy.graph.node) + list(mask_model.graph.node)
        + [helper.make_node("Where", [f"ssc/mask_{control}", logits, "ssc/neg_inf"], [output])],
        f"{policy.graph.name}_with_ssc_mask",
        [*policy.graph.input, *[helper.make_tensor_value_info("ssc/modes", onnx.TensorProto.DOUBLE, ["N", _n_cols(mask_model)])]],
        [*policy.graph.output, *mask_model.graph.output,
         helper.make_tensor_value_info(output, elem, [d.dim_param or d.dim_value for d in out_info.type.tensor_type.shape.dim])],
        [*policy.graph.initializer, *mask_model.graph.initializer, neg_inf],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)], producer_name="numerla")
    onnx.checker.check_model(model)
    return model


def _opset(model: Any) -> int:
    return max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx"))


def _n_cols(model: Any) -> int:
    dims = model.graph.input[0].type.tensor_type.shape.dim
    return int(dims[1].dim_value)
