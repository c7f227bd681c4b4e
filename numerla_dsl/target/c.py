"""`numerla compile FILE --target c`: the SSC function as dependency-free C99 (a header and a source).

The generated code decides a mode exactly as `Ruleset.decide_batch` does, bit for bit:

* the mode space first, column by column in declaration order (the first bad column gives the
  reason: NaN, infinite, out of range, unknown member), with range ends as float thresholds;
* then the guards in rule order, each a C boolean expression over the compiled rows. A row over
  one variable is `x OP f`, with `(OP, f)` from `compiled.float_threshold`, so the float comparison
  equals the exact rational one for every double; `f` is written as a hexadecimal float constant,
  which C reads exactly (a decimal one may be rounded either way, C99 6.4.4.2). A row over several
  variables is computed in float with the compiled function's error bound `eps`; inside the band
  `|value| <= eps` it is decided exactly with integers (`numerla_dsl.target.c_exact`);
* the deciding rule's allowed set from constant tables, with the choices whose constraint moves
  with the mode tested by the same rows; an empty set gives the fallback (`empty_set`).

No malloc, no recursion, no library beyond <stdint.h>, <stddef.h> and <float.h>. The build must
evaluate double expressions in double (`FLT_EVAL_METHOD == 0`, checked by the preprocessor):
x87 extended precision is refused at compile time. The generated source holds no expression of
the form `a * b + c` whose rounding matters, so contraction to FMA cannot change a decision.

Not supported (refused with SSC040, naming the construct): interval bounds that move with the mode
(`allow speed <= v_car - 2` on a `real [..]` control), whose float endpoints would have to be
rounded the way Python rounds them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.diagnostics import Code
from numerla_dsl.float_sets import float_interval
from numerla_dsl.compiled import REASON_CODES, Ruleset, float_threshold
from numerla_dsl.target import TargetError, refusal
from numerla_dsl.target.atoms import c_float, poly_tree, row_tree
from numerla_dsl.target.c_exact import ExactC, runtime

INEXACT_IN_C = Code(
    "SSC040",
    "error",
    "the C target cannot express this construct exactly",
    """
What it finds: a construct that `numerla compile --target c` cannot decide exactly like the
Python compiled function: an interval control whose bound moves with the mode
(`allow speed <= v_car - 2` on `action speed : real [0, 30]`). Its float endpoint would have to be
rounded exactly the way the Python side rounds it.

Why it matters: the C code must agree with the compiled function bit for bit on every mode; an
approximation would be a second, subtly different safety function.

Example:
    action speed : real [0, 30]
    rule near: when d < 10 allow speed <= v - 2     # SSC040 with --target c

Fix: make the bound constant (one rule per band), or declare the control as a discrete choice
(`action speed : {0, 5, 10, ...}`), whose moving constraints the C target supports.
""",
)


NOT_A_C_NAME = Code(
    "SSC042",
    "error",
    "a name is not usable in generated C",
    """
What it finds: a name that cannot become a C identifier in the generated code: a ruleset name or
`--prefix` that is not an identifier, or enumeration members / symbolic choices whose upper-case
constants collide (`a` and `A`).

Why it matters: the header would not compile, or two constants would mean different members.

Fix: pass `--prefix NAME`, or rename the members.
""",
)


_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while "
    "_Bool _Complex _Imaginary".split()
)
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class CSource:
    """The generated files and what a foreign-function caller needs to mirror the structs."""

    prefix: str
    header: str  # <prefix>.h
    source: str  # <prefix>.c
    mode_fields: list[tuple[str, str]]  # (C field, "double" | "int32_t") in declaration order
    decision_dtype: np.dtype  # the layout of <prefix>_decision as a numpy dtype (align=True)


def prefix_of(name: str) -> str:
    """A C identifier prefix from a ruleset name (`crosswalk` -> `crosswalk`)."""
    p = re.sub(r"\W", "_", name.strip()).lower() or "ruleset"
    return p if not p[0].isdigit() else f"r_{p}"


def hexf(f: float) -> str:
    """An exact C double constant (C99 hexadecimal floating constant)."""
    if f != f or f in (float("inf"), float("-inf")):
        raise ValueError(f"no C constant for {f!r}")
    text = f.hex()
    return f"({text})" if text.startswith("-") else text


def generate(ruleset: Ruleset, prefix: str | None = None, path: str | None = None) -> CSource:
    """The C99 header and source of `ruleset`; raises `TargetError` (SSC040/SSC042) on a construct
    the target cannot decide exactly."""
    return _Generator(ruleset, prefix or prefix_of(ruleset.ir.name), path).run()


class _Generator:
    def __init__(self, rs: Ruleset, prefix: str, path: str | None):
        self.rs, self.ir, self.low = rs, rs.ir, rs.lowered()
        self.P, self.PU = prefix, prefix.upper()
        self.path = path or rs.ir.source_path
        mags = {i: max(abs(v.lo), abs(v.hi)) for i, v in enumerate(self.ir.mode) if isinstance(v, I.RealVar)}
        self.exact = ExactC(prefix, mags)
        self.row_funcs: dict[Any, str] = {}
        self.functions: list[str] = []
        if not _IDENT.fullmatch(prefix):
            raise TargetError([refusal(NOT_A_C_NAME.code, f"{prefix!r} is not a C identifier; pass another --prefix", path=self.path)])
        if self.ir.forbids:  # grammar v2: a decision intersected with the forbids that hold
            f = self.ir.forbids[0]
            raise TargetError([refusal(INEXACT_IN_C.code, f"the C target cannot express `forbid {f.name}` yet "
                                       "(a decision intersected with every forbid that holds)", f, self.path, f.name)])

    # -- names -----------------------------------------------------------------------------------
    def field(self, name: str, node: Any) -> str:
        if not _IDENT.fullmatch(name):
            raise TargetError([refusal(NOT_A_C_NAME.code, f"{name!r} is not a C identifier", node, self.path)])
        return f"{name}_" if name in _C_KEYWORDS else name

    def constant(self, *parts: str) -> str:
        return "_".join([self.PU] + [re.sub(r"\W", "_", p).upper() for p in parts])

    # -- rows and guards ---------------------------------------------------------------------------
    def row(self, rid: int) -> str:
        row = self.low.rows[rid]
        if len(row.coeffs) == 1:
            p, c = row.coeffs[0]  # canonical: c is +1 or -1
            up = c > 0
            t = -row.const if up else row.const
            op = (">" if row.strict else ">=") if up else ("<" if row.strict else "<=")
            th = float_threshold(Fraction(t), op)
            assert not isinstance(th, bool)  # constant rows are folded by the compiler
            return f"(x[{p}] {th[0]} {hexf(th[1])})"
        name = self.row_funcs.get(rid)
        if name is None:
            name = self.row_funcs[rid] = f"{self.P}_row{rid}"
            self.functions.append(self._row_function(rid, name))
        return f"({name}(x) {'>' if row.strict else '>='} 0)"

    def _row_function(self, rid: int, name: str) -> str:
        row = self.low.rows[rid]
        exact_name = f"{self.P}_exact{rid}"
        self.functions.append(self.exact.function(exact_name, row_tree(row)))
        text = " + ".join(f"{c}*{self.ir.mode[p].name}" for p, c in row.coeffs) + f" + {row.const}"
        lines = [f"/* sign of {text} */", f"static int {name}(const double *x)", "{"]
        first = True
        for p, c in row.coeffs:
            f = float(c)
            term = f"x[{p}]" if f == 1.0 else f"-x[{p}]" if f == -1.0 else f"{hexf(f)} * x[{p}]"
            lines.append(f"    double r = {term};" if first else f"    r += {term};")
            first = False
        lines.append(f"    r += {hexf(float(row.const))};")
        eps = hexf(float(self.low.eps(row)))
        lines += [f"    if (r > {eps}) return 1;", f"    if (r < -{eps}) return -1;", f"    return {exact_name}(x);", "}"]
        return "\n".join(lines)

    def poly(self, pid: int) -> str:
        """(v2) A polynomial / min-max-abs atom: float with its error bound, exact inside the band."""
        atom = self.low.polys[pid]
        name = self.row_funcs.get(("poly", pid))
        if name is None:
            name = self.row_funcs[("poly", pid)] = f"{self.P}_poly{pid}"
            pos = {v.name: i for i, v in enumerate(self.ir.mode)}
            exact_name = f"{self.P}_pexact{pid}"
            self.functions.append(self.exact.function(exact_name, poly_tree(atom.expr, pos)))
            lines = [f"static int {name}(const double *x)", "{"]
            if atom.eps is None:  # magnitudes too large for a float path: always exact
                lines.append(f"    return {exact_name}(x);")
            else:
                expr = c_float(atom.expr, lambda n: f"x[{pos[n]}]", hexf)
                eps = hexf(float(atom.eps))
                lines += [f"    double r = {expr};", f"    if (r > {eps}) return 1;", f"    if (r < -{eps}) return -1;",
                          f"    return {exact_name}(x);"]
            lines.append("}")
            self.functions.append("\n".join(lines))
        return f"({name}(x) {'>' if atom.strict else '>='} 0)"

    def tree(self, t: tuple) -> str:
        kind = t[0]
        if kind == "const":
            return "1" if t[1] else "0"
        if kind == "row":
            return self.row(t[1])
        if kind == "poly":
            return self.poly(t[1])
        if kind == "enum":
            _, p, idx = t
            members = sorted(idx)
            if len(members) == 1:
                return f"(e[{p}] == {members[0]})"
            n = len(self.ir.mode[p].members)
            if n <= 31:
                bits = sum(1 << m for m in members)
                return f"((0x{bits:x}u >> e[{p}]) & 1u)"
            return "(" + " || ".join(f"e[{p}] == {m}" for m in members) + ")"
        joiner = " && " if kind == "and" else " || "
        return "(" + joiner.join(self.tree(k) for k in t[1]) + ")"

    # -- allowed sets -------------------------------------------------------------------------------
    def check_plan(self, plan: Any, index: int | None) -> None:
        for name, iv in plan.intervals.items():
            if iv.lowers or iv.uppers:
                owner = self.ir.rules[index] if index is not None else self.ir.otherwise
                node = next(
                    (c for c in owner.allow.constraints if c.control == name and isinstance(c, I.Bound)
                     and getattr(c.bound, "coeffs", None)),
                    owner,
                )
                text = getattr(node, "text", None) or name
                raise TargetError([refusal(
                    INEXACT_IN_C.code,
                    f"the C target cannot express `{text}`: a bound of the interval control {name!r} that "
                    "moves with the mode (its float endpoint would have to be rounded exactly as Python "
                    "rounds it); make the bound constant, or use a discrete control",
                    node, self.path, getattr(owner, "name", None),
                )])

    def static_empty(self, plan: Any) -> bool:
        return any(not d.static.any() for d in plan.discrete.values()) or any(
            iv.static_empty or float_interval(iv.lo, iv.lo_open, iv.hi, iv.hi_open) is None  # no float in it
            for iv in plan.intervals.values()
        )

    def plan_code(self, plan: Any, slot: int) -> list[str]:
        """Statements deciding by `plan` (table row `slot`), ending in `return`."""
        if self.static_empty(plan):
            return [f"{self.P}_fallback(out, 7, -1); return;"]
        lines = [f"{self.P}_apply({slot}, out);"]
        for ctl in self.ir.controls:
            d = plan.discrete.get(ctl.name)
            if d is None or not d.dynamic:
                continue
            field = f"out->masks.{self.field(ctl.name, ctl)}"
            for choice, atoms in d.dynamic:
                cond = " && ".join(self.tree(a) for a in atoms)
                lines.append(f"if (!({cond})) {field}[{choice}] = 0;")
            n = len(ctl.choices)
            lines.append(f"if (!({' | '.join(f'{field}[{j}]' for j in range(n))})) {{ {self.P}_fallback(out, 7, -1); return; }}")
        lines.append("return;")
        return lines

    # -- the files ----------------------------------------------------------------------------------
    def run(self) -> CSource:
        ir, P, PU = self.ir, self.P, self.PU
        plans = list(self.low.plans) + ([self.low.otherwise] if self.low.otherwise is not None else [])
        for k, plan in enumerate(self.low.plans):
            self.check_plan(plan, k)
        if self.low.otherwise is not None:
            self.check_plan(self.low.otherwise, None)
        n_rules = len(ir.rules)
        n_plans = n_rules + 2  # rules, otherwise (or no rule), fallback: the batch tables' layout
        discrete = [c for c in ir.controls if not isinstance(c, I.Interval)]
        intervals = [c for c in ir.controls if isinstance(c, I.Interval)]
        mode_fields = []
        for v in ir.mode:
            mode_fields.append((self.field(v.name, v), "double" if isinstance(v, I.RealVar) else "int32_t"))

        # core: guards in order
        core = [f"static void {P}_core(const double *x, const int32_t *e, {P}_decision *out)", "{"]
        uses_x = uses_e = False
        for k, (guard, plan) in enumerate(zip(self.low.guards, self.low.plans)):
            cond = self.tree(guard)
            body = self.plan_code(plan, k)
            core.append(f"    /* rule {k}: {ir.rules[k].name} */")
            core.append(f"    if ({cond}) {{")
            core += ["        " + s for s in body]
            core.append("    }")
        if self.low.otherwise is not None:
            core.append("    /* otherwise */")
            core += ["    " + s for s in self.plan_code(self.low.otherwise, n_rules)]
        else:
            core.append(f"    {P}_fallback(out, 6, -1); /* no rule matches and there is no otherwise */")
        core.append("}")
        core_text = "\n".join(core)
        # word-bounded: a rule name in a comment ("free[2]") must not count as a use of e[
        uses_x = re.search(r"\bx\[|\(x\)", core_text) is not None
        uses_e = re.search(r"\be\[", core_text) is not None
        if not uses_x:
            core_text = core_text.replace("{\n", "{\n    (void)x;\n", 1)
        if not uses_e:
            core_text = core_text.replace("{\n", "{\n    (void)e;\n", 1)

        header = self._header(mode_fields, discrete, intervals)
        source = self._source(core_text, plans, n_plans, discrete, intervals, mode_fields)
        dtype = self._dtype(discrete, intervals)
        return CSource(P, header, source, mode_fields, dtype)

    def _header(self, mode_fields, discrete, intervals) -> str:
        ir, P, PU = self.ir, self.P, self.PU
        guard = f"NUMERLA_{PU}_H"
        out = [
            f"/* {P}.h: the SSC function of ruleset {ir.name!r}, generated by `numerla compile --target c`.",
            f" * Source: {ir.source_path or '(text)'}. Do not edit; regenerate from the rule file.",
            " * The decision equals numerla's compiled function (decide_batch) bit for bit. */",
            f"#ifndef {guard}",
            f"#define {guard}",
            "",
            "#include <stddef.h>",
            "#include <stdint.h>",
            "",
            "#ifdef __cplusplus",
            'extern "C" {',
            "#endif",
            "",
            f"#define {PU}_N_MODE {len(ir.mode)}",
            f"#define {PU}_N_RULES {len(ir.rules)}",
            f"#define {PU}_RULE_OTHERWISE (-1)",
            f"#define {PU}_RULE_FALLBACK (-2)",
            "",
            "/* reason codes (numerla_dsl.compiled.REASON_CODES); 1-5: the mode is outside the mode space */",
        ]
        for i, code in enumerate(REASON_CODES):
            out.append(f"#define {PU}_REASON_{(code or 'none').upper()} {i}")
        for v in ir.mode:
            if isinstance(v, I.EnumVar):
                out.append("")
                out.append(f"/* members of {v.name} */")
                names = [self.constant(v.name, m) for m in v.members]
                if len(set(names + [self.constant(v.name, "N")])) != len(names) + 1:
                    raise TargetError([refusal(NOT_A_C_NAME.code, f"members of {v.name!r} collide as C names: {names}", v, self.path)])
                out += [f"#define {n} {i}" for i, n in enumerate(names)]
                out.append(f"#define {self.constant(v.name, 'N')} {len(names)}")
        for c in discrete:
            out.append("")
            out.append(f"/* choices of {c.name} (mask index) */")
            if isinstance(c, I.SymbolicChoice):
                names = [self.constant(c.name, s) for s in c.choices]
                if len(set(names + [self.constant(c.name, "N")])) != len(names) + 1:
                    raise TargetError([refusal(NOT_A_C_NAME.code, f"choices of {c.name!r} collide as C names: {names}", c, self.path)])
                out += [f"#define {n} {i}" for i, n in enumerate(names)]
            out.append(f"#define {self.constant(c.name, 'N')} {len(c.choices)}")
        out += ["", f"/* a mode: reals in the rule file's units, enumerations as member indices */", "typedef struct {"]
        for (fname, ctype), v in zip(mode_fields, ir.mode):
            note = f"[{_fmt(v.lo)}, {_fmt(v.hi)}]" if isinstance(v, I.RealVar) else "{" + ", ".join(v.members) + "}"
            out.append(f"    {ctype} {fname}; /* {note} */")
        out.append(f"}} {P}_mode;")
        out += ["", "typedef struct {", "    double lo, hi;", "    uint8_t lo_open, hi_open; /* 1: the end is excluded */",
                f"}} {P}_interval;", ""]
        out.append("typedef struct {")
        out.append(f"    int32_t rule;       /* deciding rule (index), {PU}_RULE_OTHERWISE or {PU}_RULE_FALLBACK */")
        out.append(f"    int32_t reason;     /* {PU}_REASON_*: why the fallback applied (0: it did not) */")
        out.append("    int32_t bad_column; /* the first mode variable outside the mode space, -1 if none */")
        out.append("    uint8_t out_of_space; /* a novel-mode candidate (reasons 1-5) */")
        if discrete:
            out.append("    struct {")
            for c in discrete:
                out.append(f"        uint8_t {self.field(c.name, c)}[{len(c.choices)}]; /* 1: allowed */")
            out.append("    } masks;")
        if intervals:
            out.append("    struct {")
            for c in intervals:
                out.append(f"        {P}_interval {self.field(c.name, c)};")
            out.append("    } intervals;")
        out.append(f"}} {P}_decision;")
        out += [
            "",
            f"/* Decide one mode. Never fails: a mode outside the mode space gives the fallback and a reason. */",
            f"void {P}_decide(const {P}_mode *mode, {P}_decision *out);",
            f"/* The same for a vector of {PU}_N_MODE doubles in declaration order (enumerations as member",
            " * indices, as numerla's decide_batch takes them: NaN or a non-integer gives the fallback). */",
            f"void {P}_decide_vector(const double *mode, {P}_decision *out);",
            f"/* n modes, row-major (n x {PU}_N_MODE doubles). */",
            f"void {P}_decide_batch(const double *modes, size_t n, {P}_decision *out);",
            f"extern const char *const {P}_rule_names[{max(len(ir.rules), 1)}];",
            f"extern const char *const {P}_mode_names[{PU}_N_MODE];",
            f"const char *{P}_reason_name(int32_t reason);",
            *[f"extern const char *const {P}_{v.name}_members[{len(v.members)}];" for v in ir.mode if isinstance(v, I.EnumVar)],
            *[f"extern const char *const {P}_{c.name}_choices[{len(c.choices)}];" for c in discrete if isinstance(c, I.SymbolicChoice)],
            *[f"extern const double {P}_{c.name}_values[{len(c.choices)}]; /* nearest doubles */" for c in discrete if isinstance(c, I.NumericChoice)],
            f"extern const size_t {P}_decision_size; /* sizeof({P}_decision), for foreign-function callers */",
            "",
            "#ifdef __cplusplus",
            "}",
            "#endif",
            "",
            f"#endif /* {guard} */",
            "",
        ]
        return "\n".join(out)

    def _source(self, core_text, plans, n_plans, discrete, intervals, mode_fields) -> str:
        ir, P, PU = self.ir, self.P, self.PU
        n_rules = len(ir.rules)
        out = [
            f"/* {P}.c: generated by `numerla compile --target c` from ruleset {ir.name!r}. Do not edit. */",
            f'#include "{P}.h"',
            "",
            "#include <float.h>",
            "",
            "#if FLT_RADIX != 2 || DBL_MANT_DIG != 53 || DBL_MAX_EXP != 1024 || DBL_MIN_EXP != -1021",
            "#error \"numerla: the generated code needs IEEE 754 binary64 doubles\"",
            "#endif",
            "#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0",
            "#error \"numerla: double expressions must be evaluated in double (FLT_EVAL_METHOD 0; on x86-32 use -msse2 -mfpmath=sse)\"",
            "#endif",
            "",
        ]
        # tables: one row per plan (rules, otherwise / no rule, fallback)
        for c in discrete:
            rows = []
            for k in range(n_plans):
                plan = plans[k] if k < len(plans) and (k < n_rules or self.low.otherwise is not None) else None
                if k == n_plans - 1:
                    m = self.low.fallback_masks[c.name]
                elif plan is None:
                    m = np.zeros(len(c.choices), dtype=bool)
                else:
                    m = plan.discrete[c.name].static
                rows.append("{" + ", ".join("1" if b else "0" for b in m) + "}")
            out.append(f"static const uint8_t {P}_mask_{c.name}[{n_plans}][{len(c.choices)}] = {{")
            out.append(",\n".join("    " + r for r in rows))
            out.append("};")
        for c in intervals:
            rows = []
            for k in range(n_plans):
                plan = plans[k] if k < len(plans) and (k < n_rules or self.low.otherwise is not None) else None
                if k == n_plans - 1:
                    lo, hi = self.low.fallback_intervals[c.name]
                    lo_o = hi_o = False
                elif plan is None:
                    lo = hi = 0.0
                    lo_o = hi_o = False
                else:
                    iv = plan.intervals[c.name]  # the floats of the exact set, as Python reports them
                    lo, hi, lo_o, hi_o = float_interval(iv.lo, iv.lo_open, iv.hi, iv.hi_open) or (0.0, 0.0, False, False)
                rows.append(f"{{{hexf(lo)}, {hexf(hi)}, {int(lo_o)}, {int(hi_o)}}}")
            out.append(f"static const {P}_interval {P}_iv_{c.name}[{n_plans}] = {{")
            out.append(",\n".join("    " + r for r in rows))
            out.append("};")
        out.append("")
        names = ", ".join(_cstr(r.name) for r in ir.rules) or '""'
        out.append(f"const char *const {P}_rule_names[{max(n_rules, 1)}] = {{{names}}};")
        out.append(f"const char *const {P}_mode_names[{PU}_N_MODE] = {{{', '.join(_cstr(v.name) for v in ir.mode)}}};")
        out.append(f"const size_t {P}_decision_size = sizeof({P}_decision);")
        for v in ir.mode:
            if isinstance(v, I.EnumVar):
                out.append(f"const char *const {P}_{v.name}_members[{len(v.members)}] = {{{', '.join(_cstr(m) for m in v.members)}}};")
        for c in discrete:
            if isinstance(c, I.SymbolicChoice):
                out.append(f"const char *const {P}_{c.name}_choices[{len(c.choices)}] = {{{', '.join(_cstr(m) for m in c.choices)}}};")
            else:
                out.append(f"const double {P}_{c.name}_values[{len(c.choices)}] = {{{', '.join(hexf(float(q)) for q in c.choices)}}};")
        reasons = ", ".join(_cstr(r) for r in REASON_CODES)
        out += [
            "",
            f"const char *{P}_reason_name(int32_t reason)",
            "{",
            f"    static const char *const names[{len(REASON_CODES)}] = {{{reasons}}};",
            f"    return reason >= 0 && reason < {len(REASON_CODES)} ? names[reason] : \"?\";",
            "}",
            "",
        ]
        # apply / fallback
        copy_lines = []
        for c in discrete:
            f = self.field(c.name, c)
            copy_lines.append(f"    for (j = 0; j < {len(c.choices)}; ++j) out->masks.{f}[j] = {P}_mask_{c.name}[plan][j];")
        for c in intervals:
            copy_lines.append(f"    out->intervals.{self.field(c.name, c)} = {P}_iv_{c.name}[plan];")
        decl = ["    int j;"] if discrete else []
        out += [f"static void {P}_set(int plan, {P}_decision *out)", "{"] + decl + copy_lines
        if not copy_lines:
            out.append("    (void)plan; (void)out;")
        out += ["}", ""]
        if f"{P}_apply(" in core_text:
            out += [
                f"static void {P}_apply(int plan, {P}_decision *out)",
                "{",
                f"    {P}_set(plan, out);",
                f"    out->rule = plan < {n_rules} ? plan : -1;",
                "    out->reason = 0;",
                "    out->bad_column = -1;",
                "    out->out_of_space = 0;",
                "}",
                "",
            ]
        out += [
            f"static void {P}_fallback({P}_decision *out, int32_t reason, int32_t column)",
            "{",
            f"    {P}_set({n_plans - 1}, out);",
            "    out->rule = -2;",
            "    out->reason = reason;",
            "    out->bad_column = column;",
            "    out->out_of_space = (uint8_t)(reason >= 1 && reason <= 5);",
            "}",
            "",
        ]
        if any(isinstance(v, I.RealVar) for v in ir.mode):
            out += [
                f"static int32_t {P}_bad_real(double t)",
                "{",
                f"    if (t != t) return {PU}_REASON_NAN;",
                f"    if (t > DBL_MAX || t < -DBL_MAX) return {PU}_REASON_INFINITE;",
                f"    return {PU}_REASON_OUT_OF_RANGE;",
                "}",
                "",
            ]
        if any(isinstance(v, I.EnumVar) for v in ir.mode):
            out += [
                f"static int32_t {P}_bad_member(double t)",
                "{",
                f"    if (t != t) return {PU}_REASON_NAN;",
                f"    if (t > DBL_MAX || t < -DBL_MAX) return {PU}_REASON_INFINITE;",
                f"    return {PU}_REASON_UNKNOWN_MEMBER;",
                "}",
                "",
            ]
        exact_rt = runtime(self.exact.used) if self.exact.used else ""
        if exact_rt:
            out += ["/* exact integer arithmetic for near-ties (numerla_dsl.target.c_exact) */", exact_rt, ""]
        helpers = {
            "nl_min": "static double nl_min(double a, double b) { return b < a ? b : a; }",
            "nl_max": "static double nl_max(double a, double b) { return b > a ? b : a; }",
            "nl_abs": "static double nl_abs(double a) { return a < 0.0 ? -a : a; }",
        }
        used = [h for name, h in helpers.items() if any(f"{name}(" in f for f in self.functions)]
        out += used + ([""] if used else [])
        out += self.exact.constants
        if self.exact.constants:
            out.append("")
        for f in self.functions:
            out += [f, ""]
        out += [core_text, ""]
        # entry points
        n = len(ir.mode)
        vec = [f"void {P}_decide_vector(const double *v, {P}_decision *out)", "{", f"    double x[{n}];", f"    int32_t e[{n}];"]
        st = [f"void {P}_decide(const {P}_mode *m, {P}_decision *out)", "{", f"    double x[{n}];", f"    int32_t e[{n}];"]
        for i, v in enumerate(ir.mode):
            fname = mode_fields[i][0]
            if isinstance(v, I.RealVar):
                lo = float_threshold(Fraction(v.lo), ">=")
                hi = float_threshold(Fraction(v.hi), "<=")
                assert not isinstance(lo, bool) and not isinstance(hi, bool)
                check = f"t {lo[0]} {hexf(lo[1])} && t {hi[0]} {hexf(hi[1])}"
                for lines, src in ((vec, f"v[{i}]"), (st, f"m->{fname}")):
                    lines.append(f"    {{ double t = {src}; if (!({check})) {{ {P}_fallback(out, {P}_bad_real(t), {i}); return; }} x[{i}] = t; e[{i}] = 0; }}")
            else:
                k = len(v.members)
                vec.append(
                    f"    {{ double t = v[{i}]; if (!(t >= 0.0 && t < {k}.0) || t != (double)(int32_t)t) "
                    f"{{ {P}_fallback(out, {P}_bad_member(t), {i}); return; }} x[{i}] = 0.0; e[{i}] = (int32_t)t; }}"
                )
                st.append(
                    f"    if (m->{fname} < 0 || m->{fname} >= {k}) {{ {P}_fallback(out, {PU}_REASON_UNKNOWN_MEMBER, {i}); return; }}"
                    f" x[{i}] = 0.0; e[{i}] = m->{fname};"
                )
        vec += [f"    {P}_core(x, e, out);", "}", ""]
        st += [f"    {P}_core(x, e, out);", "}", ""]
        out += vec + st
        out += [
            f"void {P}_decide_batch(const double *modes, size_t n, {P}_decision *out)",
            "{",
            "    size_t i;",
            f"    for (i = 0; i < n; ++i) {P}_decide_vector(modes + i * {PU}_N_MODE, out + i);",
            "}",
            "",
        ]
        return "\n".join(out)

    def _dtype(self, discrete, intervals) -> np.dtype:
        fields: list[tuple] = [("rule", "<i4"), ("reason", "<i4"), ("bad_column", "<i4"), ("out_of_space", "u1")]
        if discrete:
            fields.append(("masks", np.dtype([(self.field(c.name, c), "u1", (len(c.choices),)) for c in discrete], align=True)))
        if intervals:
            iv = np.dtype([("lo", "<f8"), ("hi", "<f8"), ("lo_open", "u1"), ("hi_open", "u1")], align=True)
            fields.append(("intervals", np.dtype([(self.field(c.name, c), iv) for c in intervals], align=True)))
        return np.dtype(fields, align=True)


def _cstr(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _fmt(q: Fraction) -> str:
    return str(q.numerator) if q.denominator == 1 else repr(float(q))
