"""Single-mode code generation: `Ruleset.decide` runs a Python function generated for the rule
file (`if guard0: return ...`, straight-line float comparisons, exact near ties).
"""

from __future__ import annotations

import math
import numbers
import sys
from fractions import Fraction
from typing import Any, Sequence

import numpy as np

from numerla_dsl import deadline
from numerla_dsl import ir as I
from numerla_dsl import nonlinear as NL
from numerla_dsl.compiled.mode_input import _MISSING, _NUMBER_TYPES, raw_values, read_value
from numerla_dsl.decision import Decision, ReadOnlyDict, reason_text
from numerla_dsl.compiled.guards import _TINY, _U, _and, _Row, _Tree, float_threshold
from numerla_dsl.compiled.plans import _AllowPlan, _IntervalPlan, _plan_allow, _Side
from numerla_dsl.float_sets import ends_empty, float_interval, linear_end, linear_form, lower_end, sum_end, upper_end

CORE_CHUNK = 256  # lines of `_core` per generated function (`_core_chunks`)
LAZY_CHUNK = 64  # rules per chunk of `_core` built on first use (`Ruleset(lazy=True)`, `_lazy_chunk`)


class _Beyond(Exception):
    """(lazy) A decision reached a chunk after the rule `Ruleset.decide_within` asks about."""


class SingleModeCodegen:
    """The single-mode evaluator of `Ruleset` (a mixin: it reads the compiled guards and plans)."""

    # -- single mode ---------------------------------------------------------------------------
    def _row_code(self, rid: int, env: dict[str, Any]) -> str:
        """A Python boolean expression for row `rid` over locals x0, x1, ... (exact, see module doc)."""
        row = self._comp.rows[rid]
        if len(row.coeffs) == 1:
            return f"({self._one_row_code(rid)})"
        terms = []
        for p, c in row.coeffs:
            cf = float(c)
            terms.append(f"+ x{p}" if cf == 1.0 else f"- x{p}" if cf == -1.0 else f"+ {cf!r}*x{p}")
        expr = " ".join(terms)
        expr = (expr[2:] if expr.startswith("+ ") else expr) + f" + {float(row.const)!r}"
        eps = self._eps(row)
        env[f"_row{rid}"] = row
        args = "(" + ", ".join(f"x{i}" if isinstance(v, I.RealVar) else "0" for i, v in enumerate(self.ir.mode)) + ",)"
        return f"((_r := {expr}) > {eps!r} or (_r >= {-eps!r} and _row{rid}.exact({args})))"

    def _one_row_code(self, rid: int) -> str:
        """`x3 >= 1.25`: a row over one variable as one exact float comparison (`float_threshold`)."""
        text = self._row_text.get(rid)
        if text is None:
            comp = self._comp
            row = comp.rows[rid]
            p, c = row.coeffs[0]  # c is +1 or -1 (canonical rows)
            th = comp.thresholds.get(rid)
            if th is None:
                up = c.numerator > 0
                op = (">" if row.strict else ">=") if up else ("<" if row.strict else "<=")
                th = float_threshold(-row.const if up else row.const, op)  # type: ignore[assignment]
                assert not isinstance(th, bool)  # constant rows were folded at compile time
            text = self._row_text[rid] = f"x{p} {th[0]} {th[1]!r}"
        return text

    def _cond_code(self, tree: _Tree, env: dict[str, Any], in_and: bool = False) -> str:
        """`_tree_code` without the parentheses Python's precedence makes redundant (`and` binds
        tighter than `or`, comparisons tighter than both): the same expression, evaluated in the same
        order, for a whole `if` condition. Python's parser spends about 40 % of its time on the
        parentheses of a guard line, and compiling is a third of building the function."""
        kind = tree[0]
        if kind == "row":
            if len(self._comp.rows[tree[1]].coeffs) == 1:
                return self._one_row_code(tree[1])
            return self._row_code(tree[1], env)  # (parenthesised: an `or` over the near-tie)
        if kind == "enum":
            return self._enum_code(tree, env)
        if kind == "and":
            return " and ".join(self._cond_code(k, env, True) for k in tree[1])
        if kind == "or":
            text = " or ".join(self._cond_code(k, env) for k in tree[1])
            return f"({text})" if in_and else text
        return self._tree_code(tree, env)  # const, poly: as `_tree_code` writes them

    @staticmethod
    def _enum_code(tree: _Tree, env: dict[str, Any]) -> str:
        """An enumeration test over the member index i<p> (unparenthesised)."""
        _, p, idx = tree
        if len(idx) == 1:
            return f"i{p} == {next(iter(idx))}"
        name = f"_set{len(env)}"
        env[name] = idx
        return f"i{p} in {name}"

    def _args_tuple(self) -> str:
        return "(" + ", ".join(f"x{i}" if isinstance(v, I.RealVar) else "0" for i, v in enumerate(self.ir.mode)) + ",)"

    def _poly_code(self, pid: int, env: dict[str, Any]) -> str:
        """(v2) A non-linear atom: the float value against its error bound, exactly inside the band."""
        atom = self._comp.polys[pid]
        env[f"_poly{pid}"] = atom
        if atom.eps is None:
            return f"_poly{pid}.exact({self._args_tuple()})"
        pos = self._comp.pos
        expr = NL.py_code(atom.expr, lambda n: f"x{pos[n]}")
        return f"((_r := {expr}) > {atom.eps!r} or (_r >= {-atom.eps!r} and _poly{pid}.exact({self._args_tuple()})))"

    def _eps(self, row: _Row) -> float:
        """A bound on |float(row value) - exact value| for in-space modes, for any summation order."""
        n_real = sum(1 for v in self.ir.mode if isinstance(v, I.RealVar))
        mag = sum(abs(float(c)) * self._comp.mag[p] for p, c in row.coeffs) + abs(float(row.const))
        return 2.0 * (n_real + 4) * _U * mag * (1 + 1e-6) + _TINY

    def _tree_code(self, tree: _Tree, env: dict[str, Any]) -> str:
        kind = tree[0]
        if kind == "const":
            return "True" if tree[1] else "False"
        if kind == "row":
            return self._row_code(tree[1], env)
        if kind == "poly":
            return self._poly_code(tree[1], env)
        if kind == "enum":
            return f"({self._enum_code(tree, env)})"
        joiner = " and " if kind == "and" else " or "
        return "(" + joiner.join(self._tree_code(k, env) for k in tree[1]) + ")"

    def _static_decision(self, plan: _AllowPlan, index: int | None) -> Decision:
        """The decision of an allowed set that does not move with the mode (or its empty-set fallback)."""
        parts = self._static_parts(plan)
        if isinstance(parts, str):
            return self._fallback("empty_set", reason_text("empty_set", None, rule=plan.label, control=parts))
        return self._decided(index, *parts)

    def _static_parts(self, plan: _AllowPlan) -> Any:
        """A static plan's read-only masks, intervals and open ends (shared by the decisions of the
        rules with this allowed set: `plans.allow_key`), or the name of its first empty control."""
        got = self._static_cache.get(id(plan.discrete))
        if got is not None and got[0] is plan.discrete:  # (the dict kept in the entry: its id stays its own)
            return got[1]
        parts: Any = None
        for ctl in self.ir.controls:  # declaration order: the first empty control is the reason
            name = ctl.name
            if (name in plan.discrete and not plan.discrete[name].static.any()) or (
                name in plan.intervals and (plan.intervals[name].static_empty or _static_floats(plan.intervals[name]) is None)
            ):  # (an exact interval that holds no float is empty too: float_sets)
                parts = name
                break
        if parts is None:
            masks = {}
            for name, d in plan.discrete.items():
                m = d.static.copy()
                m.flags.writeable = False
                masks[name] = m
            floats = {n: _static_floats(iv) for n, iv in plan.intervals.items()}
            parts = (
                ReadOnlyDict(masks),
                ReadOnlyDict({n: (f[0], f[1]) for n, f in floats.items()}),  # type: ignore[index]
                ReadOnlyDict({n: (f[2], f[3]) for n, f in floats.items()}),  # type: ignore[index]
            )
        self._static_cache[id(plan.discrete)] = (plan.discrete, parts)
        return parts

    def _side_code(self, side: _Side) -> str:
        """A float expression for a moving bound, in the same operation order as `_side_values`."""
        if side.poly is not None:
            pos = self._comp.pos
            return NL.py_code(side.poly, lambda n: f"x{pos[n]}")
        expr = repr(float(side.const))
        for p, c in side.coeffs.items():
            expr = f"{float(c)!r}*x{p} + ({expr})"
        return expr

    def _deferred(self, plan: _AllowPlan, k: int, env: dict[str, Any], args: str):
        """A stand-in for `_dynK` that generates and compiles it on its first call, then replaces
        itself in the generated code's globals (later calls go straight to the real function)."""
        def first_call(*xs: Any) -> Decision:
            self._exec(self._plan_code(plan, k, env, args), f"<numerla ruleset {self.ir.name} rule {k}>")
            return env[f"_dyn{k}"](*xs)

        return first_call

    def _plan_code(self, plan: _AllowPlan, k: int | None, env: dict[str, Any], args: str, tag: str | None = None) -> str:
        """Generate `_dynK(args)`: the allowed set of a plan whose bounds move with the mode.

        Masks depend on the mode only through a few booleans (which moving choices survive), so the
        decisions (discrete only) or their mask dicts (with intervals) are cached by those booleans.
        """
        tag = tag or ("O" if k is None else str(k))
        lines = [f"def _dyn{tag}({args}):"]
        key_parts: list[str] = []
        for j, ctl in enumerate(self.ir.controls):
            name = ctl.name
            empty_name = f"_EMPTY{tag}_{len(env)}"
            env[empty_name] = self._fallback("empty_set", reason_text("empty_set", None, rule=plan.label, control=name))
            if name in plan.discrete:
                d = plan.discrete[name]
                if not d.static.any():
                    lines.append(f"    return {empty_name}")
                    break
                bits = []
                for _, atoms in d.dynamic:
                    var = f"b{len(key_parts) + len(bits)}"
                    lines.append(f"    {var} = {self._tree_code(_and(list(atoms)), env)}")
                    bits.append(var)
                key_parts += bits
                dyn_choices = {c for c, _ in d.dynamic}
                if bits and all(c in dyn_choices for c in np.nonzero(d.static)[0].tolist()):
                    lines.append(f"    if not ({' or '.join(bits)}): return {empty_name}")
                continue
            iv = plan.intervals[name]
            if iv.static_empty:
                lines.append(f"    return {empty_name}")
                break
            if iv.nonempty:
                lines.append(f"    if not {self._tree_code(_and(list(iv.nonempty)), env)}: return {empty_name}")
            if not (iv.lowers or iv.uppers):
                got = _static_floats(iv)
                if got is None:
                    lines.append(f"    return {empty_name}")
                    break
                lines.append(f"    lo_{j} = {got[0]!r}; loo_{j} = {got[2]}; hi_{j} = {got[1]!r}; hio_{j} = {got[3]}")
                continue
            # Float endpoints; where two candidate endpoints are within their error bounds of each
            # other (a near-tie: which one wins, or whether the end is open, may differ from the
            # exact answer) the interval is recomputed with Fractions.
            lo_vals, hi_vals = [repr(float(iv.lo))], [repr(float(iv.hi))]
            for end, sides, vals in (("l", iv.lowers, lo_vals), ("h", iv.uppers, hi_vals)):
                for i, sd in enumerate(sides):
                    lines.append(f"    v{end}{j}_{i} = {self._side_code(sd)}")
                    vals.append(f"v{end}{j}_{i}")
            tol = repr(self._tie_tolerance(iv))
            pairs = [(a, b) for g in (lo_vals, hi_vals) for ia, a in enumerate(g) for b in g[ia + 1 :]]
            pairs += [(a, b) for a in lo_vals for b in hi_vals if (a, b) != (lo_vals[0], hi_vals[0])]
            env[f"_IV{tag}_{j}"] = iv
            lines.append(f"    if {' or '.join(f'abs({a} - {b}) <= {tol}' for a, b in pairs)}:")
            lines.append(f"        r_{j} = _exiv(_IV{tag}_{j}, ({args},))")
            lines.append("    else:")
            # which side wins each end (-1: the static end); then that side's exact value is
            # rounded inwards (float_sets): the ends are floats of the exact set
            for end, sides, vals, better in (("lo", iv.lowers, lo_vals, ">"), ("hi", iv.uppers, hi_vals, "<")):
                lines.append(f"        {end}_{j} = {vals[0]}; {end}w_{j} = -1")
                for i, v in enumerate(vals[1:]):
                    lines.append(f"        if {v} {better} {end}_{j}: {end}_{j} = {v}; {end}w_{j} = {i}")
            lines.append(f"        r_{j} = _ends(_IV{tag}_{j}, low_{j}, hiw_{j}, ({args},))")
            lines.append(f"    if r_{j} is None: return {empty_name}")
            lines.append(f"    lo_{j}, hi_{j}, loo_{j}, hio_{j} = r_{j}")
            env["_exiv"] = self._exact_interval
            env["_ends"] = self._float_ends
        else:
            key = "(" + "".join(f"{b}, " for b in key_parts) + ")"
            env[f"_P{tag}"] = plan
            env[f"_C{tag}"] = {}
            rule = None if k is None else self.ir.rules[k].name
            source = "otherwise" if k is None else "rule"
            if not plan.intervals:
                lines.append(f"    key = {key}")
                lines.append(f"    d = _C{tag}.get(key)")
                lines.append(f"    if d is None: d = _C{tag}[key] = _mk(_P{tag}, {k}, key, True)")
                lines.append("    return d")
            else:
                lines.append(f"    key = {key}")
                lines.append(f"    ms = _C{tag}.get(key)")
                lines.append(f"    if ms is None: ms = _C{tag}[key] = _mk(_P{tag}, {k}, key, False)")
                ivj = [(j, c.name) for j, c in enumerate(self.ir.controls) if c.name in plan.intervals]
                ivs = ", ".join(f"{n!r}: (lo_{j}, hi_{j})" for j, n in ivj)
                ops = ", ".join(f"{n!r}: (loo_{j}, hio_{j})" for j, n in ivj)
                lines.append(
                    f"    return _Decision({rule!r}, {k}, {source!r}, None, None, False, ms, {{{ivs}}}, {{{ops}}})"
                )
        env["_mk"] = self._from_key
        env["_Decision"] = Decision
        return "\n".join(lines)

    def _side_err(self, sd: _Side) -> float:
        """A bound on |float value - exact value| of a moving bound, for in-space modes."""
        if sd.poly is not None:
            comp = self._comp
            got = NL.float_error(sd.poly, {n: comp.mag[i] for i, n in enumerate(comp.real_names) if n is not None})
            return math.inf if got is None else got[1]
        mag = sum(abs(float(c)) * self._comp.mag[p] for p, c in sd.coeffs.items()) + abs(float(sd.const))
        return 2.0 * (len(sd.coeffs) + 4) * _U * mag * (1 + 1e-6) + _TINY

    def _tie_tolerance(self, iv: _IntervalPlan) -> float:
        """Two candidate endpoints closer than this may be ordered differently than exactly."""
        errs = [self._side_err(sd) for sd in iv.lowers + iv.uppers]
        errs += [_U * abs(float(iv.lo)), _U * abs(float(iv.hi))]
        return min(2.01 * max(errs) + _TINY, sys.float_info.max)  # (max: every pair is a near-tie)

    def _float_ends(self, iv: _IntervalPlan, lw: int, hw: int, xs: Sequence[float]) -> tuple[float, float, bool, bool] | None:
        """The float interval (`float_sets`) when the lower end is side `lw` of `iv` and the upper
        side `hw` (-1: the static end); None where it holds no float."""
        ends = self._ends_cache.get(id(iv))
        if ends is None or ends[0] is not iv:  # (iv kept in the entry: its id stays its own)
            names = self._comp.real_names
            ends = self._ends_cache[id(iv)] = (
                iv, lower_end(iv.lo, iv.lo_open), upper_end(iv.hi, iv.hi_open),
                [_side_ender(sd, names) for sd in iv.lowers], [_side_ender(sd, names) for sd in iv.uppers],
            )
        _, static_lo, static_hi, lowers, uppers = ends
        lo, lo_open = static_lo if lw < 0 else lowers[lw](xs, True)
        hi, hi_open = static_hi if hw < 0 else uppers[hw](xs, False)
        if lo > hi or (lo == hi and (lo_open or hi_open)) or (lo_open and hi_open and ends_empty(lo, hi, True, True)):
            return None
        return lo, hi, lo_open, hi_open

    def _exact_interval(self, iv: _IntervalPlan, xs: Sequence[float]) -> tuple[float, float, bool, bool] | None:
        """The interval with Fractions (as the interpreter computes it), at an in-space mode, as
        floats of the exact set (`float_sets`); None where it holds no float."""
        lo, lo_open, hi, hi_open = iv.lo, iv.lo_open, iv.hi, iv.hi_open
        names = self._comp.real_names
        for sd in iv.lowers:
            b = sd.exact(xs, names)
            if b > lo:
                lo, lo_open = b, sd.strict
            elif b == lo:
                lo_open = lo_open or sd.strict
        for sd in iv.uppers:
            b = sd.exact(xs, names)
            if b < hi:
                hi, hi_open = b, sd.strict
            elif b == hi:
                hi_open = hi_open or sd.strict
        return float_interval(lo, lo_open, hi, hi_open)

    def _from_key(self, plan: _AllowPlan, index: int | None, key: tuple[bool, ...], whole: bool) -> Any:
        """The masks (or, without intervals, the whole decision) for one combination of moving choices."""
        masks: dict[str, np.ndarray] = {}
        it = iter(key)
        for name, d in plan.discrete.items():
            m = d.static.copy()
            for choice, _ in d.dynamic:
                if not next(it):
                    m[choice] = False
            m.flags.writeable = False
            masks[name] = m
        if not whole:
            return masks
        return self._decided(index, masks, {}, {})

    def _build_single(self) -> None:
        """Generate the single-mode Python functions for this rule file (numbers only, via repr).

        Eager: every rule's line of `_core` now, in chunks of `CORE_CHUNK` lines. Lazy: only the
        entry points; `_core` is a chain of chunks of `LAZY_CHUNK` rules, each planned, generated
        and compiled when a decision first reaches it (`_lazy_chunk`), so a few replays that stop
        early in the file cost a few chunks, not the whole file."""
        ir = self.ir
        env: dict[str, Any] = {"_slow": self._slow, "_BOOLS": (bool, np.bool_)}
        self._env = env
        self._ends_cache: dict[int, Any] = {}  # `_float_ends`: per interval plan, its static ends and side enders
        self._row_text: dict[int, str] = {}  # `_one_row_code`: per one-variable row
        self._static_cache: dict[int, Any] = {}  # `_static_parts`: per static plan (by its `discrete`)
        args = ", ".join(f"x{i}" if isinstance(v, I.RealVar) else f"i{i}" for i, v in enumerate(ir.mode))
        # (v2) forbids: their conditions first; where one holds, the decision is the rule's set
        # intersected with theirs (`_forbid_select`, generated once per combination)
        self._forbid_cache: dict[tuple, Any] = {}
        self._forbid_env: dict[str, Any] = {}
        self._args = args
        self._fsel = ""
        if ir.forbids:
            env["_NOFB"] = (False,) * len(ir.forbids)
            env["_fsel"] = self._forbid_select
            self._fsel = " if fb == _NOFB else _fsel({k}, fb, (" + args + ",))"
        sources: list[str] = []
        if self._lazy:
            self._chunks_built = 0
            env["_core"] = self._chunk_stub(0)
        else:
            dyn: list[str] = []
            body: list[str] = [self._forbid_head(env)] if ir.forbids else []  # `_core`'s lines after its `def`
            for k in range(len(ir.rules)):
                if not k & 255:
                    deadline.check("compiling the rules")
                body.append(self._rule_line(k, env, dyn))
            body.append(self._otherwise_line(env, dyn))
            sources = dyn + self._core_chunks(body, args, bool(ir.forbids))
        n = len(ir.mode)
        # Entry points: anything unusual (missing key, non-float, out of range, unknown member)
        # goes to `_slow`, which classifies it exactly (fallback) or raises ValueError.
        for entry, fetch in (("_fast_map", "m[{name!r}]"), ("_fast_vec", "m[{i}]")):
            lines = [f"def {entry}(m):", f"    if len(m) != {n}: return _slow(m)", "    try:"]
            for i, v in enumerate(ir.mode):
                lines.append(f"        v{i} = " + fetch.format(name=v.name, i=i))
            lines.append("    except KeyError: return _slow(m)")
            checks = []
            for i, v in enumerate(ir.mode):
                if isinstance(v, I.RealVar):
                    lo = float_threshold(Fraction(v.lo), ">=")
                    hi = float_threshold(Fraction(v.hi), "<=")
                    assert not isinstance(lo, bool) and not isinstance(hi, bool)
                    lines.append(f"    if v{i}.__class__ is not float: return _slow(m)")
                    checks.append(f"v{i} {lo[0]} {lo[1]!r} and v{i} {hi[0]} {hi[1]!r}")
            if checks:
                lines.append(f"    if not ({' and '.join(checks)}): return _slow(m)")
            for i, v in enumerate(ir.mode):
                if isinstance(v, I.EnumVar):
                    env[f"_E{i}"] = {**{m: k for k, m in enumerate(v.members)}, **{k: k for k in range(len(v.members))}}
                    lines.append(f"    if v{i}.__class__ in _BOOLS: return _slow(m)")  # True == 1: not an index
                    lines.append("    try:")
                    lines.append(f"        v{i} = _E{i}[v{i}]")
                    lines.append("    except (KeyError, TypeError): return _slow(m)")
            lines.append("    return _core(" + ", ".join(f"v{i}" for i in range(n)) + ")")
            sources.append("\n".join(lines) + "\n")
        self._source_parts = []
        for src in sources:  # one compile per function: a deadline (lint --timeout) is checked between
            deadline.check("compiling the rules")
            self._exec(src, f"<numerla ruleset {ir.name}>")
        self._core = env["_core"]  # (lazy: the stub of the first chunk, which then calls the chunk)
        self._fast_map = env["_fast_map"]
        self._fast_vec = env["_fast_vec"]

    @property
    def _source(self) -> str:
        """The generated Python source compiled so far (lazy: the chunks reached so far)."""
        return "\n".join(self._source_parts)

    def _exec(self, src: str, filename: str) -> None:
        exec(compile(src, filename, "exec"), self._env)  # noqa: S102 - numbers only
        self._source_parts.append(src)

    def _forbid_head(self, env: dict[str, Any]) -> str:
        """(v2) The first line of `_core`: the forbids' conditions at the mode, as the tuple `fb`."""
        conds = ", ".join(self._tree_code(self._comp.nnf(f.when), env) for f in self.ir.forbids)
        return f"    fb = ({conds},)"

    def _rule_line(self, k: int, env: dict[str, Any], dyn: list[str]) -> str:
        """Rule k's line of `_core` (`if guard: return decision`); the code of a moving set goes
        to `dyn` (eager) or is generated on the rule's first decision (lazy, `_deferred`)."""
        tree, plan, args = self._guards[k], self._plans[k], self._args
        cond = self._cond_code(tree, env)
        alt = self._fsel.format(k=k)
        if plan.is_static:
            env[f"_D{k}"] = self._static_decision(plan, k)
            return f"    if {cond}: return _D{k}{alt}"
        if self._lazy:
            env[f"_dyn{k}"] = self._deferred(plan, k, env, args)
        else:
            dyn.append(self._plan_code(plan, k, env, args))
        return f"    if {cond}: return _dyn{k}({args}){alt}"

    def _otherwise_line(self, env: dict[str, Any], dyn: list[str]) -> str:
        """The last line of `_core`: `otherwise`'s decision, or the no-rule fallback."""
        alt = self._fsel.format(k=None)
        if self._other_plan is None:
            env["_DO"] = self._fallback("no_rule", reason_text("no_rule", None))
            return "    return _DO"
        if self._other_plan.is_static:
            env["_DO"] = self._static_decision(self._other_plan, None)
            return f"    return _DO{alt}"
        dyn.append(self._plan_code(self._other_plan, None, env, self._args))
        return f"    return _dynO({self._args}){alt}"

    def _chunk_stub(self, j: int) -> Any:
        """(lazy) A stand-in for chunk j of `_core` that builds it on its first call; the chunk then
        replaces it in the generated code's globals, so later decisions call the chunk directly."""
        def first_call(*xs: Any) -> Decision:
            if self._last is not None and j * LAZY_CHUNK > self._last and j >= self._chunks_built:
                raise _Beyond  # (`decide_within`: only rules up to `_last` are asked about)
            return self._lazy_chunk(j)(*xs)

        return first_call

    def _lazy_chunk(self, j: int) -> Any:
        """(lazy) Chunk j of `_core`: the lines of rules j*LAZY_CHUNK ... (j+1)*LAZY_CHUNK - 1, the
        same lines as the eager build's, ending in a call of chunk j+1 (a stub until it is reached),
        or, in the last chunk, `otherwise`'s line. Chunk j is reached only through chunk j-1, so the
        chunks are built in rule order, as the eager build plans and generates them."""
        env = self._env
        name = "_core" if j == 0 else f"_core{j}"
        if j < self._chunks_built:  # (a stub called again: it was captured, as `self._core` is)
            return env[name]
        assert j == self._chunks_built, "lazy chunks are built in order"
        deadline.check("compiling the rules")  # lint --timeout bounds the build for the replays
        n = len(self.ir.rules)
        lo, hi = j * LAZY_CHUNK, min((j + 1) * LAZY_CHUNK, n)
        self._plan_rules(hi)
        forbids = bool(self.ir.forbids)
        extra = ", fb" if forbids else ""
        dyn: list[str] = []
        lines = [f"def {name}({self._args}{extra if j else ''}):"]
        if j == 0 and forbids:
            lines.append(self._forbid_head(env))
        lines += [self._rule_line(k, env, dyn) for k in range(lo, hi)]
        if hi < n:
            env[f"_core{j + 1}"] = self._chunk_stub(j + 1)
            lines.append(f"    return _core{j + 1}({self._args}{extra})")
        else:
            lines.append(self._otherwise_line(env, dyn))
        for src in [*dyn, "\n".join(lines) + "\n"]:
            self._exec(src, f"<numerla ruleset {self.ir.name} rules {lo}-{hi - 1}>")
        self._chunks_built = j + 1
        return env[name]

    @staticmethod
    def _core_chunks(body: list[str], args: str, forbids: bool) -> list[str]:
        """`_core` as a chain of functions of at most `CORE_CHUNK` lines each, each ending in a call
        of the next (`fb`, the forbids' conditions, passed along): compiling one 10,000-rule
        function is one uninterruptible second, a chunk a few milliseconds. A decision that reaches
        `otherwise` pays one call per chunk, nothing next to the guards it evaluated."""
        head, lines = (body[:1], body[1:]) if forbids else ([], body)
        chunks = [lines[i:i + CORE_CHUNK] for i in range(0, len(lines), CORE_CHUNK)] or [[]]
        extra = ", fb" if forbids else ""
        out = []
        for j, chunk in enumerate(chunks):
            name = "_core" if j == 0 else f"_core{j}"
            text = [f"def {name}({args}{extra if j else ''}):", *(head if j == 0 else []), *chunk]
            if j + 1 < len(chunks):
                text.append(f"    return _core{j + 1}({args}{extra})")
            out.append("\n".join(text) + "\n")
        return out

    def _forbid_select(self, k: int | None, fb: tuple[bool, ...], xs: tuple) -> Decision:
        """(v2) The decision of rule k (None: otherwise) with the forbids `fb` in force: the plan of
        the rule's constraints plus theirs, generated on the first use of this combination."""
        fn = self._forbid_cache.get((k, fb))
        if fn is None:
            ir = self.ir
            base = ir.otherwise.allow if k is None else ir.rules[k].allow  # type: ignore[union-attr]
            cons = [*base.constraints, *(c for f, on in zip(ir.forbids, fb) if on for c in f.allow.constraints)]
            label = "otherwise" if k is None else f"rule {ir.rules[k].name!r}"
            plan = _plan_allow(self._comp, I.AllowSet.model_construct(constraints=cons), label)
            if plan.is_static:
                d = self._static_decision(plan, k)
                fn = lambda *_: d  # noqa: E731
            else:
                tag = f"F{len(self._forbid_cache)}"
                env = self._forbid_env
                exec(compile(self._plan_code(plan, k, env, self._args, tag=tag), f"<numerla forbid {tag}>", "exec"), env)  # noqa: S102
                fn = env[f"_dyn{tag}"]
            self._forbid_cache[(k, fb)] = fn
        return fn(*xs)

    def _slow(self, mode: Any) -> Decision:
        """Full checking of one mode: fallback with the reason, or ValueError for a programmer error."""
        # Python ints (and numpy scalars) for real variables are common: convert, take the fast path.
        t = type(mode)
        try:
            if t is dict and len(mode) == len(self.mode_names):
                conv = {k: (float(v) if type(v) in _NUMBER_TYPES and k in self._real_names else v) for k, v in mode.items()}
                if any(type(v) is not type(conv[k]) for k, v in mode.items()):
                    return self._fast_map(conv)
            elif (t is list or t is tuple) and len(mode) == len(self.mode_names):
                conv_v = [float(v) if type(v) in _NUMBER_TYPES and real else v for v, real in zip(mode, self._is_real)]
                if any(type(a) is not type(b) for a, b in zip(mode, conv_v)):
                    return self._fast_vec(conv_v)
        except OverflowError:  # an int beyond float64: the full check says out of range
            pass
        raws = raw_values(self.ir.mode, mode)
        vals: list[float | int] = []
        for var, raw in zip(self.ir.mode, raws):
            v, code = read_value(var, raw)
            if code is not None:
                shown = raw if raw is not _MISSING else None
                if isinstance(shown, (numbers.Real, np.bool_)) and not isinstance(shown, str):
                    try:
                        shown = float(shown)
                    except OverflowError:
                        pass
                return self._fallback(code, reason_text(code, var, shown))
            vals.append(v)  # type: ignore[arg-type]
        return self._core(*vals)


def _static_floats(iv: _IntervalPlan) -> tuple[float, float, bool, bool] | None:
    """The float interval of an interval plan's static ends (None: no float in it)."""
    return float_interval(iv.lo, iv.lo_open, iv.hi, iv.hi_open)


def _side_ender(sd: _Side, names: Sequence[str | None]) -> Any:
    """A function (xs, lower) -> the float end given by the moving side `sd` at the mode `xs`:
    `+-x + c` (c a float) by TwoSum, another linear side in integers (`float_sets.linear_end`), a
    polynomial from its exact value. Chosen once per side (the checks cost more than the rounding)."""
    strict = sd.strict
    if sd.poly is None:
        if len(sd.coeffs) == 1:
            (p, c), = sd.coeffs.items()
            k = float(sd.const)
            if c == 1 and k == sd.const:
                return lambda xs, lower: sum_end(xs[p], k, strict, lower)
            if c == -1 and k == sd.const:
                return lambda xs, lower: sum_end(-xs[p], k, strict, lower)
        form = linear_form(sd.coeffs, sd.const)
        return lambda xs, lower: linear_end(form, xs, strict, lower)

    def poly(xs: Sequence[float], lower: bool) -> tuple[float, bool]:
        b = sd.exact(xs, names)
        return lower_end(b, strict) if lower else upper_end(b, strict)

    return poly
